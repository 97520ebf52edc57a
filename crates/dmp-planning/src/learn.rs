//! The learning pipeline of an upload (paper III.B): low-pass filter, segment into subtasks,
//! average the trials of each subtask, learn it in joint space and in Cartesian space (the
//! flange pose recorded, or by LWR 4+ forward kinematics).

use super::codec::{split_cartesian, split_joint};
use super::keep_shape::keep_speed_profile;
use super::{LearnSettings, CARTESIAN_COLUMNS};
use crate::error::{code, PlanError};
use crate::model::{Boundaries, LearnedModel, RawTrial, Space, SubtaskModel};
use dmp_core::activities::{ActivityBinding, ActivityTemplate, SubtaskRecording};
use dmp_core::dmp::preprocess::{
    align_trials, low_pass, retimed, segment, speed_time_map, SegmentOptions,
};
use dmp_core::dmp::segmentation::{movement_landmarks, segment_into, SegmentationOptions};
use dmp_core::dmp::{learn_cartesian, CartesianDemo, DimensionReport, DmpError, Pose, Trajectory};
use dmp_core::kinematics::forward::pose_from_joints;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde_json::json;
use std::collections::BTreeMap;
use std::ops::Range;

/// Fewer samples than this per trial cannot be learned (the core needs 10 per subtask).
pub const MIN_SAMPLES: usize = 10;

/// The sample ranges of a trial's subtasks cut at `boundaries` (seconds from its first
/// sample): each boundary falls on the first sample at or after it, and adjacent ranges share
/// that sample, so the subtasks chain.
pub fn subtask_ranges_at(times: &[f64], boundaries: &[f64]) -> Vec<std::ops::Range<usize>> {
    let t0 = times[0];
    let last = times.len() - 1;
    let mut cuts = vec![0];
    for &x in boundaries {
        cuts.push(times.partition_point(|&s| s - t0 < x).min(last));
    }
    cuts.push(last);
    cuts.windows(2).map(|w| w[0]..w[1] + 1).collect()
}

/// The activity a demonstration shows and where its objects stood: with it, learning also
/// binds the demonstration to the activity (see [`ActivityBinding`]).
#[derive(Debug, Clone)]
pub struct ActivityContext {
    pub template: ActivityTemplate,
    pub objects: BTreeMap<String, Vector3<f64>>,
}
fn learning_failed(e: DmpError) -> PlanError {
    PlanError::invalid(
        code::LEARNING_FAILED,
        format!("The demonstration could not be learned: {e}."),
    )
}

/// The joint trajectory of a trial, time from its first sample.
fn joint_trajectory(t: &RawTrial) -> Result<Trajectory, DmpError> {
    let t0 = t.times[0];
    let columns = (0..7)
        .map(|j| t.joints.iter().map(|q| q[j]).collect())
        .collect();
    Trajectory::new(
        t.joint_names.clone(),
        t.times.iter().map(|x| x - t0).collect(),
        columns,
    )
}

/// The flange pose of a trial as 7 columns (recorded, or by forward kinematics of the
/// LWR 4+), quaternion signs made continuous so averaging and filtering are meaningful.
fn cartesian_trajectory(t: &RawTrial) -> Result<Trajectory, DmpError> {
    let t0 = t.times[0];
    let rows: Vec<[f64; 7]> = match &t.pose {
        Some(p) => p.clone(),
        None => t
            .joints
            .iter()
            .map(|q| {
                let p = pose_from_joints(q);
                let o = p.orientation.into_inner();
                [p.position.x, p.position.y, p.position.z, o.w, o.i, o.j, o.k]
            })
            .collect(),
    };
    let mut columns: Vec<Vec<f64>> = (0..7).map(|_| Vec::with_capacity(rows.len())).collect();
    let mut prev: Option<[f64; 4]> = None;
    for r in rows {
        let mut q = [r[3], r[4], r[5], r[6]];
        if let Some(p) = prev {
            if p.iter().zip(&q).map(|(a, b)| a * b).sum::<f64>() < 0.0 {
                q = q.map(|v| -v);
            }
        }
        prev = Some(q);
        for (c, v) in columns
            .iter_mut()
            .zip([r[0], r[1], r[2], q[0], q[1], q[2], q[3]])
        {
            c.push(v);
        }
    }
    Trajectory::new(
        CARTESIAN_COLUMNS.iter().map(|s| s.to_string()).collect(),
        t.times.iter().map(|x| x - t0).collect(),
        columns,
    )
}

