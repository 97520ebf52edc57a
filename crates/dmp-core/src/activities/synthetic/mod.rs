//! Synthetic human-guided demonstrations of an activity: what a therapist guiding the arm would
//! record, for tests, benchmarks, the generalisation check and the robot simulator's playback
//! (no public 7-joint recordings of these activities exist).
//!
//! A trial starts at the rest posture. Each subtask is a hand path from where the previous one
//! ended to its goal through via points ([`path`]): lifted off the table when it leaves an
//! object, coming in along the grasp direction when it reaches one, arched over the table
//! otherwise; its duration grows with its length (longer reaches take longer, as in Fitts'
//! law), and the hand then holds still for a moment, which is where the service's segmentation
//! (10 % of peak speed) separates the subtasks. Every trial varies the goals by a few
//! millimetres, the via points by a centimetre, durations and pauses by a few percent. The path
//! is solved by damped-least-squares inverse kinematics at `ik_rate_hz` (each pose seeded with
//! the previous solution and pulled toward the rest posture, so the elbow moves the way a
//! guided arm settles), interpolated to the recording rate with a Catmull-Rom spline
//! (continuous velocity), and the joint sensors add white Gaussian noise.

pub mod path;
mod rng;

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::scene::{Scene, TABLE_Z_M};
use super::template::{ActivityTemplate, GoalAnchor};
use crate::kinematics::{forward, inverse_path, IkConfig, JointLimits, PathIkError, JOINTS};
use path::ViaPointPath;
use rng::Rng;

/// How demonstrations are generated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SyntheticConfig {
    /// Recording rate, Hz (the LWR 4+ records at up to 1 kHz).
    pub rate_hz: f64,
    /// Rate at which the hand path is solved by inverse kinematics, Hz (interpolated between).
    pub ik_rate_hz: f64,
    /// Standard deviation of the joint sensor noise, rad.
    pub noise_rad: f64,
    /// Standard deviation of the trial-to-trial variation of every goal, m (per axis).
    pub goal_jitter_m: f64,
    /// Standard deviation of the trial-to-trial variation of every via point, m (per axis).
    pub via_jitter_m: f64,
    /// Relative trial-to-trial variation of every duration and pause (uniform, +-).
    pub duration_jitter: f64,
    /// Duration of a subtask of zero length, s.
    pub base_duration_s: f64,
    /// Extra duration per metre of hand path, s/m.
    pub duration_per_m: f64,
    /// Stillness after each subtask, s.
    pub pause_s: f64,
    /// Height of the lift off the table and of the arch over it, m.
    pub lift_m: f64,
    /// Distance back along the grasp direction from which the hand comes in, m.
    pub approach_m: f64,
}

impl Default for SyntheticConfig {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            ik_rate_hz: 100.0,
            noise_rad: 2e-4,
            goal_jitter_m: 0.003,
            via_jitter_m: 0.01,
            duration_jitter: 0.08,
            base_duration_s: 1.1,
            duration_per_m: 2.0,
            pause_s: 0.5,
            lift_m: 0.05,
            approach_m: 0.08,
        }
    }
}

/// One generated trial.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticTrial {
    /// Seconds from the start, at the recording rate.
    pub times: Vec<f64>,
    /// Measured joint angles (with sensor noise), rad.
    pub joints: Vec<[f64; JOINTS]>,
    /// Flange poses by forward kinematics of the measured joints.
    pub poses: Vec<Isometry3<f64>>,
    /// Times that separate the subtasks (the middle of each pause), s.
    pub boundaries: Vec<f64>,
    /// The object positions of the scene the trial was recorded in.
    pub objects: BTreeMap<String, Vector3<f64>>,
}

