//! The object-update datagram: a tracker on the robot's network tells the bridge, during a
//! live execution, where an object now stands. UDP, one fixed-size datagram per update, so
//! that the bridge reads it without allocation in its real-time loop and a tracker in any
//! language writes it with a few lines.
//!
//! **Layout** (all integers and floats big-endian, [`DATAGRAM_LEN`] = 104 bytes):
//!
//! | offset | bytes | field |
//! |---:|---:|---|
//! | 0 | 4 | magic `DMPO` ([`MAGIC`]) |
//! | 4 | 1 | version, [`VERSION`] |
//! | 5 | 3 | zero |
//! | 8 | 16 | execution id (the UUID's 16 bytes) |
//! | 24 | 8 | sequence number, u64, strictly increasing per execution |
//! | 32 | 16 | object name, ASCII, NUL-padded ([`MAX_NAME_LEN`] at most) |
//! | 48 | 24 | x, y, z, f64, m, robot base frame |
//! | 72 | 32 | HMAC-SHA256 of bytes 0..72 with the execution's secret |
//!
//! **Why an HMAC and a sequence number.** The robot's network is not trusted to carry only
//! the tracker's datagrams: a datagram whose MAC does not verify under the secret the bridge
//! was given for the running execution is foreign (another execution's tracker, a stray
//! sender, a forgery) and refused; one whose sequence is not newer than the last accepted is
//! stale or replayed and refused, so a captured datagram cannot move the goal back; one for
//! another execution id is refused even when its MAC verifies (a secret reused across
//! executions). A refusal changes nothing: the gate's state moves only on acceptance.

use hmac::{Hmac, Mac};
use serde::{Deserialize, Serialize};
use sha2::Sha256;
use thiserror::Error;

/// The datagram's first four bytes.
pub const MAGIC: [u8; 4] = *b"DMPO";
/// The layout's version.
pub const VERSION: u8 = 1;
/// The datagram's size, bytes.
pub const DATAGRAM_LEN: usize = 104;
/// The longest object name, bytes.
pub const MAX_NAME_LEN: usize = 16;
/// Where the MAC starts (the bytes it covers end here).
const MAC_AT: usize = 72;

type HmacSha256 = Hmac<Sha256>;

/// One execution's secret, shared by the bridge and the execution's tracker. 32 bytes (the
/// hash's block strength; any length would do for HMAC, a fixed one keeps configuration
/// simple).
#[derive(Clone, PartialEq, Eq)]
pub struct UpdateKey(pub [u8; 32]);

impl std::fmt::Debug for UpdateKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("UpdateKey(..)")
    }
}

impl UpdateKey {
    /// The key from 64 hex digits.
    pub fn from_hex(text: &str) -> Result<Self, UpdateError> {
        let t = text.trim().as_bytes();
        if t.len() != 64 {
            return Err(UpdateError::Key("64 hex digits expected".into()));
        }
        let digit = |c: u8| -> Result<u8, UpdateError> {
            (c as char)
                .to_digit(16)
                .map(|d| d as u8)
                .ok_or_else(|| UpdateError::Key(format!("{:?} is not a hex digit", c as char)))
        };
        let mut k = [0u8; 32];
        for (i, pair) in t.chunks(2).enumerate() {
            k[i] = digit(pair[0])? << 4 | digit(pair[1])?;
        }
        Ok(Self(k))
    }

    /// The key as 64 lower-case hex digits (what the service hands out).
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// The secret of execution `execution` under the service's `master` key:
    /// HMAC-SHA256(master, [`DERIVATION_LABEL`] || the execution's 16 bytes).
    ///
    /// **Why derived, not stored.** The bridge needs the secret itself to check a MAC, so it
    /// cannot be stored as a hash the way the service stores API keys; deriving it from one
    /// server key and the execution id means no per-execution secret is stored anywhere, and
    /// the secret of one execution says nothing about another's (HMAC is a PRF).
    pub fn derive(master: &[u8; 32], execution: &[u8; 16]) -> Self {
        let mut mac = HmacSha256::new_from_slice(master).expect("HMAC takes a key of any length");
        mac.update(DERIVATION_LABEL);
        mac.update(execution);
        Self(mac.finalize().into_bytes().into())
    }