fn cartesian_demo(t: &Trajectory) -> CartesianDemo {
    let poses = (0..t.len())
        .map(|k| {
            let c = |i: usize| t.columns[i][k];
            Pose {
                position: Vector3::new(c(0), c(1), c(2)),
                orientation: UnitQuaternion::from_quaternion(Quaternion::new(
                    c(3),
                    c(4),
                    c(5),
                    c(6),
                )),
            }
        })
        .collect();
    CartesianDemo {
        times: t.times.clone(),
        poses,
    }
}

/// Sample ranges of the subtasks of every trial: at the given boundaries; for an activity,
/// cut automatically into its `subtasks` by [`segment_into`], every trial on its own; for a
/// plain task, whose subtask count nobody knows, the movements above 10 % of the peak speed
/// ([`segment`]), as many in every trial.
///
/// **Choice: a plain task keeps the movement-only cut.** Tiled the same way, the two reaches of
/// the tests' plain demonstration (which ends the instant its last movement does) learn with 3
/// kernels for NDE < 5 %, and the last one's plan ends 18 mrad from its goal, where the
/// movement alone ends within 10 mrad: a DMP settles on its goal during a rest after the
/// movement, and a recording that stops as the hand does leaves none. An activity's targets
/// need the whole subtask; a plain task's goal is the end of its movement either way.
fn subtask_ranges(
    trials: &[Trajectory],
    boundaries: Option<&Boundaries>,
    subtasks: Option<usize>,
) -> Result<Vec<Vec<Range<usize>>>, PlanError> {
    if let Some(b) = boundaries {
        return Ok(trials
            .iter()
            .enumerate()
            .map(|(i, t)| subtask_ranges_at(&t.times, b.of_trial(i)))
            .collect());
    }
    let Some(count) = subtasks else {
        let ranges: Vec<Vec<Range<usize>>> = trials
            .iter()
            .map(|t| segment(t, &SegmentOptions::default()))
            .collect();
        if ranges[0].is_empty() {
            return Err(PlanError::invalid(
                code::LEARNING_FAILED,
                "No movement was found in trial 0: the joints do not move above 10 % of their peak speed for long enough. Check the recording, or give the subtask boundaries.",
            ));
        }
        if let Some((i, r)) = ranges
            .iter()
            .enumerate()
            .find(|(_, r)| r.len() != ranges[0].len())
        {
            return Err(PlanError::invalid(
                code::INVALID_BOUNDARIES,
                format!(
                    "Automatic segmentation found {} subtasks in trial 0 but {} in trial {i}; the trials must show the same subtasks. Give the boundaries, one list per trial.",
                    ranges[0].len(),
                    r.len()
                ),
            ));
        }
        return Ok(ranges);
    };
    let opts = SegmentationOptions::default();
    trials
        .iter()
        .enumerate()
        .map(|(i, t)| {
            segment_into(t, count, &opts).map_err(|e| {
                PlanError::invalid(
                    code::INVALID_BOUNDARIES,
                    format!("Trial {i} could not be cut into the activity's {count} subtasks automatically: {e}. Give the boundaries, one list per trial (seconds from each trial's first sample)."),
                )
            })
        })
        .collect()
}

/// Where the hand's movement begins and ends in one subtask of a trial (its flange pose, x y z
/// qw qx qy qz): [`movement_landmarks`] of the position only.
///
/// **Choice: the trials are lined up by the hand, not the joints.** What an activity keeps of a
/// subtask is the hand's speed profile, and the joints of a kinesthetic recording need not
/// cross a tenth of their peak speed at the same phase of the hand's movement in every trial
/// (the elbow goes where the person pushes it). Lined up where the joints did, the held-out
/// generator's trials of some eating and pouring subtasks were averaged at different phases of
/// the hand's movement: the mean's profile correlated with the mean of the trials' own at 0.32-0.85 while
/// every trial, lined up, kept 0.97-1.00; lined up by the hand, the means keep 0.97-1.00
/// (README, "Held out"; `averaging` in `tests/generalisation.rs`).
fn hand_landmarks(pose: &Trajectory, opts: &SegmentationOptions) -> Vec<f64> {
    if pose.columns.len() < 3 {
        return movement_landmarks(pose, opts);
    }
    match Trajectory::new(
        pose.names[..3].to_vec(),
        pose.times.clone(),
        pose.columns[..3].to_vec(),
    ) {
        Ok(hand) => movement_landmarks(&hand, opts),
        Err(_) => movement_landmarks(pose, opts),
    }
}

