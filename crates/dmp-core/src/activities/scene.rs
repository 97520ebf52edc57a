//! The scene of an activity: a table in front of a seated person, the robot beside it, the
//! objects on the table, the fixed places (the person's mouth, where the cutlery lies, the glass
//! to be filled) and the arm's rest posture.
//!
//! Base frame of the LWR 4+: origin at the base, x across the table (away from the robot's
//! mount), y to the robot's left, z up; metres. The person sits on the robot's right (negative
//! y), facing the table.
//!
//! **Choice: the base stands 0.30 m above the table top** (a stand at the table's side), not on
//! the table itself. The elbow limit of the LWR 4+ (A4 at +-120 deg, less the 5 deg margin the
//! inverse kinematics keeps) stops the wrist from coming closer than 0.425 m to the shoulder, and
//! the stretched arm ends 0.79 m from it. With the base on the table top that annulus is 0.39 m
//! wide at the height of a glass, so no 0.4 m x 0.4 m grid of object positions (the paper's
//! 5 x 5 grid, 0.1 m apart) fits in it; 0.30 m lower, the objects sit well below the shoulder and
//! the annulus is wide enough for every grid position of all three activities, if only just at
//! the far corners. Each object is recorded at its own spot across the table
//! ([`RECORDING_SPOTS`]: the glass 0.54 m from the base, the bottle 0.53 m, the plate 0.51 m),
//! the middle of the range of spots at which its 5 x 5 grid fits the arm, measured with the
//! generalisation check on four seeds of the generator: nearer, moving the hand between an
//! object on the row nearest the robot and the mouth or the rest posture brings the wrist
//! within the elbow's margin of the shoulder (deeper than a path may be bent); farther, the
//! hand at the far corners, where the trials really ended their grasps, is beyond the
//! stretched arm or its wrist's range. (These spots were measured once the learned targets were
//! where the trials really ended each subtask; the earlier single spot at 0.56 m fitted only
//! because targets then stopped 1 to 3.6 cm short of the grasp.)
//! (mouth, cutlery, glass to fill) keep the hand at least 0.44 m from the shoulder.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::binding::bearing_turn;
use crate::kinematics::{forward, JOINTS};

/// Height of the table top in the base frame, m (the base stands this far above it).
pub const TABLE_Z_M: f64 = -0.30;

/// Where each activity's object is recorded (x, y in m, base frame): the middle of the
/// reachable part of the table for that object and its grasp (see the module).
pub const RECORDING_SPOTS: [(&str, [f64; 2]); 3] = [
    ("glass", [0.54, 0.0]),
    ("plate", [0.51, 0.0]),
    ("bottle", [0.53, 0.0]),
];

/// Where `object` is recorded, x and y (m); objects of no built-in activity at the glass's.
pub fn recording_spot(object: &str) -> [f64; 2] {
    RECORDING_SPOTS
        .iter()
        .find(|(name, _)| *name == object)
        .map_or(RECORDING_SPOTS[0].1, |(_, spot)| *spot)
}

/// How the hand holds an object: the flange pose relative to the object's centre, in axes
/// parallel to the base frame (objects are points: they have a position, not an orientation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    /// Flange position minus object centre, m.
    pub offset: Vector3<f64>,
    /// Flange orientation while holding the object.
    pub orientation: UnitQuaternion<f64>,
}

/// Object positions, how they are held, the fixed places, and the rest posture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// Centre of each object on the table, base frame, m.
    pub objects: BTreeMap<String, Vector3<f64>>,
    /// How the hand holds each object.
    pub grasps: BTreeMap<String, Grasp>,
    /// The flange pose at each fixed place other than the rest posture.
    pub places: BTreeMap<String, Isometry3<f64>>,
    /// Joint angles of the arm at rest (rad).
    pub rest_joints: [f64; JOINTS],
}

/// The flange tilted `pitch` below the horizontal, pointing across the table (+x), rolled by
/// `roll` about its own axis.
fn hand(pitch_rad: f64, roll_rad: f64) -> UnitQuaternion<f64> {
    let point = UnitQuaternion::from_axis_angle(
        &Vector3::y_axis(),
        std::f64::consts::FRAC_PI_2 + pitch_rad,
    );
    point * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll_rad)
}

/// A grasp whose flange is `reach_m` back from the object's centre along the approach
/// direction (the gripper's length) and `above_m` over it.
fn grasp(pitch_rad: f64, reach_m: f64, above_m: f64) -> Grasp {
    let orientation = hand(pitch_rad, 0.0);
    let approach = orientation * Vector3::z();
    Grasp {
        offset: -approach * reach_m + Vector3::z() * above_m,
        orientation,
    }
}

