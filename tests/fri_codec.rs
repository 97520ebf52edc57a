//! The FRI codec against the fact sheet: every field is written by hand at its documented
//! absolute offset (the numbers below are typed from the sheet, not taken from the codec),
//! then decoded and encoded again; wrong lengths, ids and size fields are refused; random
//! bytes never panic the decoder.

use dmp_planner::fri::{
    CmdFlags, Command, ControlMode, DecodeError, FriState, Measurement, Quality, RejectCounts,
    CMD_SIZE, MSR_SIZE,
};
use proptest::prelude::*;

/// Writes little-endian values at absolute offsets.
struct Sheet {
    bytes: Vec<u8>,
}

impl Sheet {
    fn new(size: usize) -> Self {
        Sheet {
            bytes: vec![0; size],
        }
    }
    fn u16(&mut self, off: usize, v: u16) {
        self.bytes[off..off + 2].copy_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, off: usize, v: u32) {
        self.bytes[off..off + 4].copy_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, off: usize, v: i32) {
        self.bytes[off..off + 4].copy_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, off: usize, v: f32) {
        self.bytes[off..off + 4].copy_from_slice(&v.to_le_bytes());
    }
    /// `n` f32 at `off`, element `i` = `base + i`.
    fn f32s(&mut self, off: usize, n: usize, base: f32) {
        for i in 0..n {
            self.f32(off + 4 * i, base + i as f32);
        }
    }
    /// The header both datagrams begin with: sendSeqCount, reflSeqCount, packetSize and
    /// datagramId.
    fn header(&mut self, send: u16, refl: u16, packet_size: u16, datagram_id: u16) {
        self.u16(0, send);
        self.u16(2, refl);
        self.u16(4, packet_size);
        self.u16(6, datagram_id);
    }
    /// The KRL data both datagrams carry after the header: realData `real_base + i`, intData
    /// `int(i)`, boolData and fill.
    fn krl(&mut self, real_base: f32, int: impl Fn(i32) -> i32, bools: u16, fill: u16) {
        self.f32s(8, 16, real_base);
        for i in 0..16 {
            self.i32(72 + 4 * i as usize, int(i));
        }
        self.u16(136, bools);
        self.u16(138, fill);
    }
}

/// `bytes` with the little-endian `v` written over at `off`.
fn with_u16(bytes: &[u8], off: usize, v: u16) -> Vec<u8> {
    let mut s = Sheet {
        bytes: bytes.to_vec(),
    };
    s.u16(off, v);
    s.bytes
}

/// `bytes` with the little-endian `v` written over at `off`.
fn with_u32(bytes: &[u8], off: usize, v: u32) -> Vec<u8> {
    let mut s = Sheet {
        bytes: bytes.to_vec(),
    };
    s.u32(off, v);
    s.bytes
}

fn seq(base: f32, n: usize) -> Vec<f32> {
    (0..n).map(|i| base + i as f32).collect()
}

/// A measurement with a distinct value in every field, laid out from the fact sheet.
fn measurement_sheet() -> Sheet {
    let mut s = Sheet::new(916);
    s.header(0x1234, 0x5678, 916, 0x2006);
    s.krl(1000.0, |i| -100 - i, 0b1010_0000_0000_0101, 0xBEEF);
    s.f32(140, 12.5); // timestamp
    s.u16(144, 2); // state CMD
    s.u16(146, 3); // quality PERFECT
    s.f32(148, 0.002); // desiredMsrSampleTime
    s.f32(152, 0.004); // desiredCmdSampleTime
    s.f32(156, 1.5); // safetyLimits
    s.f32(160, 0.99); // answerRate
    s.f32(164, 0.0003); // latency
    s.f32(168, 0.0001); // jitter
    s.f32(172, 0.01); // missRate
    s.u32(176, 77); // missCounter
    s.u16(180, 0x7F); // power
    s.u16(182, 2); // control CART_IMP
    s.u16(184, 5); // error
    s.u16(186, 6); // warning
    s.f32s(188, 7, 30.0); // temperature
    s.f32s(216, 7, 0.1); // msrJntPos
    s.f32s(244, 12, 2.0); // msrCartPos
    s.f32s(292, 7, 3.0); // cmdJntPos
    s.f32s(320, 7, 4.0); // cmdJntPosFriOffset
    s.f32s(348, 12, 5.0); // cmdCartPos
    s.f32s(396, 12, 6.0); // cmdCartPosFriOffset
    s.f32s(444, 7, 7.0); // msrJntTrq
    s.f32s(472, 7, 8.0); // estExtJntTrq
    s.f32s(500, 6, 9.0); // estExtTcpFT
    s.f32s(524, 42, 10.0); // jacobian
    s.f32s(692, 49, 11.0); // massMatrix
    s.f32s(888, 7, 12.0); // gravity, ends at 916
    s
}

