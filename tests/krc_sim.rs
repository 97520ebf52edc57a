//! The simulated KRC on loopback, driven by a minimal remote written here from the fact
//! sheet (mirror, then step toward a target), so the simulator is checked without the
//! bridge.

use dmp_planner::fri::{CmdFlags, Command, FriState, Measurement, Quality, SeqCounters, CMD_SIZE};
use dmp_planner::kinematics::forward;
use dmp_planner::krc_sim::{human_guided_reach, KrcSim, SimConfig, SimEvent};
use std::net::UdpSocket;
use std::time::{Duration, Instant};

/// These tests run real-time loops on loopback and share the machine's cores: one at a time, so
/// that none misses cycles because another test is running.
static REAL_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    REAL_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// A remote that mirrors in MON and, in CMD, moves joint 1 by `step` rad per cycle toward
/// `target1` (a `jump` is one big step at the first CMD cycle).
struct TinyRemote {
    socket: UdpSocket,
    seq: u16,
    last: Option<[f32; 7]>,
    rejected: u32,
}

impl TinyRemote {
    fn bind() -> TinyRemote {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        TinyRemote {
            socket,
            seq: 0,
            last: None,
            rejected: 0,
        }
    }

    /// Answers measurements for `cycles` received datagrams; returns the last measurement.
    fn serve(
        &mut self,
        cycles: usize,
        mut plan: impl FnMut(&Measurement, [f32; 7]) -> [f32; 7],
    ) -> Measurement {
        let mut buf = [0u8; 2048];
        let mut last = None;
        let mut answered = 0;
        while answered < cycles {
            let (n, from) = match self.socket.recv_from(&mut buf) {
                Ok(x) => x,
                Err(_) => break,
            };
            let m = match Measurement::decode(&buf[..n]) {
                Ok(m) => m,
                Err(_) => {
                    self.rejected += 1;
                    continue;
                }
            };
            let mirror = m.mirrored_joints();
            let q = if m.state == FriState::Cmd {
                let from_q = self.last.unwrap_or(mirror);
                plan(&m, from_q)
            } else {
                self.last = None;
                mirror
            };
            if m.state == FriState::Cmd {
                self.last = Some(q);
            }
            self.seq = self.seq.wrapping_add(1);
            let c = Command {
                seq: SeqCounters {
                    send: self.seq,
                    refl: m.seq.send,
                },
                flags: CmdFlags::JOINT_POSITION,
                jnt_pos: q,
                ..Command::default()
            };
            let mut out = [0u8; CMD_SIZE];
            c.encode(&mut out);
            self.socket.send_to(&out, from).unwrap();
            answered += 1;
            last = Some(m);
        }
        last.expect("measurements arrived")
    }
}

/// Takes the machine for real time, binds a remote and starts the simulator (2 ms cycles)
/// talking to it. The guard comes first so that it is dropped last.
fn start(cfg: SimConfig) -> (std::sync::MutexGuard<'static, ()>, TinyRemote, KrcSim) {
    let real_time = serial();
    let remote = TinyRemote::bind();
    let sim = KrcSim::spawn(SimConfig {
        remote: remote.socket.local_addr().unwrap(),
        cycle_s: 0.002,
        ..cfg
    })
    .unwrap();
    (real_time, remote, sim)
}

/// The default simulator with the operator's switch to CMD after 20 cycles.
fn commanded_after_20_cycles() -> SimConfig {
    SimConfig {
        start_after_cycles: Some(20),
        ..SimConfig::default()
    }
}