/// The hand's path of a flange-pose trajectory (x y z qw qx qy qz): its first three columns.
fn hand_path(pose: &Trajectory) -> Trajectory {
    Trajectory {
        names: pose.names.iter().take(3).cloned().collect(),
        times: pose.times.clone(),
        columns: pose.columns.iter().take(3).cloned().collect(),
    }
}

/// The hand's path of a joint trajectory of the LWR 4+, by forward kinematics.
fn hand_by_kinematics(joints: &Trajectory) -> Trajectory {
    let hand: Vec<Vector3<f64>> = (0..joints.len())
        .map(|k| {
            let q: [f64; 7] = std::array::from_fn(|j| joints.columns.get(j).map_or(0.0, |c| c[k]));
            pose_from_joints(&q).position
        })
        .collect();
    Trajectory {
        names: ["x", "y", "z"].iter().map(|s| s.to_string()).collect(),
        times: joints.times.clone(),
        columns: (0..3)
            .map(|i| hand.iter().map(|p| p[i]).collect())
            .collect(),
    }
}

/// One subtask of every trial, lined up at where each trial's movement begins and ends
/// ([`movement_landmarks`], [`align_trials`]) and averaged. A single trial is taken as it is
/// unless a sample count is asked for.
fn aligned(
    slices: Vec<Trajectory>,
    landmarks: &[Vec<f64>],
    samples: Option<usize>,
) -> Result<(Trajectory, Vec<Trajectory>), PlanError> {
    if slices.len() == 1 && samples.is_none() {
        let only = slices.into_iter().next().expect("one slice");
        return Ok((only.clone(), vec![only]));
    }
    let a = align_trials(&slices, landmarks, samples).map_err(learning_failed)?;
    Ok((a.mean, a.trials))
}

/// Every trial's demonstration of each subtask bound to its activity.
fn bind(context: &ActivityContext, demos: &[SubtaskDemo]) -> Result<serde_json::Value, PlanError> {
    let recordings: Vec<SubtaskRecording> = demos
        .iter()
        .map(|d| SubtaskRecording {
            times: &d.joint.times,
            trials: d
                .joint_trials
                .iter()
                .map(|t| {
                    (0..t.len())
                        .map(|k| std::array::from_fn(|j| t.columns[j][k]))
                        .collect()
                })
                .collect(),
        })
        .collect();
    let binding = ActivityBinding::bind(&context.template, &context.objects, &recordings)?;
    Ok(serde_json::to_value(&binding).expect("a binding serialises"))
}

/// The demonstration of one subtask as the core learns it: filtered, cut, lined up and
/// averaged over the trials, time from the subtask's first sample.
pub struct SubtaskDemo {
    /// Seconds from the first sample of the (mean) demonstration.
    pub t_start: f64,
    pub t_end: f64,
    pub joint: Trajectory,
    /// The flange pose (x y z qw qx qy qz), when Cartesian space was asked for.
    pub cartesian: Option<Trajectory>,
    /// Every trial's joints on `joint`'s times (lined up as they were averaged): where each
    /// trial really ended the subtask, for the activity's targets.
    pub joint_trials: Vec<Trajectory>,
    /// Where the subtask lies in each trial, seconds from the trial's first sample.
    pub spans: Vec<[f64; 2]>,
}

/// Samples each subtask's trials are averaged onto: `settings.samples`, or the longest trial's
/// (what [`align_trials`] takes by default); with `max_samples`, scaled down so that the
/// subtasks together have at most that many (each at least [`MIN_SAMPLES`]), and an explicit
/// `samples` over it refused.
fn samples_per_subtask(
    ranges: &[Vec<Range<usize>>],
    settings: &LearnSettings,
    max_samples: Option<usize>,
) -> Result<Vec<Option<usize>>, PlanError> {
    let count = ranges[0].len();
    let natural: Vec<usize> = (0..count)
        .map(|s| {
            settings
                .samples
                .unwrap_or_else(|| ranges.iter().map(|r| r[s].len()).max().unwrap_or(0))
        })
        .collect();
    let total: usize = natural.iter().sum();
    match max_samples {
        Some(max) if total > max => {
            if settings.samples.is_some() {
                return Err(PlanError::invalid(
                    code::OVER_COST_LIMIT,
                    format!(
                        "samples asks for {total} samples over {count} subtasks; at most {max} are learned per upload with your key. Ask for fewer samples, or leave samples out (the trials are then averaged onto {max})."
                    ),
                ));
            }
            Ok(natural
                .iter()
                .map(|n| Some((n * max / total).max(MIN_SAMPLES)))
                .collect())
        }
        _ => Ok(vec![settings.samples; count]),
    }
}