#[test]
fn measurement_every_field_at_its_offset() {
    let sheet = measurement_sheet();
    let m = Measurement::decode(&sheet.bytes).expect("decodes");
    assert_eq!((m.seq.send, m.seq.refl), (0x1234, 0x5678));
    assert_eq!(m.krl.real.to_vec(), seq(1000.0, 16));
    assert_eq!(m.krl.int[0], -100);
    assert_eq!(m.krl.int[15], -115);
    assert_eq!(m.krl.bools, 0b1010_0000_0000_0101);
    assert!(m.krl.flag(1) && m.krl.flag(3) && m.krl.flag(14) && m.krl.flag(16));
    assert_eq!(m.krl.fill, 0xBEEF);
    assert_eq!(m.timestamp, 12.5);
    assert_eq!(m.state, FriState::Cmd);
    assert_eq!(m.quality, Quality::Perfect);
    assert_eq!(m.desired_msr_sample_time, 0.002);
    assert_eq!(m.desired_cmd_sample_time, 0.004);
    assert_eq!(m.safety_limits, 1.5);
    assert_eq!(
        (m.answer_rate, m.latency, m.jitter, m.miss_rate),
        (0.99, 0.0003, 0.0001, 0.01)
    );
    assert_eq!(m.miss_counter, 77);
    assert_eq!((m.power, m.error, m.warning), (0x7F, 5, 6));
    assert_eq!(m.control, ControlMode::CartesianImpedance);
    assert_eq!(m.temperature.to_vec(), seq(30.0, 7));
    assert_eq!(m.msr_jnt_pos.to_vec(), seq(0.1, 7));
    assert_eq!(m.msr_cart_pos.to_vec(), seq(2.0, 12));
    assert_eq!(m.cmd_jnt_pos.to_vec(), seq(3.0, 7));
    assert_eq!(m.cmd_jnt_pos_fri_offset.to_vec(), seq(4.0, 7));
    assert_eq!(m.cmd_cart_pos.to_vec(), seq(5.0, 12));
    assert_eq!(m.cmd_cart_pos_fri_offset.to_vec(), seq(6.0, 12));
    assert_eq!(m.msr_jnt_trq.to_vec(), seq(7.0, 7));
    assert_eq!(m.est_ext_jnt_trq.to_vec(), seq(8.0, 7));
    assert_eq!(m.est_ext_tcp_ft.to_vec(), seq(9.0, 6));
    assert_eq!(m.jacobian.to_vec(), seq(10.0, 42));
    assert_eq!(m.mass_matrix.to_vec(), seq(11.0, 49));
    assert_eq!(m.gravity.to_vec(), seq(12.0, 7));
    // Mirroring adds the FRI offset, element-wise.
    assert_eq!(m.mirrored_joints()[0], 3.0 + 4.0);
    assert_eq!(m.mirrored_frame()[11], (5.0 + 11.0) + (6.0 + 11.0));

    // Encoding the decoded struct gives the sheet back, byte for byte.
    let mut out = [0u8; MSR_SIZE];
    m.encode(&mut out);
    assert_eq!(out.to_vec(), sheet.bytes);
}

