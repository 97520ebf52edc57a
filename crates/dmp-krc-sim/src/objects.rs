//! A moving object played to the bridge: a scripted trajectory sent as object-update
//! datagrams ([`dmp_wire::object_update`]), as a tracker on the robot's network would, so a
//! test can move the glass while the bridge executes live.

use dmp_wire::object_update::{ObjectUpdate, UpdateKey, DATAGRAM_LEN};
use serde::{Deserialize, Serialize};
use std::net::SocketAddr;

/// Where the object is at a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectPoint {
    /// Seconds since command mode began.
    pub t_s: f64,
    /// Base frame, m.
    pub position: [f64; 3],
}

/// The script: whom to tell, with which execution's id and secret, about which object, how
/// often, and where it is (linear between the points; nothing is sent before the first, the
/// last stands after it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectScript {
    pub to: SocketAddr,
    pub execution: [u8; 16],
    pub key: [u8; 32],
    pub object: String,
    /// A datagram every this many cycles of command mode (at least 1).
    pub every_cycles: u64,
    pub points: Vec<ObjectPoint>,
}

impl ObjectScript {
    /// The object's position at `t`, if the script has begun.
    pub fn position(&self, t: f64) -> Option<[f64; 3]> {
        let first = self.points.first()?;
        if t < first.t_s {
            return None;
        }
        let i = self.points.partition_point(|p| p.t_s <= t);
        let a = self.points[i - 1];
        let Some(b) = self.points.get(i) else {
            return Some(a.position);
        };
        let u = (t - a.t_s) / (b.t_s - a.t_s);
        Some(std::array::from_fn(|k| {
            a.position[k] + u * (b.position[k] - a.position[k])
        }))
    }

    /// The datagram of cycle `cmd_cycle` of command mode (cycle time `dt`) with sequence
    /// `sequence`, if one is due.
    pub fn datagram(&self, cmd_cycle: u64, dt: f64, sequence: u64) -> Option<[u8; DATAGRAM_LEN]> {
        if cmd_cycle == 0 || cmd_cycle % self.every_cycles.max(1) != 0 {
            return None;
        }
        let p = self.position(cmd_cycle as f64 * dt)?;
        let u = ObjectUpdate::new(self.execution, sequence, &self.object, p).ok()?;
        Some(u.encode(&UpdateKey(self.key)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dmp_wire::object_update::UpdateGate;

    #[test]
    fn the_script_interpolates_and_its_datagrams_pass_the_gate() {
        let s = ObjectScript {
            to: "127.0.0.1:1".parse().unwrap(),
            execution: [3; 16],
            key: [9; 32],
            object: "glass".into(),
            every_cycles: 10,
            points: vec![
                ObjectPoint {
                    t_s: 1.0,
                    position: [0.5, 0.0, 0.0],
                },
                ObjectPoint {
                    t_s: 2.0,
                    position: [0.5, 0.1, 0.0],
                },
            ],
        };
        assert_eq!(s.position(0.5), None);
        let mid = s.position(1.5).unwrap();
        assert!((mid[1] - 0.05).abs() < 1e-12);
        assert_eq!(s.position(3.0), Some([0.5, 0.1, 0.0]));
        assert!(s.datagram(1005, 0.001, 1).is_none(), "not a 10th cycle");
        let d = s.datagram(1500, 0.001, 1).unwrap();
        let mut gate = UpdateGate::new([3; 16], UpdateKey([9; 32]));
        let u = gate.accept(&d).unwrap();
        assert_eq!((u.name(), u.sequence), ("glass", 1));
    }
}