    fn mac(&self) -> HmacSha256 {
        HmacSha256::new_from_slice(&self.0).expect("HMAC takes a key of any length")
    }
}

/// What [`UpdateKey::derive`] MACs before the execution id, so the same master key used for
/// anything else never yields an update secret.
pub const DERIVATION_LABEL: &[u8] = b"dmp-planner object updates v1";

/// What an update says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectUpdate {
    /// The execution's id (a UUID's bytes).
    pub execution: [u8; 16],
    pub sequence: u64,
    /// The object's name, NUL-padded; see [`ObjectUpdate::name`].
    pub object: [u8; MAX_NAME_LEN],
    /// m, robot base frame.
    pub position: [f64; 3],
}

/// Why a datagram or a key was refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum UpdateError {
    #[error("a datagram of {0} bytes; an object update has {DATAGRAM_LEN}")]
    Length(usize),
    #[error("not an object update (magic {0:02x?})")]
    Magic([u8; 4]),
    #[error("object-update version {0}; this side reads version {VERSION}")]
    Version(u8),
    #[error("the MAC does not verify under this execution's secret: a foreign datagram")]
    Foreign,
    #[error("an update for another execution than the running one")]
    OtherExecution,
    #[error("sequence {got} is not newer than {last}: stale or replayed")]
    Stale { got: u64, last: u64 },
    #[error("the object name is not 1 to {MAX_NAME_LEN} ASCII characters, NUL-padded")]
    Name,
    #[error("the position is not finite")]
    Position,
    #[error("invalid update key: {0}")]
    Key(String),
}

impl ObjectUpdate {
    /// An update of `name` (1 to [`MAX_NAME_LEN`] ASCII characters, no NUL).
    pub fn new(
        execution: [u8; 16],
        sequence: u64,
        name: &str,
        position: [f64; 3],
    ) -> Result<Self, UpdateError> {
        let b = name.as_bytes();
        if b.is_empty() || b.len() > MAX_NAME_LEN || !b.iter().all(|c| c.is_ascii() && *c != 0) {
            return Err(UpdateError::Name);
        }
        let mut object = [0u8; MAX_NAME_LEN];
        object[..b.len()].copy_from_slice(b);
        Ok(Self {
            execution,
            sequence,
            object,
            position,
        })
    }

    /// The object's name.
    pub fn name(&self) -> &str {
        let end = self
            .object
            .iter()
            .position(|c| *c == 0)
            .unwrap_or(MAX_NAME_LEN);
        std::str::from_utf8(&self.object[..end]).expect("checked ASCII")
    }

    /// The datagram, MAC'd with `key`.
    pub fn encode(&self, key: &UpdateKey) -> [u8; DATAGRAM_LEN] {
        let mut d = [0u8; DATAGRAM_LEN];
        d[0..4].copy_from_slice(&MAGIC);
        d[4] = VERSION;
        d[8..24].copy_from_slice(&self.execution);
        d[24..32].copy_from_slice(&self.sequence.to_be_bytes());
        d[32..48].copy_from_slice(&self.object);
        for (i, v) in self.position.iter().enumerate() {
            d[48 + 8 * i..56 + 8 * i].copy_from_slice(&v.to_be_bytes());
        }
        let mut mac = key.mac();
        mac.update(&d[..MAC_AT]);
        d[MAC_AT..].copy_from_slice(&mac.finalize().into_bytes());
        d
    }

