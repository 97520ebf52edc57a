//! A second generator of kinesthetic demonstrations of drinking, eating and pouring,
//! independent of the service's own (`crates/dmp-core/src/activities/synthetic/`), so that the planner can be
//! judged on demonstrations it was not tuned on. Where the two differ:
//!
//! | | `crates/dmp-core/src/activities/synthetic/` | this generator |
//! |---|---|---|
//! | scene | one, fixed | drawn per seed ([`scene`]): the table 0.24-0.36 m below the base, the object 0.35-0.65 m from it on either side, grasps pitched 30-50 deg (the spoon 52-65) and turned up to 20 deg off the line from the base, the mouth, the places and the rest posture varied |
//! | hand path | via points (lift, arch, approach) on a Catmull-Rom spline | the chord bent like a LASA handwriting shape, 3-12 cm deep, in a plane turned about the chord ([`shapes`]) |
//! | speed | minimum jerk: one peak in the middle | skewed bells and two-peaked profiles ([`timing`]); the person's tempo 0.22-0.42 m/s on average, so that some movements are faster than the robot's velocity limits |
//! | pauses | 0.5 s, +-8 % | 0.2-0.9 s, drawn for every trial and boundary; holds of 0.2-0.6 s at the start and end |
//! | trial variation | goals 3 mm, via points 1 cm, durations 8 % | goals 4 mm, durations 15 %, the profile's shape a little |
//! | joints | IK at 100 Hz pulled toward rest, Catmull-Rom to the rate | IK at 200 Hz from the previous solution with no posture pull (the elbow goes where it is pushed), a natural cubic spline to the rate |
//! | sensors | white noise | white noise and an 8-12 Hz tremor |
//!
//! What it shares with the service: the LWR 4+ kinematics and limits (the robot is the robot)
//! and the activities' subtasks (what drinking is).

#![allow(dead_code)] // each test target uses its own part of the generator

pub mod rng;
pub mod scene;
pub mod shapes;
mod spline;
pub mod timing;

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Translation3, Vector3};
use serde_json::{json, Value};

use dmp_planner::activities::{builtin, ActivityTemplate, GoalAnchor};
use dmp_planner::kinematics::{forward, inverse, IkConfig, JointLimits, JOINTS};
use rng::Rng;
pub use scene::Scene;
use shapes::{bends, HandPath};
use timing::Profile;

/// How demonstrations are generated.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    pub trials: usize,
    /// Recording rate, Hz.
    pub rate_hz: f64,
    /// Rate the hand path is solved at, Hz.
    pub ik_rate_hz: f64,
    /// White joint sensor noise, rad (standard deviation).
    pub noise_rad: f64,
    /// Amplitude of the tremor on every joint, rad.
    pub tremor_rad: f64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            trials: 5,
            rate_hz: 1000.0,
            ik_rate_hz: 200.0,
            noise_rad: 2.5e-4,
            tremor_rad: 1e-4,
        }
    }
}

/// One trial.
#[derive(Debug, Clone)]
pub struct Trial {
    pub times: Vec<f64>,
    /// Measured joints (noise and tremor included), rad.
    pub joints: Vec<[f64; JOINTS]>,
    /// The middle of each pause between two subtasks, s (one fewer than the subtasks).
    pub boundaries: Vec<f64>,
    /// When each subtask's movement starts and ends, s.
    pub movements: Vec<(f64, f64)>,
    /// The hand pose each subtask ended at (the scene's goal, varied for this trial).
    pub ends: Vec<Isometry3<f64>>,
    /// Largest joint speed of the trial as a fraction of its limit.
    pub velocity_ratio: f64,
}

/// A demonstration: the scene it was recorded in and its trials.
#[derive(Debug, Clone)]
pub struct Demonstration {
    pub activity: ActivityTemplate,
    pub seed: u64,
    /// Scenes drawn for the seed before this one could be demonstrated.
    pub attempt: u64,
    pub scene: Scene,
    /// Each subtask's speed profile as the person does it (each trial varies it a little).
    pub profiles: Vec<Profile>,
    pub trials: Vec<Trial>,
}

/// Which boundaries an upload carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Boundaries {
    /// None: the service segments each trial itself.
    None,
    /// One list: each boundary the mean over the trials.
    Mean,
    /// One list per trial.
    PerTrial,
}

/// Fastest joint speed of a trial, as a fraction of its limit: a person guiding the arm can
/// move it faster than the robot may move itself, but a solution above this jumped.
const MAX_VELOCITY_RATIO: f64 = 2.0;

/// Most scenes drawn for one seed before giving up.
const ATTEMPTS: u64 = 40;