fn at(p: [f64; 3], q: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), q)
}

impl Default for Scene {
    fn default() -> Self {
        let table = TABLE_Z_M;
        let mut objects = BTreeMap::new();
        // Centres: a glass 12 cm tall, a plate, a bottle 24 cm tall.
        for (name, height) in [("glass", 0.06), ("plate", 0.02), ("bottle", 0.12)] {
            let [x, y] = recording_spot(name);
            objects.insert(name.to_string(), Vector3::new(x, y, table + height));
        }
        let mut grasps = BTreeMap::new();
        // The glass and the bottle are held from the side, the hand pitched 40 deg down (the
        // bottle low, near its base); the spoon reaches into the plate pitched 60 deg down.
        // (At 30 deg the wrist runs out of range at the far corners of the grid.)
        let side = 40f64.to_radians();
        grasps.insert("glass".to_string(), grasp(side, 0.10, 0.0));
        grasps.insert("bottle".to_string(), grasp(side, 0.10, -0.05));
        grasps.insert("plate".to_string(), grasp(60f64.to_radians(), 0.12, 0.0));
        let mut places = BTreeMap::new();
        // The mouth of the person seated on the robot's right, 0.45 m above the table; the
        // glass arrives tilted towards them.
        places.insert(
            "mouth".to_string(),
            at([0.55, -0.40, table + 0.45], hand(side, -0.5)),
        );
        // The cutlery lies to the left of the plate's spot.
        places.insert(
            "cutlery".to_string(),
            at([0.45, 0.30, table + 0.08], hand(60f64.to_radians(), 0.0)),
        );
        // The glass to be filled stands to the right; the bottle pours rolled by 100 deg.
        places.insert(
            "glass to fill".to_string(),
            at(
                [0.50, -0.25, table + 0.28],
                hand(side, -100f64.to_radians()),
            ),
        );
        Self {
            objects,
            grasps,
            places,
            rest_joints: REST_JOINTS,
        }
    }
}

/// The rest posture: the hand parked near the robot, over the table, elbow up.
pub const REST_JOINTS: [f64; JOINTS] = [0.45, -1.6, 0.4, 1.6, 0.6, 1.25, -0.35];

impl Scene {
    /// The flange pose at rest.
    pub fn rest_pose(&self) -> Isometry3<f64> {
        forward(&self.rest_joints)
    }

    /// The flange pose holding `object` where it stands now: the grasp as defined at the
    /// recording spot, turned with the object's bearing as a planned goal is
    /// ([`bearing_turn`]).
    pub fn grasp_pose(&self, object: &str) -> Option<Isometry3<f64>> {
        let p = self.objects.get(object)?;
        let g = self.grasps.get(object)?;
        let [x, y] = recording_spot(object);
        let turn = bearing_turn(&Vector3::new(x, y, p.z), p);
        Some(Isometry3::from_parts(
            Translation3::from(p + turn * g.offset),
            turn * g.orientation,
        ))
    }

    /// The same scene with every object in `moved` displaced by `by` (m).
    pub fn displaced(&self, moved: &[&str], by: Vector3<f64>) -> Scene {
        let mut out = self.clone();
        for name in moved {
            if let Some(p) = out.objects.get_mut(*name) {
                *p += by;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::activities::template::{builtin, GoalAnchor, BUILTIN};
    use crate::kinematics::{inverse, IkConfig, JointLimits};

    #[test]
    fn every_fixed_place_is_reachable_for_every_activity() {
        // The grid positions of the objects are checked where the planner meets them: with
        // the goals of an uploaded demonstration (tests/service/activities.rs), because at the
        // far corners they are at the edge of the arm's reach and millimetres of the
        // demonstration's grasp decide.
        let scene = Scene::default();
        let limits = JointLimits::default();
        let ik = IkConfig::default();
        for name in BUILTIN {
            let activity = builtin(name).unwrap();
            for s in &activity.subtasks {
                if let GoalAnchor::Fixed { place } = &s.goal {
                    if place != "rest" {
                        let pose = scene.places[place];
                        inverse(&pose, &scene.rest_joints, &scene.rest_joints, &limits, &ik)
                            .unwrap_or_else(|e| panic!("{name}: {place} unreachable: {e}"));
                    }
                }
            }
        }
    }

    #[test]
    fn objects_sit_on_the_table_about_half_a_metre_from_the_base() {
        let scene = Scene::default();
        for (name, p) in &scene.objects {
            let d = p.norm();
            assert!((0.3..=0.65).contains(&d), "{name} is {d} m from the base");
            assert!(
                p.z > TABLE_Z_M && p.z < TABLE_Z_M + 0.2,
                "{name} is not on the table"
            );
        }
    }
}