/// Why a trial could not be generated.
#[derive(Debug, Error)]
pub enum SyntheticError {
    #[error("the scene has no position or grasp for '{0}'")]
    UnknownPlace(String),
    #[error("the path cannot be followed by the arm: {0}")]
    Unreachable(#[from] PathIkError),
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
}

/// A subtask's goal in the scene, and whether it is down at the table (so the hand lifts off
/// it, or comes in along the grasp direction).
struct Goal {
    pose: Isometry3<f64>,
    at_table: bool,
}

/// Goals within this height over the table are "at the table".
const NEAR_TABLE_M: f64 = 0.15;

fn at_table(pose: &Isometry3<f64>) -> bool {
    pose.translation.vector.z < TABLE_Z_M + NEAR_TABLE_M
}

/// The hand's goal pose of each subtask in `scene`: the grasp of an object where it stands, the
/// flange pose at a fixed place, or the rest pose.
pub fn subtask_goals(
    activity: &ActivityTemplate,
    scene: &Scene,
) -> Result<Vec<Isometry3<f64>>, SyntheticError> {
    Ok(goals(activity, scene)?
        .into_iter()
        .map(|g| g.pose)
        .collect())
}

fn goals(activity: &ActivityTemplate, scene: &Scene) -> Result<Vec<Goal>, SyntheticError> {
    activity
        .subtasks
        .iter()
        .map(|s| {
            let pose = match &s.goal {
                GoalAnchor::Object { object, .. } => scene
                    .grasp_pose(object)
                    .ok_or_else(|| SyntheticError::UnknownPlace(object.clone()))?,
                GoalAnchor::Fixed { place } if place == "rest" => scene.rest_pose(),
                GoalAnchor::Fixed { place } => *scene
                    .places
                    .get(place)
                    .ok_or_else(|| SyntheticError::UnknownPlace(place.clone()))?,
            };
            Ok(Goal {
                at_table: at_table(&pose),
                pose,
            })
        })
        .collect()
}

fn jitter(rng: &mut Rng, sigma: f64) -> Vector3<f64> {
    Vector3::new(rng.gaussian(), rng.gaussian(), rng.gaussian()) * sigma
}

/// Via points from `from` to `to`: lift off the table, come in along the grasp direction, or
/// arch over the table between two places in the air.
fn via_points(
    from: &Isometry3<f64>,
    from_table: bool,
    to: &Goal,
    cfg: &SyntheticConfig,
    rng: &mut Rng,
) -> Vec<Vector3<f64>> {
    let a = from.translation.vector;
    let b = to.pose.translation.vector;
    let up = Vector3::z();
    let mut via = vec![a];
    if from_table {
        via.push(a + up * cfg.lift_m + jitter(rng, cfg.via_jitter_m));
    }
    if to.at_table {
        // In from behind along the grasp direction's horizontal part, a little above: coming
        // down the tilted grasp axis would raise the wrist towards the shoulder, which near
        // the robot is where the elbow runs out of range.
        let mut approach = to.pose.rotation * Vector3::z();
        approach.z = 0.0;
        let approach = approach.try_normalize(1e-9).unwrap_or_else(Vector3::zeros);
        via.push(
            b - approach * cfg.approach_m + up * (0.5 * cfg.lift_m) + jitter(rng, cfg.via_jitter_m),
        );
    }
    if via.len() == 1 {
        via.push(0.5 * (a + b) + up * cfg.lift_m + jitter(rng, cfg.via_jitter_m));
    }
    via.push(b);
    via
}

impl SyntheticConfig {
    fn validate(&self) -> Result<(), SyntheticError> {
        let positive = [
            self.rate_hz,
            self.ik_rate_hz,
            self.base_duration_s,
            self.pause_s,
        ];
        let non_negative = [
            self.noise_rad,
            self.goal_jitter_m,
            self.via_jitter_m,
            self.duration_jitter,
            self.duration_per_m,
            self.lift_m,
            self.approach_m,
        ];
        if !positive.iter().all(|v| v.is_finite() && *v > 0.0)
            || !non_negative.iter().all(|v| v.is_finite() && *v >= 0.0)
            || self.duration_jitter >= 0.5
        {
            return Err(SyntheticError::InvalidConfig(
                "rates, base duration and pause must be positive; jitters, lift and approach non-negative; duration_jitter below 0.5".into(),
            ));
        }
        Ok(())
    }
}

/// Generates trial `seed` of `activity` in `scene`, starting and ending at rest.
pub fn generate_trial(
    activity: &ActivityTemplate,
    scene: &Scene,
    seed: u64,
    cfg: &SyntheticConfig,
) -> Result<SyntheticTrial, SyntheticError> {
    cfg.validate()?;
    let mut rng = Rng::new(seed);
    let goals = goals(activity, scene)?;
    let h = 1.0 / cfg.ik_rate_hz;
    // The hand path of the whole trial, sampled at the IK rate.
    let mut path: Vec<Isometry3<f64>> = Vec::new();
    let mut boundaries = Vec::new();
    let mut from = scene.rest_pose();
    let mut from_table = at_table(&from);
    let last = goals.len().saturating_sub(1);
    let mut t = 0.0;
    for (i, goal) in goals.iter().enumerate() {
        // The last subtask returns to the rest posture exactly: no jitter there.
        let mut pose = goal.pose;
        if i < last || i == 0 {
            pose.translation.vector += jitter(&mut rng, cfg.goal_jitter_m);
        }
        let goal = Goal {
            pose,
            at_table: goal.at_table,
        };
        let via = via_points(&from, from_table, &goal, cfg, &mut rng);
        let length = ViaPointPath::new(&via, from.rotation, goal.pose.rotation, 1.0).length();
        let stretch = 1.0 + cfg.duration_jitter * rng.symmetric();
        let duration = (cfg.base_duration_s + cfg.duration_per_m * length) * stretch;
        let movement = ViaPointPath::new(&via, from.rotation, goal.pose.rotation, duration);
        let pause = cfg.pause_s * (1.0 + cfg.duration_jitter * rng.symmetric());
        let hold = if i == last { 0.5 * pause } else { pause };
        let end = t + duration + hold;
        while (path.len() as f64) * h <= end + 1e-9 {
            let local = path.len() as f64 * h - t;
            path.push(movement.pose(local));
        }
        if i < last {
            boundaries.push(t + duration + 0.5 * pause);
        }
        t = end;
        from = goal.pose;
        from_table = goal.at_table;
    }
    let limits = JointLimits::default();
    let ik = IkConfig::default();
    let coarse = inverse_path(
        &path,
        &scene.rest_joints,
        Some(&scene.rest_joints),
        &limits,
        &ik,
    )?;
    let (times, joints) = resample(&coarse, h, cfg.rate_hz, cfg.noise_rad, &mut rng);
    let poses = joints.iter().map(forward).collect();
    Ok(SyntheticTrial {
        times,
        joints,
        poses,
        boundaries,
        objects: scene.objects.clone(),
    })
}

/// Trials `first_seed..first_seed + trials` of `activity` in `scene`.
pub fn generate_demonstration(
    activity: &ActivityTemplate,
    scene: &Scene,
    trials: usize,
    first_seed: u64,
    cfg: &SyntheticConfig,
) -> Result<Vec<SyntheticTrial>, SyntheticError> {
    (0..trials as u64)
        .map(|k| generate_trial(activity, scene, first_seed + k, cfg))
        .collect()
}

/// Catmull-Rom interpolation of joint samples `h` apart to `rate_hz` (continuous velocity), with
/// white sensor noise of standard deviation `noise`.
fn resample(
    coarse: &[[f64; JOINTS]],
    h: f64,
    rate_hz: f64,
    noise: f64,
    rng: &mut Rng,
) -> (Vec<f64>, Vec<[f64; JOINTS]>) {
    let n_out = ((coarse.len() - 1) as f64 * h * rate_hz + 1e-9).floor() as usize + 1;
    let mut times = Vec::with_capacity(n_out);
    let mut joints = Vec::with_capacity(n_out);
    for k in 0..n_out {
        let t = k as f64 / rate_hz;
        let x = t / h;
        let i = (x.floor() as usize).min(coarse.len() - 2);
        let f = x - i as f64;
        let p0 = coarse[i.saturating_sub(1)];
        let (p1, p2) = (coarse[i], coarse[i + 1]);
        let p3 = coarse[(i + 2).min(coarse.len() - 1)];
        let q: [f64; JOINTS] = std::array::from_fn(|j| {
            let (a, b, c, d) = (p0[j], p1[j], p2[j], p3[j]);
            let smooth = b + 0.5
                * f
                * (c - a + f * (2.0 * a - 5.0 * b + 4.0 * c - d + f * (3.0 * (b - c) + d - a)));
            smooth + noise * rng.gaussian()
        });
        times.push(t);
        joints.push(q);
    }
    (times, joints)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::activities::template::{builtin, BUILTIN};
    use crate::kinematics::pose_error;

    fn cfg() -> SyntheticConfig {
        SyntheticConfig {
            rate_hz: 200.0,
            ..Default::default()
        }
    }

    #[test]
    fn trials_are_reproducible_and_differ_between_seeds() {
        let drinking = builtin("drinking").unwrap();
        let scene = Scene::default();
        let a = generate_trial(&drinking, &scene, 1, &cfg()).unwrap();
        let b = generate_trial(&drinking, &scene, 1, &cfg()).unwrap();
        let c = generate_trial(&drinking, &scene, 2, &cfg()).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.joints, c.joints);
        assert_eq!(a.boundaries.len(), 3);
        assert_eq!(a.objects, scene.objects);
    }