/// The demonstration of `activity` (drinking, eating or pouring) for `seed`: the first scene
/// drawn for the seed in which every trial can be demonstrated by the arm.
pub fn demonstration(activity: &str, seed: u64, cfg: &Config) -> Demonstration {
    let template = builtin(activity).unwrap_or_else(|| panic!("{activity} is not built in"));
    for attempt in 0..ATTEMPTS {
        let scene = Scene::draw(seed, attempt);
        let mut rng = Rng::new(seed).fork(attempt + 1);
        let plan = SubtaskPlan::draw(&template, &scene, &mut rng);
        let trials: Option<Vec<Trial>> = (0..cfg.trials)
            .map(|k| trial(&template, &scene, &plan, &mut rng.fork(k as u64 + 100), cfg))
            .collect();
        if let Some(trials) = trials {
            return Demonstration {
                activity: template,
                seed,
                attempt,
                scene,
                profiles: plan.subtasks.iter().map(|s| s.profile).collect(),
                trials,
            };
        }
    }
    panic!("{activity}, seed {seed}: no scene of {ATTEMPTS} could be demonstrated");
}

/// What every trial of a demonstration shares about each subtask: its path family and
/// profile (the person's way of doing it).
struct SubtaskPlan {
    subtasks: Vec<SubtaskStyle>,
}

struct SubtaskStyle {
    bend: usize,
    depth_m: f64,
    plane_rad: f64,
    pull: f64,
    profile: Profile,
    /// The subtask's speed relative to the person's tempo.
    pace: f64,
}

impl SubtaskPlan {
    fn draw(activity: &ActivityTemplate, _scene: &Scene, rng: &mut Rng) -> SubtaskPlan {
        let n = bends().len();
        SubtaskPlan {
            subtasks: activity
                .subtasks
                .iter()
                .map(|_| SubtaskStyle {
                    bend: rng.below(n),
                    depth_m: rng.range(0.03, 0.12),
                    plane_rad: rng.range(-1.0, 1.0),
                    pull: rng.range(0.2, 0.6),
                    profile: Profile::draw(rng),
                    pace: rng.range(0.8, 1.3),
                })
                .collect(),
        }
    }
}

fn jitter(rng: &mut Rng, sigma: f64) -> Vector3<f64> {
    Vector3::new(rng.normal(), rng.normal(), rng.normal()) * sigma
}

/// One trial, `None` if the arm cannot follow it.
fn trial(
    activity: &ActivityTemplate,
    scene: &Scene,
    plan: &SubtaskPlan,
    rng: &mut Rng,
    cfg: &Config,
) -> Option<Trial> {
    let h = 1.0 / cfg.ik_rate_hz;
    let rest = scene.places["rest"];
    let mut poses: Vec<Isometry3<f64>> = Vec::new();
    let hold = |poses: &mut Vec<Isometry3<f64>>, p: &Isometry3<f64>, seconds: f64| {
        for _ in 0..(seconds / h).round() as usize {
            poses.push(*p);
        }
    };
    hold(&mut poses, &rest, rng.range(0.2, 0.6));
    let last = activity.subtasks.len() - 1;
    let (mut boundaries, mut movements, mut ends) = (Vec::new(), Vec::new(), Vec::new());
    let mut from = rest;
    for (i, (s, style)) in activity.subtasks.iter().zip(&plan.subtasks).enumerate() {
        let mut to = scene.goal(&s.goal);
        if i < last {
            to.translation.vector += jitter(rng, 0.004);
        }
        let floor = scene.table_z + 0.05;
        let path = HandPath::new(
            from.translation.vector,
            to.translation.vector,
            &bends()[style.bend],
            style.depth_m,
            style.plane_rad,
            style.pull,
            floor,
        );
        let profile = style.profile.varied(rng).progress();
        let speed = scene.tempo_m_s * style.pace;
        let duration = (path.length() / speed).max(0.9) * (1.0 + rng.range(-0.15, 0.15));
        let t0 = poses.len() as f64 * h;
        let steps = (duration / h).round().max(2.0) as usize;
        for k in 1..=steps {
            let u = k as f64 / steps as f64;
            let s = profile.at(u);
            // The hand turns a little ahead of its path.
            let turn = 1.0 - (1.0 - s).powf(1.4);
            poses.push(Isometry3::from_parts(
                Translation3::from(path.at(s)),
                from.rotation.slerp(&to.rotation, turn),
            ));
        }
        let t1 = poses.len() as f64 * h;
        movements.push((t0, t1));
        ends.push(to);
        let pause = if i == last {
            rng.range(0.2, 0.6)
        } else {
            rng.range(0.2, 0.9)
        };
        hold(&mut poses, &to, pause);
        if i < last {
            boundaries.push(t1 + 0.5 * pause);
        }
        from = to;
    }
    let limits = JointLimits::default();
    let ik = IkConfig {
        restarts: 0,
        ..IkConfig::default()
    };
    let mut q = scene.rest_joints;
    let mut coarse: Vec<[f64; JOINTS]> = Vec::with_capacity(poses.len());
    for p in &poses {
        q = inverse(p, &q, &q, &limits, &ik).ok()?;
        coarse.push(q);
    }
    let velocity_ratio = coarse
        .windows(2)
        .map(|w| {
            let v: [f64; JOINTS] = std::array::from_fn(|j| (w[1][j] - w[0][j]) / h);
            limits.velocity_ratio(&v)
        })
        .fold(0.0, f64::max);
    // A solution that jumps (the arm flipping to another branch near a singularity) is not
    // something a person could have guided: another scene is drawn.
    if velocity_ratio > MAX_VELOCITY_RATIO {
        return None;
    }
    let columns: Vec<Vec<f64>> = (0..JOINTS)
        .map(|j| {
            let y: Vec<f64> = coarse.iter().map(|q| q[j]).collect();
            spline::resample(&y, h, cfg.rate_hz)
        })
        .collect();
    let n = columns[0].len();
    let tremor: Vec<(f64, f64)> = (0..JOINTS)
        .map(|_| (rng.range(8.0, 12.0), rng.range(0.0, std::f64::consts::TAU)))
        .collect();
    let times: Vec<f64> = (0..n).map(|k| k as f64 / cfg.rate_hz).collect();
    let joints = (0..n)
        .map(|k| {
            std::array::from_fn(|j| {
                let (f, phase) = tremor[j];
                columns[j][k]
                    + cfg.tremor_rad * (std::f64::consts::TAU * f * times[k] + phase).sin()
                    + cfg.noise_rad * rng.normal()
            })
        })
        .collect();
    Some(Trial {
        times,
        joints,
        boundaries,
        movements,
        ends,
        velocity_ratio,
    })
}

