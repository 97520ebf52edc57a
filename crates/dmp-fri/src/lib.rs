//! The Fast Research Interface 1.x of the KUKA KRC2 / LWR 4+, as the remote side sees it.
//!
//! The KRC sends one 916-byte measurement datagram per cycle (1-100 ms) and expects one
//! 376-byte command datagram back at once. This module holds the pure parts of that
//! exchange, with no sockets and no allocation:
//!
//! | file | contents |
//! |---|---|
//! | [`wire`] | sizes, datagram ids, array lengths, the little-endian reader and writer |
//! | [`header`] | the 8-byte header both datagrams start with ([`SeqCounters`]) |
//! | [`krl`] | the 132-byte block exchanged with the KRL program ([`KrlData`]) |
//! | [`measurement`] | KRC -> remote: [`Measurement`], [`FriState`], [`Quality`], [`ControlMode`] |
//! | [`command`] | remote -> KRC: [`Command`], [`CmdFlags`] |
//! | [`reject`] | why a datagram was refused ([`DecodeError`]) and the counts ([`RejectCounts`]) |
//! | [`safety`] | the guard every commanded joint position passes ([`SafetyGuard`]) |
//! | [`sequence`] | following the KRC's counter so no single datagram moves it ([`SeqTracker`]) |
//! | [`plausibility`] | whether a measurement can be true after the one before ([`Plausibility`]) |
//! | [`frame`] | the 3x4 row-major Cartesian frame of the wire and conversions to nalgebra |
//!
//! The layout was written from the project's FRI fact sheet (offsets, types, ids), not from
//! KUKA's proprietary headers. Decoding checks length, datagram id and the packet-size field
//! before reading anything else, then checks every enumerated field, so a datagram is either
//! decoded whole or refused with a reason: it is never half-decoded.

pub mod command;
pub mod frame;
pub mod header;
pub mod krl;
pub mod measurement;
pub mod plausibility;
pub mod reject;
pub mod safety;
pub mod sequence;
pub mod wire;

pub use command::{CmdFlags, Command};
pub use header::SeqCounters;
pub use krl::KrlData;
pub use measurement::{ControlMode, FriState, Measurement, Quality};
pub use plausibility::{Implausible, Plausibility, PlausibilityConfig};
pub use reject::{DecodeError, RejectCounts};
pub use safety::{SafetyConfig, SafetyGuard, SafetyViolation};
pub use sequence::{SeqConfig, SeqTracker, SeqVerdict};
pub use wire::{CMD_ID, CMD_SIZE, MSR_ID, MSR_SIZE};