    #[test]
    fn every_activity_reaches_its_goals_at_its_boundaries() {
        let scene = Scene::default();
        let limits = JointLimits::default();
        for name in BUILTIN {
            let activity = builtin(name).unwrap();
            let trial = generate_trial(&activity, &scene, 7, &cfg()).unwrap();
            assert_eq!(
                trial.boundaries.len(),
                activity.subtasks.len() - 1,
                "{name}"
            );
            let goals = subtask_goals(&activity, &scene).unwrap();
            let mut ends = trial.boundaries.clone();
            ends.push(trial.times[trial.times.len() - 1]);
            for (i, (t, goal)) in ends.iter().zip(&goals).enumerate() {
                let k = trial
                    .times
                    .partition_point(|s| s < t)
                    .min(trial.times.len() - 1);
                let e = pose_error(goal, &trial.poses[k]);
                // Goal jitter (3 mm per axis) and sensor noise, nothing more.
                assert!(
                    e.fixed_rows::<3>(0).norm() < 0.02,
                    "{name} subtask {i}: {e}"
                );
                assert!(
                    e.fixed_rows::<3>(3).norm() < 0.01,
                    "{name} subtask {i}: {e}"
                );
            }
            for q in &trial.joints {
                limits.check_position(q, 0.0).unwrap();
            }
            let first = pose_error(&scene.rest_pose(), &trial.poses[0]);
            assert!(
                first.norm() < 0.005,
                "{name} starts away from rest: {first}"
            );
        }
    }