/// Filter, segment, line up and average the trials of an upload (for an activity, the mean
/// then retimed to the trials' pace, see [`speed_time_map`]): what [`learn`] fits, and
/// what the figures compare the learned primitive with. `subtasks` is the activity's subtask
/// count (`None` for a plain task), used when no boundaries are given; `max_samples` the cost
/// limit the model was learned with ([`samples_per_subtask`]).
pub fn subtask_demos(
    trials: &[RawTrial],
    boundaries: Option<&Boundaries>,
    settings: &LearnSettings,
    subtasks: Option<usize>,
    max_samples: Option<usize>,
) -> Result<Vec<SubtaskDemo>, PlanError> {
    let filter = |t: Trajectory| match settings.cutoff_hz {
        Some(c) => low_pass(&t, c),
        None => t,
    };
    let joints: Vec<Trajectory> = trials
        .iter()
        .map(|t| joint_trajectory(t).map(filter))
        .collect::<Result<_, _>>()
        .map_err(learning_failed)?;
    let ranges = subtask_ranges(&joints, boundaries, subtasks)?;
    let cart: Option<Vec<Trajectory>> = if settings.spaces.contains(&Space::Cartesian) {
        Some(
            trials
                .iter()
                .map(|t| cartesian_trajectory(t).map(filter))
                .collect::<Result<_, _>>()
                .map_err(learning_failed)?,
        )
    } else {
        None
    };
    let samples = samples_per_subtask(&ranges, settings, max_samples)?;
    let opts = SegmentationOptions::default();
    let count = ranges[0].len();
    (0..count)
        .map(|s| {
            let slice = |all: &[Trajectory]| -> Vec<Trajectory> {
                all.iter()
                    .zip(&ranges)
                    .map(|(t, r)| t.slice(r[s].clone()))
                    .collect()
            };
            let slices = slice(&joints);
            let cart_slices = cart.as_ref().map(|c| slice(c));
            let landmarks: Vec<Vec<f64>> = match &cart_slices {
                Some(c) => c.iter().map(|t| hand_landmarks(t, &opts)).collect(),
                None => slices
                    .iter()
                    .map(|t| movement_landmarks(t, &opts))
                    .collect(),
            };
            let spans: Vec<[f64; 2]> = joints
                .iter()
                .zip(&ranges)
                .map(|(t, r)| [t.times[r[s].start], t.times[r[s].end - 1]])
                .collect();
            let t_start = spans.iter().map(|s| s[0]).sum::<f64>() / spans.len() as f64;
            let (mut joint, joint_trials) = aligned(slices, &landmarks, samples[s])?;
            let mut cartesian = match cart_slices {
                Some(c) => Some(aligned(c, &landmarks, samples[s])?),
                None => None,
            };
            // An activity keeps the hand's speed profile: its mean moves along the mean path
            // at the trials' pace ([`speed_time_map`]). The trials are left as they were
            // lined up: their ends are the targets, and the mean of their own profiles is the
            // binding's (the map would distort each of them).
            if subtasks.is_some() {
                let (mean, each) = match &cartesian {
                    Some((mean, trials)) => {
                        (hand_path(mean), trials.iter().map(hand_path).collect())
                    }
                    None => (
                        hand_by_kinematics(&joint),
                        joint_trials
                            .iter()
                            .map(hand_by_kinematics)
                            .collect::<Vec<_>>(),
                    ),
                };
                if let Some(map) = speed_time_map(&mean, &each, opts.speed_half_window_s) {
                    joint = retimed(&joint, &map);
                    if let Some((c, _)) = &mut cartesian {
                        *c = retimed(c, &map);
                    }
                }
            }
            let cartesian = cartesian.map(|(mean, _)| mean);
            Ok(SubtaskDemo {
                t_start,
                t_end: t_start + joint.duration(),
                joint,
                cartesian,
                joint_trials,
                spans,
            })
        })
        .collect()
}

/// Units of work of a learn, for progress: one per joint and per Cartesian space of each
/// subtask (a Cartesian space is learned in one call of the core).
pub fn work_units(subtasks: usize, settings: &LearnSettings) -> usize {
    let per = usize::from(settings.spaces.contains(&Space::Joint)) * JOINT_DIMENSIONS
        + usize::from(settings.spaces.contains(&Space::Cartesian));
    subtasks * per
}

