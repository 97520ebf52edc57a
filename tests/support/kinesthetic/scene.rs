//! The scenes of this generator, drawn per seed: how far below the robot's base the table is,
//! where on it the activity's object stands (0.35 to 0.65 m from the base, to the robot's left
//! or right of the person's place), how the hand holds it, where the person's mouth is, and the
//! arm's rest posture.
//!
//! Base frame of the LWR 4+: x across the table, y to the robot's left, z up, metres; the person
//! sits on the robot's right.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::rng::Rng;
use dmp_planner::activities::GoalAnchor;
use dmp_planner::kinematics::{forward, JOINTS};

/// The rest posture every scene's is drawn around (the hand parked near the robot).
const REST: [f64; JOINTS] = [0.4, -1.55, 0.35, 1.65, 0.55, 1.2, -0.3];

/// One scene.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Height of the table top in the base frame, m.
    pub table_z: f64,
    /// Each object's centre where it was recorded.
    pub objects: BTreeMap<String, Vector3<f64>>,
    /// The flange pose holding each object where it was recorded.
    pub grasps: BTreeMap<String, Isometry3<f64>>,
    /// The flange pose at every fixed place, `rest` included.
    pub places: BTreeMap<String, Isometry3<f64>>,
    pub rest_joints: [f64; JOINTS],
    /// The person's usual hand speed, m/s (mean over a movement).
    pub tempo_m_s: f64,
}

/// The flange pointing along the heading `heading` (about the vertical from +x), tilted
/// `pitch` below the horizontal, rolled `roll` about its own axis.
pub fn hand(heading: f64, pitch: f64, roll: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), heading)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2 + pitch)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll)
}

fn pose(p: Vector3<f64>, q: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(p), q)
}

impl Scene {
    /// The scene of `seed`; `attempt` draws another one for the same seed (when the first
    /// cannot be demonstrated by the arm). Odd seeds put the object to the robot's right of the
    /// person's place line, even ones to its left.
    pub fn draw(seed: u64, attempt: u64) -> Scene {
        let mut rng = Rng::new(seed.wrapping_mul(1_000_003).wrapping_add(attempt));
        let table_z = rng.range(-0.36, -0.24);
        let distance = rng.range(0.35, 0.65);
        let side = if seed % 2 == 1 { -1.0 } else { 1.0 };
        let bearing = side * rng.range(0.0, 30f64.to_radians());
        let spot = Vector3::new(distance * bearing.cos(), distance * bearing.sin(), 0.0);
        let mut objects = BTreeMap::new();
        objects.insert("glass".to_string(), spot + Vector3::z() * (table_z + 0.06));
        objects.insert("bottle".to_string(), spot + Vector3::z() * (table_z + 0.12));
        objects.insert("plate".to_string(), spot + Vector3::z() * (table_z + 0.02));
        let mut grasps = BTreeMap::new();
        // Held from the side, pointing roughly away from the robot, pitched down; the flange
        // `reach` back from the centre along its axis, `above` over it.
        let mut grasp = |name: &str, pitch: f64, reach: f64, above: f64, rng: &mut Rng| {
            let c = objects[name];
            let heading = c.y.atan2(c.x) + rng.range(-20f64.to_radians(), 20f64.to_radians());
            let q = hand(heading, pitch, rng.range(-0.15, 0.15));
            let axis = q * Vector3::z();
            grasps.insert(
                name.to_string(),
                pose(c - axis * reach + Vector3::z() * above, q),
            );
        };
        grasp(
            "glass",
            rng.range(30f64, 50f64).to_radians(),
            rng.range(0.09, 0.11),
            0.0,
            &mut rng,
        );
        grasp(
            "bottle",
            rng.range(30f64, 50f64).to_radians(),
            rng.range(0.09, 0.11),
            -0.05,
            &mut rng,
        );
        grasp(
            "plate",
            rng.range(52f64, 65f64).to_radians(),
            rng.range(0.11, 0.13),
            0.0,
            &mut rng,
        );
        let mut places = BTreeMap::new();
        places.insert(
            "mouth".to_string(),
            pose(
                Vector3::new(
                    rng.range(0.45, 0.60),
                    rng.range(-0.45, -0.35),
                    table_z + rng.range(0.40, 0.50),
                ),
                hand(
                    rng.range(-0.6, 0.0),
                    rng.range(30f64, 45f64).to_radians(),
                    rng.range(-0.7, -0.3),
                ),
            ),
        );
        places.insert(
            "cutlery".to_string(),
            pose(
                Vector3::new(rng.range(0.40, 0.50), rng.range(0.22, 0.32), table_z + 0.08),
                hand(
                    rng.range(0.0, 0.35),
                    rng.range(55f64, 65f64).to_radians(),
                    0.0,
                ),
            ),
        );
        places.insert(
            "glass to fill".to_string(),
            pose(
                Vector3::new(
                    rng.range(0.45, 0.55),
                    rng.range(-0.30, -0.20),
                    table_z + rng.range(0.26, 0.30),
                ),
                hand(
                    rng.range(-0.35, 0.0),
                    40f64.to_radians(),
                    -100f64.to_radians(),
                ),
            ),
        );
        let rest_joints: [f64; JOINTS] = std::array::from_fn(|j| REST[j] + rng.range(-0.08, 0.08));
        places.insert("rest".to_string(), forward(&rest_joints));
        Scene {
            table_z,
            objects,
            grasps,
            places,
            rest_joints,
            tempo_m_s: rng.range(0.22, 0.42),
        }
    }

    /// Where a subtask of this anchor ends.
    pub fn goal(&self, anchor: &GoalAnchor) -> Isometry3<f64> {
        match anchor {
            GoalAnchor::Object { object, .. } => self.grasps[object],
            GoalAnchor::Fixed { place } => self.places[place],
        }
    }

    /// The held object's centre in the flange frame, and its axis (vertical when it stands on
    /// the table) in the flange frame: what a hand pose says about where the object is.
    pub fn held(&self, object: &str) -> (Vector3<f64>, Vector3<f64>) {
        let g = self.grasps[object];
        let inv = g.rotation.inverse();
        (
            inv * (self.objects[object] - g.translation.vector),
            inv * Vector3::z(),
        )
    }

    /// The grasp of `object` standing at `at`, as the robot sees the demonstrated one: turned
    /// about the vertical through the object by the change of its bearing from the base.
    pub fn grasp_at(&self, object: &str, at: &Vector3<f64>) -> Isometry3<f64> {
        let was = self.objects[object];
        let g = self.grasps[object];
        let turn = UnitQuaternion::from_axis_angle(
            &Vector3::z_axis(),
            at.y.atan2(at.x) - was.y.atan2(was.x),
        );
        pose(at + turn * (g.translation.vector - was), turn * g.rotation)
    }
}