impl Demonstration {
    /// Where the activity's objects stood, as an upload names them.
    pub fn objects(&self) -> BTreeMap<String, Vector3<f64>> {
        self.scene.objects.clone()
    }

    /// The object whose position moves this activity's goals.
    pub fn moved_object(&self) -> String {
        self.activity
            .subtasks
            .iter()
            .find_map(|s| match &s.goal {
                GoalAnchor::Object { object, .. } => Some(object.clone()),
                GoalAnchor::Fixed { .. } => None,
            })
            .expect("the built-in activities move an object")
    }

    /// The service's JSON upload of the demonstration, with the objects' positions and the
    /// boundaries `boundaries` asks for.
    pub fn upload(&self, boundaries: Boundaries) -> Value {
        let objects: serde_json::Map<String, Value> = self
            .scene
            .objects
            .iter()
            .map(|(k, v)| (k.clone(), json!([v.x, v.y, v.z])))
            .collect();
        let mut body = json!({
            "trials": self
                .trials
                .iter()
                .map(|t| json!({ "t": t.times, "joints": t.joints }))
                .collect::<Vec<_>>(),
            "objects": objects,
        });
        match boundaries {
            Boundaries::None => {}
            Boundaries::Mean => {
                let n = self.trials.len() as f64;
                let mean: Vec<f64> = (0..self.trials[0].boundaries.len())
                    .map(|i| self.trials.iter().map(|t| t.boundaries[i]).sum::<f64>() / n)
                    .collect();
                body["boundaries"] = json!(mean);
            }
            Boundaries::PerTrial => {
                body["boundaries"] = json!(self
                    .trials
                    .iter()
                    .map(|t| &t.boundaries)
                    .collect::<Vec<_>>());
            }
        }
        body
    }

    /// Largest joint speed over the trials as a fraction of its limit.
    pub fn velocity_ratio(&self) -> f64 {
        self.trials
            .iter()
            .map(|t| t.velocity_ratio)
            .fold(0.0, f64::max)
    }

    /// The hand's path of subtask `i` in each trial (times and positions, forward kinematics of
    /// the measured joints), from the trial's own boundaries (the middle of the pauses around
    /// it): what the patient's shape of that subtask is measured on, independent of how the
    /// service segments and averages.
    pub fn subtask_hands(&self, i: usize) -> Vec<(Vec<f64>, Vec<Vector3<f64>>)> {
        self.trials
            .iter()
            .map(|t| {
                let end = t.times[t.times.len() - 1];
                let a = if i == 0 { 0.0 } else { t.boundaries[i - 1] };
                let b = t.boundaries.get(i).copied().unwrap_or(end);
                let (ka, kb) = (
                    t.times.partition_point(|s| *s < a),
                    t.times.partition_point(|s| *s < b).min(t.times.len() - 1),
                );
                let hand = t.joints[ka..=kb]
                    .iter()
                    .map(|q| forward(q).translation.vector)
                    .collect();
                (t.times[ka..=kb].to_vec(), hand)
            })
            .collect()
    }
}