/// A command with a distinct value in every field, laid out from the fact sheet.
fn command_sheet() -> Sheet {
    let mut s = Sheet::new(376);
    s.header(41, 0xFFFF, 376, 0x1005);
    s.krl(-50.0, |i| 10 * i, 0x8000, 0);
    s.u32(140, 0x0100 | 0x0400 | 0x1000 | 0x2000); // cmdFlags
    s.f32s(144, 7, 0.5); // jntPos
    s.f32s(172, 12, 1.5); // cartPos
    s.f32s(220, 7, 2.5); // addJntTrq
    s.f32s(248, 6, 3.5); // addTcpFT
    s.f32s(272, 7, 4.5); // jntStiffness
    s.f32s(300, 7, 5.5); // jntDamping
    s.f32s(328, 6, 6.5); // cartStiffness
    s.f32s(352, 6, 7.5); // cartDamping, ends at 376
    s
}

#[test]
fn command_every_field_at_its_offset() {
    let sheet = command_sheet();
    // Built field by field through the struct, the encoder must give the sheet's bytes.
    let mut c = Command::default();
    c.seq.send = 41;
    c.seq.refl = 0xFFFF;
    for i in 0..16 {
        c.krl.real[i] = -50.0 + i as f32;
        c.krl.int[i] = 10 * i as i32;
    }
    c.krl.set_flag(16, true);
    c.flags = CmdFlags::CARTESIAN_IMPEDANCE;
    let fill = |base: f32, out: &mut [f32]| {
        for (i, v) in out.iter_mut().enumerate() {
            *v = base + i as f32;
        }
    };
    fill(0.5, &mut c.jnt_pos);
    fill(1.5, &mut c.cart_pos);
    fill(2.5, &mut c.add_jnt_trq);
    fill(3.5, &mut c.add_tcp_ft);
    fill(4.5, &mut c.jnt_stiffness);
    fill(5.5, &mut c.jnt_damping);
    fill(6.5, &mut c.cart_stiffness);
    fill(7.5, &mut c.cart_damping);
    let mut out = [0u8; CMD_SIZE];
    c.encode(&mut out);
    assert_eq!(out.to_vec(), sheet.bytes);
    assert_eq!(Command::decode(&sheet.bytes).unwrap(), c);
}

#[test]
fn flag_sets_are_the_documented_bits() {
    assert_eq!(CmdFlags::JOINT_POSITION.0, 0x0001);
    assert_eq!(
        CmdFlags::JOINT_IMPEDANCE.0,
        0x0001 | 0x0004 | 0x0010 | 0x0020
    );
    assert_eq!(
        CmdFlags::CARTESIAN_IMPEDANCE.0,
        0x0100 | 0x0400 | 0x1000 | 0x2000
    );
    assert!(CmdFlags::JOINT_IMPEDANCE.contains(CmdFlags::JNT_POS));
    assert!(!CmdFlags::CARTESIAN_IMPEDANCE.contains(CmdFlags::JNT_POS));
}

#[test]
fn truncated_oversized_and_wrong_id_are_refused_and_counted() {
    let good = measurement_sheet().bytes;
    let mut counts = RejectCounts::default();
    let mut refuse = |bytes: &[u8]| {
        let e = Measurement::decode(bytes).unwrap_err();
        counts.record(&e);
        e
    };
    assert_eq!(
        refuse(&good[..915]),
        DecodeError::WrongLength {
            expected: 916,
            got: 915
        }
    );
    assert!(matches!(
        refuse(&[]),
        DecodeError::WrongLength { got: 0, .. }
    ));
    let mut long = good.clone();
    long.push(0);
    assert!(matches!(
        refuse(&long),
        DecodeError::WrongLength { got: 917, .. }
    ));
    // A command where a measurement is expected: wrong length first.
    assert!(matches!(
        refuse(&command_sheet().bytes),
        DecodeError::WrongLength { got: 376, .. }
    ));
    assert_eq!(
        refuse(&with_u16(&good, 6, 0x1005)),
        DecodeError::WrongId {
            expected: 0x2006,
            got: 0x1005
        }
    );
    assert_eq!(
        refuse(&with_u16(&good, 4, 900)),
        DecodeError::WrongPacketSize {
            expected: 916,
            got: 900
        }
    );
    assert_eq!(
        refuse(&with_u16(&good, 144, 3)),
        DecodeError::UnknownState(3)
    );
    assert_eq!(
        refuse(&with_u16(&good, 146, 4)),
        DecodeError::UnknownQuality(4)
    );
    assert_eq!(
        refuse(&with_u16(&good, 182, 9)),
        DecodeError::UnknownControl(9)
    );
    assert_eq!(counts.wrong_length, 4);
    assert_eq!(counts.wrong_id, 1);
    assert_eq!(counts.wrong_packet_size, 1);
    assert_eq!(counts.invalid_field, 3);
    assert_eq!(counts.total(), 9);

    // Commands: the same checks, and velocity flags are refused.
    let good = command_sheet().bytes;
    assert!(matches!(
        Command::decode(&good[..375]),
        Err(DecodeError::WrongLength { got: 375, .. })
    ));
    assert!(matches!(
        Command::decode(&with_u16(&good, 6, 0x2006)),
        Err(DecodeError::WrongId { .. })
    ));
    assert!(matches!(
        Command::decode(&with_u16(&good, 4, 916)),
        Err(DecodeError::WrongPacketSize { got: 916, .. })
    ));
    assert_eq!(
        Command::decode(&with_u32(&good, 140, 0x0003)),
        Err(DecodeError::UnsupportedFlags(3))
    );
}

