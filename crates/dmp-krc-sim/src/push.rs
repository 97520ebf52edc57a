//! The patient pushing back: an external force at the flange the simulated KRC reports in
//! its measurement's `estExtTcpFT` (in the tool frame, as a KRC gives it), so the bridge's
//! live mode can be driven by a force without a person. Either a profile of constant forces
//! over given times (a push against the movement for a second), or a spring pulling the hand
//! toward a point (a patient holding the arm back), or both, summed.

use dmp_core::kinematics::forward;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A constant force over `[from_s, to_s)` of command mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForceSegment {
    /// Seconds since command mode began.
    pub from_s: f64,
    pub to_s: f64,
    /// Base frame, N.
    pub force_n: [f64; 3],
}

/// A spring pulling the flange toward `anchor_m` (base frame) with `stiffness_n_m`, from
/// `from_s` of command mode on.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spring {
    pub anchor_m: [f64; 3],
    pub stiffness_n_m: f64,
    pub from_s: f64,
}

/// What pushes on the simulated arm (nothing by default).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PushConfig {
    pub profile: Vec<ForceSegment>,
    pub spring: Option<Spring>,
}

impl PushConfig {
    /// The force on the flange at `t` s of command mode with the arm at `q`, base frame, N
    /// (zero outside command mode: `t` is `None`).
    pub fn force(&self, t: Option<f64>, q: &[f64; 7]) -> Vector3<f64> {
        let Some(t) = t else {
            return Vector3::zeros();
        };
        let mut f = self
            .profile
            .iter()
            .filter(|s| s.from_s <= t && t < s.to_s)
            .map(|s| Vector3::from(s.force_n))
            .sum::<Vector3<f64>>();
        if let Some(s) = self.spring.filter(|s| s.from_s <= t) {
            let hand = forward(q).translation.vector;
            f += s.stiffness_n_m * (Vector3::from(s.anchor_m) - hand);
        }
        f
    }

    /// `estExtTcpFT` of force `f` (base frame) on the arm at `q`: the force in the tool
    /// frame, Fx Fy Fz, and no torque.
    pub fn tcp_ft(f: &Vector3<f64>, q: &[f64; 7]) -> [f32; 6] {
        let tool = forward(q).rotation.inverse() * f;
        [tool.x as f32, tool.y as f32, tool.z as f32, 0.0, 0.0, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const Q: [f64; 7] = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0];

    #[test]
    fn a_profile_acts_in_its_window_and_a_spring_pulls_to_its_anchor() {
        let push = PushConfig {
            profile: vec![ForceSegment {
                from_s: 1.0,
                to_s: 2.0,
                force_n: [0.0, 0.0, 20.0],
            }],
            spring: None,
        };
        assert_eq!(push.force(Some(0.5), &Q), Vector3::zeros());
        assert_eq!(push.force(Some(1.5), &Q), Vector3::new(0.0, 0.0, 20.0));
        assert_eq!(push.force(None, &Q), Vector3::zeros());
        let hand = forward(&Q).translation.vector;
        let spring = PushConfig {
            profile: vec![],
            spring: Some(Spring {
                anchor_m: (hand + Vector3::new(0.01, 0.0, 0.0)).into(),
                stiffness_n_m: 1000.0,
                from_s: 0.0,
            }),
        };
        assert!((spring.force(Some(0.0), &Q) - Vector3::new(10.0, 0.0, 0.0)).norm() < 1e-9);
        // The tool-frame report turns back into the base-frame force.
        let f = Vector3::new(3.0, -4.0, 12.0);
        let ft = PushConfig::tcp_ft(&f, &Q);
        let back = forward(&Q).rotation * Vector3::new(ft[0] as f64, ft[1] as f64, ft[2] as f64);
        assert!((back - f).norm() < 1e-5);
    }
}