#[test]
fn walks_off_mon_cmd_and_follows_a_smooth_command_with_lag() {
    let (_real_time, mut remote, s) = start(SimConfig {
        initial_seq: 65530,
        fri_offset: [0.01, -0.02, 0.0, 0.0, 0.0, 0.0, 0.03],
        ..commanded_after_20_cycles()
    });
    let first = remote.serve(1, |_, q| q);
    assert_eq!(first.state, FriState::Off);
    // Step joint 1 by 1 mrad per 2 ms (0.5 rad/s, well below 110 deg/s) up to +0.2 rad.
    let target = 0.2f32;
    let m = remote.serve(400, |_, mut q| {
        q[0] = (q[0] + 0.001).min(target);
        q
    });
    assert_eq!(m.state, FriState::Cmd);
    assert!(m.quality >= Quality::Ok);
    let report = s.stop();
    let changes: Vec<_> = report.state_changes().iter().map(|c| (c.1, c.2)).collect();
    assert_eq!(
        changes,
        vec![
            (FriState::Off, FriState::Mon),
            (FriState::Mon, FriState::Cmd)
        ]
    );
    assert_eq!(report.interpolation_errors(), 0, "{:?}", report.events);
    assert!(
        report.counter_errors().is_empty(),
        "{:?}",
        report.counter_errors()
    );
    // The lag: the arm reached the target within 1 mrad.
    assert!((report.joints[0] - 0.2).abs() < 1e-3, "{:?}", report.joints);
    // The wire frame is forward kinematics of the measured joints.
    let q = m.msr_jnt_pos.map(f64::from);
    let f = forward(&q);
    assert!((f64::from(m.msr_cart_pos[3]) - f.translation.vector.x).abs() < 1e-5);
    assert!((f64::from(m.msr_cart_pos[11]) - f.translation.vector.z).abs() < 1e-5);
    // The counters wrapped (started at 65530).
    assert!(m.seq.send < 1000);
}

#[test]
fn a_jump_raises_the_interpolation_error_and_falls_back_to_mon() {
    let (_real_time, mut remote, s) = start(commanded_after_20_cycles());
    remote.serve(60, |_, q| q);
    // In CMD now (or soon): command a 0.05 rad jump.
    let mut jumped = false;
    remote.serve(40, |m, mut q| {
        if m.state == FriState::Cmd && !jumped {
            jumped = true;
            q[3] += 0.05;
        }
        q
    });
    let report = s.stop();
    assert!(jumped);
    assert_eq!(report.interpolation_errors(), 1, "{:?}", report.events);
    assert_eq!(report.state, FriState::Mon);
    // Brakes: the arm did not move toward the jump.
    assert!((report.joints[3] - (-1.2)).abs() < 1e-6);
}

#[test]
fn mirroring_without_the_offset_is_a_jump() {
    let (_real_time, mut remote, s) = start(SimConfig {
        fri_offset: [0.0, 0.0, 0.0, 0.0, 0.05, 0.0, 0.0],
        ..commanded_after_20_cycles()
    });
    // This remote forgets the offset in CMD: it sends cmdJntPos only.
    remote.serve(80, |m, _| m.cmd_jnt_pos);
    let report = s.stop();
    assert_eq!(report.interpolation_errors(), 1, "{:?}", report.events);
}

#[test]
fn plays_back_in_monitor_mode_and_injects_garbage() {
    let mut cfg = SimConfig::default();
    cfg.faults.garbage = 0.2;
    let (_real_time, mut remote, s) = start(cfg.clone());
    remote.serve(10, |_, q| q);
    let start = cfg.initial_joints;
    let mut goal = start;
    goal[0] += 0.3;
    let demo = human_guided_reach(start, goal, 0.3, 0.05, 0.0, 0.002);
    s.handle().start_playback(demo);
    let t0 = Instant::now();
    remote.serve(250, |_, q| q);
    assert!(!s.handle().playing(), "playback ends after 0.4 s");
    let report = s.stop();
    assert!(t0.elapsed() < Duration::from_secs(5));
    assert!((report.joints[0] - goal[0]).abs() < 1e-9);
    assert!(report
        .events
        .iter()
        .any(|(_, e)| *e == SimEvent::PlaybackFinished));
    assert!(report.injected.garbage > 10);
    assert!(remote.rejected as u64 >= report.injected.garbage - 2);
    assert_eq!(report.state, FriState::Mon);
}

#[test]
fn drops_to_mon_mid_motion_when_told() {
    let mut cfg = commanded_after_20_cycles();
    cfg.faults.drop_to_mon_after_cmd_cycles = Some(30);
    let (_real_time, mut remote, s) = start(cfg);
    remote.serve(150, |_, mut q| {
        q[0] += 0.0005;
        q
    });
    let report = s.stop();
    assert!(report
        .events
        .iter()
        .any(|(_, e)| *e == SimEvent::InjectedDropToMon));
    assert_eq!(report.state, FriState::Mon);
}