#[test]
fn counters_wrap() {
    let mut m = Measurement::default();
    m.seq.send = u16::MAX;
    let mut buf = [0u8; MSR_SIZE];
    m.encode(&mut buf);
    assert_eq!(&buf[0..2], &[0xFF, 0xFF]);
    m.seq.send = m.seq.send.wrapping_add(1);
    m.encode(&mut buf);
    assert_eq!(Measurement::decode(&buf).unwrap().seq.send, 0);
}

/// A valid measurement header with the enumerated fields in range, payload random.
fn valid_measurement_bytes(payload: Vec<u8>, state: u16, quality: u16, control: u16) -> Vec<u8> {
    let mut s = Sheet { bytes: payload };
    s.u16(4, 916);
    s.u16(6, 0x2006);
    s.u16(144, state);
    s.u16(146, quality);
    s.u16(182, control);
    s.bytes
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Any bytes at all: decoding returns, never panics.
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..1200)) {
        let _ = Measurement::decode(&bytes);
        let _ = Command::decode(&bytes);
    }

    /// Random bytes of the right length with a valid header: decoding either refuses with
    /// a field reason or succeeds, and a success encodes back to the same bytes (NaN
    /// payloads included).
    #[test]
    fn right_size_random_payload_round_trips(
        payload in proptest::collection::vec(any::<u8>(), 916),
        state in 0u16..3, quality in 0u16..4, control in 0u16..4,
    ) {
        let bytes = valid_measurement_bytes(payload, state, quality, control);
        let m = Measurement::decode(&bytes).expect("valid enums decode");
        let mut out = [0u8; MSR_SIZE];
        m.encode(&mut out);
        prop_assert_eq!(out.to_vec(), bytes);
    }

    #[test]
    fn command_round_trips(payload in proptest::collection::vec(any::<u8>(), 376), flags in 0u32..0x4000) {
        let mut sheet = Sheet { bytes: payload };
        sheet.u16(4, 376);
        sheet.u16(6, 0x1005);
        sheet.u32(140, flags);
        let bytes = sheet.bytes;
        match Command::decode(&bytes) {
            Ok(c) => {
                let mut out = [0u8; CMD_SIZE];
                c.encode(&mut out);
                prop_assert_eq!(out.to_vec(), bytes);
            }
            Err(e) => prop_assert_eq!(e, DecodeError::UnsupportedFlags(flags)),
        }
    }

    /// Single-byte corruption of the header of a good datagram is always caught.
    #[test]
    fn header_corruption_is_refused(pos in 4usize..8, value in any::<u8>()) {
        let mut bytes = measurement_sheet().bytes;
        prop_assume!(bytes[pos] != value);
        bytes[pos] = value;
        prop_assert!(Measurement::decode(&bytes).is_err());
    }
}