const JOINT_DIMENSIONS: usize = 7;

/// How a learn in the service reports its progress and is told to stop.
pub struct LearnControl<'a> {
    /// `progress(done, total)` in [`work_units`], first with `done = 0` once the trials are
    /// preprocessed and the total is known.
    pub progress: &'a (dyn Fn(usize, usize) + Sync),
    /// Asked after every unit: `true` abandons the learn (the service is stopping and its
    /// deadline has passed); it then ends with 503 `unavailable`, having stored nothing.
    pub stop: &'a (dyn Fn() -> bool + Sync),
    /// The most samples learned over all subtasks (the caller's cost limit): trials with more
    /// are averaged onto this many, each subtask its share ([`subtask_demos`]).
    pub max_samples: Option<usize>,
}

impl LearnControl<'static> {
    /// No progress to report, never stopped, no limit (the command line, tests).
    pub const NONE: LearnControl<'static> = LearnControl {
        progress: &|_, _| {},
        stop: &|| false,
        max_samples: None,
    };
}

fn abandoned() -> PlanError {
    PlanError::Unavailable(
        "The service is shutting down, and this learn did not finish before its deadline: nothing was stored. Send the upload again once the service is back.".into(),
    )
}

/// Learn every subtask of an upload in the requested spaces: filter, segment, average, learn;
/// with an activity, bind the demonstration to it.
pub fn learn(
    trials: &[RawTrial],
    boundaries: Option<&Boundaries>,
    settings: &LearnSettings,
    activity: Option<&ActivityContext>,
) -> Result<LearnedModel, PlanError> {
    learn_reporting(trials, boundaries, settings, activity, &LearnControl::NONE)
}

/// [`learn`], reporting progress and stopping as `control` says. A learn where some dimension
/// misses `max_nde` is refused with its figures ([`PoorFit`]) unless `keep_poor_fit`.
pub fn learn_reporting(
    trials: &[RawTrial],
    boundaries: Option<&Boundaries>,
    settings: &LearnSettings,
    activity: Option<&ActivityContext>,
    control: &LearnControl<'_>,
) -> Result<LearnedModel, PlanError> {
    let opts = settings.core_options()?;
    let count = activity.map(|a| a.template.subtasks.len());
    let demos = subtask_demos(trials, boundaries, settings, count, control.max_samples)?;
    let binding = activity.map(|a| bind(a, &demos)).transpose()?;
    let total = work_units(demos.len(), settings);
    let mut done = 0;
    (control.progress)(done, total);
    let mut subtasks = Vec::with_capacity(demos.len());
    let mut poor = Vec::new();
    for (index, demo) in demos.iter().enumerate() {
        let mut spaces = Vec::new();
        let mut dimensions = Vec::new();
        if settings.spaces.contains(&Space::Joint) {
            let learned = dmp_core::dmp::learn_each(&demo.joint, &opts, &mut |_| {
                done += 1;
                (control.progress)(done, total);
                if (control.stop)() {
                    std::ops::ControlFlow::Break(())
                } else {
                    std::ops::ControlFlow::Continue(())
                }
            })
            .map_err(|e| match e {
                DmpError::Stopped => abandoned(),
                e => learning_failed(e),
            })?;
            poor.extend(PoorDimension::of(
                index,
                Space::Joint,
                &learned.report,
                settings,
            ));
            let (space, rows) = split_joint(&learned.primitive, &learned.report);
            spaces.push(space);
            dimensions.extend(rows);
        }
        if let Some(cart) = &demo.cartesian {
            if (control.stop)() {
                return Err(abandoned());
            }
            let hand = cartesian_demo(cart);
            let mut learned = learn_cartesian(&hand, &opts).map_err(learning_failed)?;
            // An activity's plans are judged by the hand's speed profile.
            if activity.is_some() && settings.kernels.is_none() {
                learned = keep_speed_profile(&hand, learned, &opts, settings.max_kernels)
                    .map_err(learning_failed)?;
            }
            poor.extend(PoorDimension::of(
                index,
                Space::Cartesian,
                &learned.report,
                settings,
            ));
            done += 1;
            (control.progress)(done, total);
            let (space, rows) = split_cartesian(&learned.primitive, &learned.report);
            spaces.push(space);
            dimensions.extend(rows);
        }
        subtasks.push(SubtaskModel {
            t_start: demo.t_start,
            t_end: demo.t_end,
            spaces,
            dimensions,
        });
    }
    if (control.stop)() {
        return Err(abandoned());
    }
    if !(poor.is_empty() || settings.keep_poor_fit) {
        return Err(PlanError::PoorFit(Box::new(PoorFit {
            max_nde: settings.max_nde,
            dimensions: poor,
        })));
    }
    // Where each trial was cut, seconds from its first sample: per trial, per subtask.
    let segments: Vec<Vec<[f64; 2]>> = (0..trials.len())
        .map(|i| demos.iter().map(|d| d.spans[i]).collect())
        .collect();
    Ok(LearnedModel {
        options: json!({
            "settings": settings,
            "boundaries": boundaries,
            "max_samples": control.max_samples,
            "segments": segments,
            "core": opts,
        }),
        subtasks,
        activity: binding,
    })
}

