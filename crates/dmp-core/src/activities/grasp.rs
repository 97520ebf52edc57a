//! Other grasps of an object than the demonstrated one, within what the task allows
//! ([`GraspFreedom`]): the hand (and whatever it holds) turned about the object's vertical axis
//! and tilted about a horizontal axis through its centre, and the order in which a planner
//! should try them.
//!
//! **Choice of the order: turning before tilting.** A turn about the vertical axis keeps a
//! glass exactly upright and only changes the side it is held from; a tilt leans it. Grasps are
//! tried by their cost `|turn| + 3 tilt` (degrees), so the planner stays as close to the
//! demonstrated grasp as it can and turns a glass by up to three degrees before it tilts it by
//! one. Turns go in steps of [`TURN_STEP_DEG`]; tilts are half and all of the allowed one,
//! leaning toward [`TILT_DIRECTIONS`] directions.

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::Serialize;

use super::template::GraspFreedom;

/// Step between the turns tried, deg.
pub const TURN_STEP_DEG: f64 = 5.0;
/// Directions a tilt leans toward (evenly spread about the vertical).
pub const TILT_DIRECTIONS: usize = 8;
/// Weight of a degree of tilt against a degree of turn in the order of trial.
pub const TILT_COST: f64 = 3.0;

/// A grasp relative to the demonstrated one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GraspChange {
    /// Turn about the object's vertical axis, deg (positive counter-clockwise from above).
    pub turn_deg: f64,
    /// How far the object leans from upright, deg.
    pub tilt_deg: f64,
    /// The direction its top leans toward, deg about the vertical from the base's x axis.
    pub tilt_toward_deg: f64,
}

impl GraspChange {
    /// The demonstrated grasp.
    pub const NONE: GraspChange = GraspChange {
        turn_deg: 0.0,
        tilt_deg: 0.0,
        tilt_toward_deg: 0.0,
    };

    /// The order of trial (see the module).
    pub fn cost(&self) -> f64 {
        self.turn_deg.abs() + TILT_COST * self.tilt_deg
    }

    /// The rotation about the object's centre: the turn, then the tilt.
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.turn_deg.to_radians());
        if self.tilt_deg == 0.0 {
            return turn;
        }
        let toward = self.tilt_toward_deg.to_radians();
        // Leaning the top toward `toward`: about the horizontal axis at right angles to it.
        let axis = Unit::new_normalize(Vector3::new(-toward.sin(), toward.cos(), 0.0));
        UnitQuaternion::from_axis_angle(&axis, self.tilt_deg.to_radians()) * turn
    }

    /// The flange pose of `grasp` (holding the object whose centre is `centre`) changed by
    /// this turn and tilt about the centre.
    pub fn apply(&self, grasp: &Isometry3<f64>, centre: &Vector3<f64>) -> Isometry3<f64> {
        let r = self.rotation();
        Isometry3::from_parts(
            Translation3::from(centre + r * (grasp.translation.vector - centre)),
            r * grasp.rotation,
        )
    }

    /// Within `freedom` (with a little slack for rounding).
    pub fn within(&self, freedom: &GraspFreedom) -> bool {
        self.turn_deg.abs() <= freedom.turn_deg + 1e-9 && self.tilt_deg <= freedom.tilt_deg + 1e-9
    }
}

/// Turns from 0 out to `limit_deg` either way in steps of [`TURN_STEP_DEG`] (the limit itself
/// included), nearest first.
fn turns(limit_deg: f64) -> Vec<f64> {
    let mut out = vec![0.0];
    let mut t = TURN_STEP_DEG;
    while t < limit_deg - 1e-9 {
        out.extend([t, -t]);
        t += TURN_STEP_DEG;
    }
    if limit_deg > 1e-9 {
        out.extend([limit_deg, -limit_deg]);
    }
    out
}

/// Every grasp to try within `turn_limit_deg` and `tilt_limit_deg`, in the order of trial.
pub fn candidates(turn_limit_deg: f64, tilt_limit_deg: f64) -> Vec<GraspChange> {
    let mut tilts = vec![(0.0, 0.0)];
    if tilt_limit_deg > 1e-9 {
        for magnitude in [0.5 * tilt_limit_deg, tilt_limit_deg] {
            for k in 0..TILT_DIRECTIONS {
                tilts.push((magnitude, 360.0 * k as f64 / TILT_DIRECTIONS as f64));
            }
        }
    }
    let mut out: Vec<GraspChange> = turns(turn_limit_deg)
        .into_iter()
        .flat_map(|turn_deg| {
            tilts
                .iter()
                .map(move |&(tilt_deg, tilt_toward_deg)| GraspChange {
                    turn_deg,
                    tilt_deg,
                    tilt_toward_deg,
                })
        })
        .collect();
    // Among equal costs the smaller tilt first, then the order above (nearer turns first,
    // counter-clockwise first; the sort is stable).
    out.sort_by(|a, b| {
        a.cost()
            .total_cmp(&b.cost())
            .then(a.tilt_deg.total_cmp(&b.tilt_deg))
    });
    out
}