    #[test]
    fn hand_rests_at_each_boundary_and_moves_between() {
        let drinking = builtin("drinking").unwrap();
        // Without sensor noise: differentiated, 0.2 mrad of noise alone reads as centimetres
        // per second at 200 Hz (the noise has its own test).
        let still = SyntheticConfig {
            noise_rad: 0.0,
            ..cfg()
        };
        let trial = generate_trial(&drinking, &Scene::default(), 3, &still).unwrap();
        let speed = |k: usize| {
            (trial.poses[k + 1].translation.vector - trial.poses[k - 1].translation.vector).norm()
                / (trial.times[k + 1] - trial.times[k - 1])
        };
        let n = trial.times.len();
        let peak = (1..n - 1).map(speed).fold(0.0, f64::max);
        assert!(peak > 0.2 && peak < 1.5, "peak hand speed {peak} m/s");
        for b in &trial.boundaries {
            let k = trial.times.partition_point(|s| s < b);
            assert!(speed(k) < 0.05 * peak, "moving at the boundary {b}");
        }
    }

    #[test]
    fn sensor_noise_has_the_configured_size() {
        let drinking = builtin("drinking").unwrap();
        let scene = Scene::default();
        let noisy = SyntheticConfig {
            noise_rad: 1e-3,
            ..cfg()
        };
        let a = generate_trial(&drinking, &scene, 5, &noisy).unwrap();
        let b = generate_trial(
            &drinking,
            &scene,
            5,
            &SyntheticConfig {
                noise_rad: 0.0,
                ..noisy
            },
        )
        .unwrap();
        let d: Vec<f64> = a
            .joints
            .iter()
            .zip(&b.joints)
            .flat_map(|(x, y)| x.iter().zip(y).map(|(u, v)| u - v))
            .collect();
        let rms = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
        assert!((rms - 1e-3).abs() < 1e-4, "noise rms {rms}");
    }

    #[test]
    fn unknown_objects_and_bad_configurations_are_refused() {
        let mut activity = builtin("drinking").unwrap();
        activity.subtasks[0].goal = GoalAnchor::Object {
            object: "teapot".into(),
            grasp: Default::default(),
        };
        assert!(matches!(
            generate_trial(&activity, &Scene::default(), 1, &cfg()),
            Err(SyntheticError::UnknownPlace(p)) if p == "teapot"
        ));
        let bad = SyntheticConfig {
            rate_hz: 0.0,
            ..cfg()
        };
        assert!(matches!(
            generate_trial(&builtin("drinking").unwrap(), &Scene::default(), 1, &bad),
            Err(SyntheticError::InvalidConfig(_))
        ));
    }
}