/// A learn some of whose dimensions reproduce their demonstration worse than the upload's own
/// threshold (`max_nde`, NDE max) by more than a physically negligible error: a primitive that
/// would plan something else than what was shown, refused with the figures of every such
/// dimension unless the upload asks to keep it (`keep_poor_fit`). With a kernel-count search
/// this is a search that did not reach its target within `max_kernels` (too few samples per
/// subtask, say); with a fixed count, a count too small for the movement.
///
/// **Decision: an error under [`NEGLIGIBLE_ANGLE_RAD`] or [`NEGLIGIBLE_POSITION_M`] is never
/// poor**, whatever its NDE. A dimension that barely moves (a wrist held still, the hand's
/// orientation while it carries a glass) has a tiny normaliser, so sensor noise alone gives it
/// an NDE of tens of percent (49 % for the orientation of a generated drinking subtask, an
/// error of a fraction of a degree); refusing it would refuse every recording of a real arm.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PoorFit {
    /// The threshold, a fraction (0.05 = 5 %).
    pub max_nde: f64,
    pub dimensions: Vec<PoorDimension>,
}

/// Errors below these are noise, not a poor fit (a tenth of a degree, a tenth of a millimetre:
/// about the LWR 4+'s own repeatability and joint sensor resolution).
pub const NEGLIGIBLE_ANGLE_RAD: f64 = 0.1 * std::f64::consts::PI / 180.0;
pub const NEGLIGIBLE_POSITION_M: f64 = 1e-4;

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PoorDimension {
    pub subtask: usize,
    pub space: Space,
    pub name: String,
    pub kernels: usize,
    pub nde_max: f64,
    /// The largest error itself, in `error_unit` (deg for joints and orientation, mm for
    /// positions).
    pub error_max: f64,
    pub error_unit: &'static str,
}

impl PoorDimension {
    /// The dimensions of `report` (one space of subtask `subtask`) that fit poorly.
    fn of<'a>(
        subtask: usize,
        space: Space,
        report: &'a [DimensionReport],
        settings: &'a LearnSettings,
    ) -> impl Iterator<Item = PoorDimension> + 'a {
        report.iter().filter_map(move |r| {
            let error = r.nde_max * r.scale;
            let angle = space == Space::Joint || r.name == "orientation";
            let (negligible, shown, unit) = if angle {
                (NEGLIGIBLE_ANGLE_RAD, error.to_degrees(), "deg")
            } else {
                (NEGLIGIBLE_POSITION_M, error * 1e3, "mm")
            };
            // A NaN figure is poor too.
            let over = |v: f64, limit: f64| v > limit || v.is_nan();
            let poor = over(r.nde_max, settings.max_nde) && over(error, negligible);
            poor.then(|| PoorDimension {
                subtask,
                space,
                name: r.name.clone(),
                kernels: r.kernels,
                nde_max: r.nde_max,
                error_max: shown,
                error_unit: unit,
            })
        })
    }
}

impl std::fmt::Display for PoorFit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let worst = self
            .dimensions
            .iter()
            .max_by(|a, b| a.nde_max.total_cmp(&b.nde_max))
            .expect("a poor fit names a dimension");
        write!(
            f,
            "{} of the learned dimensions miss the threshold of NDE max {:.1} %; the worst, {} of subtask {} ({} space, {} kernels), is at {:.1} % ({:.2} {} off the demonstration). Nothing was stored. Record more samples per subtask, give fewer boundaries, allow more kernels (max_kernels) or a larger max_nde; or send keep_poor_fit: true to store it anyway.",
            self.dimensions.len(),
            100.0 * self.max_nde,
            worst.name,
            worst.subtask,
            worst.space.as_str(),
            worst.kernels,
            100.0 * worst.nde_max,
            worst.error_max,
            worst.error_unit
        )
    }
}