    /// Reads a datagram whose MAC verifies under `key` (compared in constant time); the
    /// execution and the sequence are the [`UpdateGate`]'s to judge.
    pub fn decode(d: &[u8], key: &UpdateKey) -> Result<Self, UpdateError> {
        if d.len() != DATAGRAM_LEN {
            return Err(UpdateError::Length(d.len()));
        }
        let magic: [u8; 4] = d[0..4].try_into().expect("4 bytes");
        if magic != MAGIC {
            return Err(UpdateError::Magic(magic));
        }
        if d[4] != VERSION {
            return Err(UpdateError::Version(d[4]));
        }
        let mut mac = key.mac();
        mac.update(&d[..MAC_AT]);
        mac.verify_slice(&d[MAC_AT..])
            .map_err(|_| UpdateError::Foreign)?;
        let f = |at: usize| f64::from_be_bytes(d[at..at + 8].try_into().expect("8 bytes"));
        let object: [u8; MAX_NAME_LEN] = d[32..48].try_into().expect("16 bytes");
        let end = object.iter().position(|c| *c == 0).unwrap_or(MAX_NAME_LEN);
        if end == 0
            || !object[..end].iter().all(u8::is_ascii)
            || object[end..].iter().any(|c| *c != 0)
        {
            return Err(UpdateError::Name);
        }
        let position = [f(48), f(56), f(64)];
        if position.iter().any(|v| !v.is_finite()) {
            return Err(UpdateError::Position);
        }
        Ok(Self {
            execution: d[8..24].try_into().expect("16 bytes"),
            sequence: u64::from_be_bytes(d[24..32].try_into().expect("8 bytes")),
            object,
            position,
        })
    }
}

/// Where an object of a live execution was last reported to stand over HTTP, and the
/// update's sequence number: what the service stores on the execution and lists to the
/// bridge, which forwards each newer one to its loop as an [`ObjectUpdate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectAt {
    /// x, y, z, m, robot base frame.
    pub position: [f64; 3],
    pub sequence: u64,
}

/// The object updates a live execution received, and why the refused ones were: counted by
/// the bridge, reported with the execution's trace.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UpdateCounts {
    pub accepted: u64,
    /// The MAC did not verify: another sender, or another execution's secret.
    pub foreign: u64,
    /// Not newer than the last accepted: late or replayed.
    pub stale: u64,
    /// A valid MAC for another execution id.
    pub other_execution: u64,
    /// Not an update of this layout, or an object position the executor refused.
    pub malformed: u64,
}

/// The bridge's judge of the datagrams for the running execution: its id, its secret and the
/// last sequence accepted.
#[derive(Debug, Clone)]
pub struct UpdateGate {
    execution: [u8; 16],
    key: UpdateKey,
    last: Option<u64>,
}

impl UpdateGate {
    pub fn new(execution: [u8; 16], key: UpdateKey) -> Self {
        Self {
            execution,
            key,
            last: None,
        }
    }

    /// The update, if `datagram` is a well-formed, authentic, newer update for this
    /// execution; a refusal leaves the gate as it was.
    pub fn accept(&mut self, datagram: &[u8]) -> Result<ObjectUpdate, UpdateError> {
        let u = ObjectUpdate::decode(datagram, &self.key)?;
        if u.execution != self.execution {
            return Err(UpdateError::OtherExecution);
        }
        if let Some(last) = self.last {
            if u.sequence <= last {
                return Err(UpdateError::Stale {
                    got: u.sequence,
                    last,
                });
            }
        }
        self.last = Some(u.sequence);
        Ok(u)
    }