/// How far `pose` has the object turned and tilted from `grasp` (both holding it, `grasp`
/// upright): the tilt is the angle of the held object's axis from the vertical, the turn the
/// rest of the rotation about the vertical.
pub fn change_between(grasp: &Isometry3<f64>, pose: &Isometry3<f64>) -> GraspChange {
    let r = pose.rotation * grasp.rotation.inverse();
    let axis = r * Vector3::z();
    let tilt = axis.z.clamp(-1.0, 1.0).acos();
    // The rotation without its tilt: the swing that takes z to `axis`, removed.
    let swing = UnitQuaternion::rotation_between(&Vector3::z(), &axis)
        .unwrap_or_else(UnitQuaternion::identity);
    let twist = swing.inverse() * r;
    let (_, _, yaw) = twist.euler_angles();
    GraspChange {
        turn_deg: yaw.to_degrees(),
        tilt_deg: tilt.to_degrees(),
        tilt_toward_deg: axis.y.atan2(axis.x).to_degrees(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn glass_grasp() -> (Isometry3<f64>, Vector3<f64>) {
        let centre = Vector3::new(0.5, 0.1, -0.24);
        let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 2.2);
        let flange = centre - (q * Vector3::z()) * 0.1;
        (Isometry3::from_parts(Translation3::from(flange), q), centre)
    }

    #[test]
    fn the_demonstrated_grasp_comes_first_then_turns_then_tilts() {
        let c = candidates(60.0, 10.0);
        assert_eq!(c[0], GraspChange::NONE);
        assert!(c.windows(2).all(|w| w[0].cost() <= w[1].cost()));
        assert!(c.iter().all(|g| g.within(&GraspFreedom::default())));
        // Both ends of the turn, and the full tilt in every direction.
        assert!(c.iter().any(|g| g.turn_deg == 60.0) && c.iter().any(|g| g.turn_deg == -60.0));
        assert_eq!(
            c.iter()
                .filter(|g| g.tilt_deg == 10.0 && g.turn_deg == 0.0)
                .count(),
            8
        );
        // A 15 deg turn comes before a 5 deg tilt, which costs as much.
        let first_tilt = c.iter().position(|g| g.tilt_deg > 0.0).unwrap();
        assert!(c[..first_tilt].iter().any(|g| g.turn_deg.abs() == 15.0));
        assert_eq!(candidates(0.0, 0.0), vec![GraspChange::NONE]);
    }

    #[test]
    fn a_change_keeps_the_hold_and_is_measured_back() {
        let (grasp, centre) = glass_grasp();
        let held = grasp.inverse() * nalgebra::Point3::from(centre);
        let up_in_hand = grasp.rotation.inverse() * Vector3::z();
        for change in [
            GraspChange {
                turn_deg: 35.0,
                tilt_deg: 0.0,
                tilt_toward_deg: 0.0,
            },
            GraspChange {
                turn_deg: -20.0,
                tilt_deg: 8.0,
                tilt_toward_deg: 135.0,
            },
        ] {
            let pose = change.apply(&grasp, &centre);
            // The object is where it was, in the hand where it was.
            assert!((pose * held - nalgebra::Point3::from(centre)).norm() < 1e-12);
            // It leans by the tilt, toward its direction.
            let axis = pose.rotation * up_in_hand;
            assert!((axis.z.min(1.0).acos().to_degrees() - change.tilt_deg).abs() < 1e-6);
            let back = change_between(&grasp, &pose);
            assert!((back.turn_deg - change.turn_deg).abs() < 1e-6, "{back:?}");
            assert!((back.tilt_deg - change.tilt_deg).abs() < 1e-6, "{back:?}");
            if change.tilt_deg > 0.0 {
                assert!((back.tilt_toward_deg - change.tilt_toward_deg).abs() < 1e-6);
            }
        }
    }
}