    /// The last sequence accepted.
    pub fn last_sequence(&self) -> Option<u64> {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RUN: [u8; 16] = [7; 16];

    fn key(b: u8) -> UpdateKey {
        UpdateKey([b; 32])
    }

    fn update(seq: u64) -> ObjectUpdate {
        ObjectUpdate::new(RUN, seq, "glass", [0.5, 0.1, -0.24]).unwrap()
    }

    #[test]
    fn derived_secrets_differ_per_execution_and_master_and_read_back_as_hex() {
        let a = UpdateKey::derive(&[1; 32], &RUN);
        assert_eq!(a, UpdateKey::derive(&[1; 32], &RUN));
        assert_ne!(a, UpdateKey::derive(&[1; 32], &[8; 16]));
        assert_ne!(a, UpdateKey::derive(&[2; 32], &RUN));
        assert_ne!(a.0, [1; 32]);
        let hex = a.to_hex();
        assert_eq!(hex.len(), 64);
        assert_eq!(UpdateKey::from_hex(&hex).unwrap(), a);
    }

    #[test]
    fn an_update_reads_back_through_the_gate() {
        let mut gate = UpdateGate::new(RUN, key(1));
        let d = update(3).encode(&key(1));
        assert_eq!(&d[0..4], b"DMPO");
        let u = gate.accept(&d).unwrap();
        assert_eq!(u, update(3));
        assert_eq!(u.name(), "glass");
        assert_eq!(gate.last_sequence(), Some(3));
    }

    #[test]
    fn a_foreign_datagram_is_refused_and_changes_nothing() {
        let mut gate = UpdateGate::new(RUN, key(1));
        gate.accept(&update(1).encode(&key(1))).unwrap();
        // Another secret, then one flipped bit anywhere under the MAC, then in the MAC.
        assert_eq!(
            gate.accept(&update(2).encode(&key(2))),
            Err(UpdateError::Foreign)
        );
        for at in [8, 30, 40, 50, 71, 72, 103] {
            let mut d = update(2).encode(&key(1));
            d[at] ^= 0x10;
            assert_eq!(gate.accept(&d), Err(UpdateError::Foreign), "byte {at}");
        }
        assert_eq!(gate.last_sequence(), Some(1));
    }

    #[test]
    fn a_stale_or_replayed_datagram_is_refused_and_changes_nothing() {
        let mut gate = UpdateGate::new(RUN, key(1));
        let five = update(5).encode(&key(1));
        gate.accept(&five).unwrap();
        assert_eq!(
            gate.accept(&five),
            Err(UpdateError::Stale { got: 5, last: 5 })
        );
        assert_eq!(
            gate.accept(&update(4).encode(&key(1))),
            Err(UpdateError::Stale { got: 4, last: 5 })
        );
        assert_eq!(gate.last_sequence(), Some(5));
        assert!(gate.accept(&update(6).encode(&key(1))).is_ok());
    }

    #[test]
    fn an_update_for_another_execution_is_refused_even_with_a_valid_mac() {
        let mut gate = UpdateGate::new(RUN, key(1));
        let other = ObjectUpdate::new([8; 16], 1, "glass", [0.0; 3]).unwrap();
        assert_eq!(
            gate.accept(&other.encode(&key(1))),
            Err(UpdateError::OtherExecution)
        );
        assert_eq!(gate.last_sequence(), None);
    }

    #[test]
    fn malformed_datagrams_are_refused() {
        let mut gate = UpdateGate::new(RUN, key(1));
        let d = update(1).encode(&key(1));
        assert_eq!(gate.accept(&d[..103]), Err(UpdateError::Length(103)));
        let mut m = d;
        m[0] = b'X';
        assert!(matches!(gate.accept(&m), Err(UpdateError::Magic(_))));
        let mut v = d;
        v[4] = 2;
        assert_eq!(gate.accept(&v), Err(UpdateError::Version(2)));
        let nan = ObjectUpdate::new(RUN, 1, "glass", [f64::NAN, 0.0, 0.0]).unwrap();
        assert_eq!(
            gate.accept(&nan.encode(&key(1))),
            Err(UpdateError::Position)
        );
        assert_eq!(
            ObjectUpdate::new(RUN, 1, "a-name-longer-than-16", [0.0; 3]),
            Err(UpdateError::Name)
        );
        assert_eq!(
            ObjectUpdate::new(RUN, 1, "", [0.0; 3]),
            Err(UpdateError::Name)
        );
        assert_eq!(gate.last_sequence(), None);
    }

    #[test]
    fn a_key_reads_from_hex() {
        let k = UpdateKey::from_hex(&"0f".repeat(32)).unwrap();
        assert_eq!(k, UpdateKey([0x0f; 32]));
        assert!(UpdateKey::from_hex("0f").is_err());
        assert!(UpdateKey::from_hex(&"zz".repeat(32)).is_err());
    }
}
