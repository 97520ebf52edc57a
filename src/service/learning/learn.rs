//! The learning pipeline of an upload (paper III.B): low-pass filter, segment into subtasks,
//! average the trials of each subtask, learn it in joint space and in Cartesian space (the
//! flange pose recorded, or by LWR 4+ forward kinematics).

use super::codec::{split_cartesian, split_joint};
use super::{LearnSettings, CARTESIAN_COLUMNS};
use crate::activities::{ActivityBinding, ActivityTemplate, SubtaskRecording};
use crate::dmp::preprocess::{align_trials, low_pass, segment, SegmentOptions};
use crate::dmp::segmentation::{movement_landmarks, segment_into, SegmentationOptions};
use crate::dmp::{learn_cartesian, CartesianDemo, DmpError, Pose, Trajectory};
use crate::http::error::{code, ApiError};
use crate::kinematics::forward::pose_from_joints;
use crate::service::upload::subtask_ranges_at;
use crate::storage::{Boundaries, LearnedModel, RawTrial, Space, SubtaskModel};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde_json::json;
use std::collections::BTreeMap;
use std::ops::Range;

/// The activity a demonstration shows and where its objects stood: with it, learning also
/// binds the demonstration to the activity (see [`ActivityBinding`]).
#[derive(Debug, Clone)]
pub struct ActivityContext {
    pub template: ActivityTemplate,
    pub objects: BTreeMap<String, Vector3<f64>>,
}
fn learning_failed(e: DmpError) -> ApiError {
    ApiError::invalid(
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
) -> Result<Vec<Vec<Range<usize>>>, ApiError> {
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
            return Err(ApiError::invalid(
                code::LEARNING_FAILED,
                "No movement was found in trial 0: the joints do not move above 10 % of their peak speed for long enough. Check the recording, or give the subtask boundaries.",
            ));
        }
        if let Some((i, r)) = ranges
            .iter()
            .enumerate()
            .find(|(_, r)| r.len() != ranges[0].len())
        {
            return Err(ApiError::invalid(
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
                ApiError::invalid(
                    code::INVALID_BOUNDARIES,
                    format!("Trial {i} could not be cut into the activity's {count} subtasks automatically: {e}. Give the boundaries, one list per trial (seconds from each trial's first sample)."),
                )
            })
        })
        .collect()
}

/// One subtask of every trial, lined up at where each trial's movement begins and ends
/// ([`movement_landmarks`], [`align_trials`]) and averaged. A single trial is taken as it is
/// unless a sample count is asked for.
fn aligned(
    slices: Vec<Trajectory>,
    landmarks: &[Vec<f64>],
    samples: Option<usize>,
) -> Result<(Trajectory, Vec<Trajectory>), ApiError> {
    if slices.len() == 1 && samples.is_none() {
        let only = slices.into_iter().next().expect("one slice");
        return Ok((only.clone(), vec![only]));
    }
    let a = align_trials(&slices, landmarks, samples).map_err(learning_failed)?;
    Ok((a.mean, a.trials))
}

/// Every trial's demonstration of each subtask bound to its activity.
fn bind(context: &ActivityContext, demos: &[SubtaskDemo]) -> Result<serde_json::Value, ApiError> {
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

/// Filter, segment, line up and average the trials of an upload: what [`learn`] fits, and
/// what the figures compare the learned primitive with. `subtasks` is the activity's subtask
/// count (`None` for a plain task), used when no boundaries are given.
pub fn subtask_demos(
    trials: &[RawTrial],
    boundaries: Option<&Boundaries>,
    settings: &LearnSettings,
    subtasks: Option<usize>,
) -> Result<Vec<SubtaskDemo>, ApiError> {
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
            let landmarks: Vec<Vec<f64>> = slices
                .iter()
                .map(|t| movement_landmarks(t, &opts))
                .collect();
            let spans: Vec<[f64; 2]> = joints
                .iter()
                .zip(&ranges)
                .map(|(t, r)| [t.times[r[s].start], t.times[r[s].end - 1]])
                .collect();
            let t_start = spans.iter().map(|s| s[0]).sum::<f64>() / spans.len() as f64;
            let (joint, joint_trials) = aligned(slices, &landmarks, settings.samples)?;
            let cartesian = match &cart {
                Some(c) => Some(aligned(slice(c), &landmarks, settings.samples)?.0),
                None => None,
            };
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

/// Learn every subtask of an upload in the requested spaces: filter, segment, average, learn;
/// with an activity, bind the demonstration to it.
pub fn learn(
    trials: &[RawTrial],
    boundaries: Option<&Boundaries>,
    settings: &LearnSettings,
    activity: Option<&ActivityContext>,
) -> Result<LearnedModel, ApiError> {
    learn_reporting(trials, boundaries, settings, activity, &|_, _| {})
}

/// [`learn`], calling `progress(done, total)` in [`work_units`] as it goes (first with
/// `done = 0` once the trials are preprocessed and the total is known).
pub fn learn_reporting(
    trials: &[RawTrial],
    boundaries: Option<&Boundaries>,
    settings: &LearnSettings,
    activity: Option<&ActivityContext>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<LearnedModel, ApiError> {
    let opts = settings.core_options()?;
    let count = activity.map(|a| a.template.subtasks.len());
    let demos = subtask_demos(trials, boundaries, settings, count)?;
    let binding = activity.map(|a| bind(a, &demos)).transpose()?;
    let total = work_units(demos.len(), settings);
    let mut done = 0;
    progress(done, total);
    let mut subtasks = Vec::with_capacity(demos.len());
    for demo in &demos {
        let mut spaces = Vec::new();
        let mut dimensions = Vec::new();
        if settings.spaces.contains(&Space::Joint) {
            let learned = crate::dmp::learn_each(&demo.joint, &opts, &mut |_| {
                done += 1;
                progress(done, total);
            })
            .map_err(learning_failed)?;
            let (space, rows) = split_joint(&learned.primitive, &learned.report);
            spaces.push(space);
            dimensions.extend(rows);
        }
        if let Some(cart) = &demo.cartesian {
            let learned = learn_cartesian(&cartesian_demo(cart), &opts).map_err(learning_failed)?;
            done += 1;
            progress(done, total);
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
    // Where each trial was cut, seconds from its first sample: per trial, per subtask.
    let segments: Vec<Vec<[f64; 2]>> = (0..trials.len())
        .map(|i| demos.iter().map(|d| d.spans[i]).collect())
        .collect();
    Ok(LearnedModel {
        options: json!({
            "settings": settings,
            "boundaries": boundaries,
            "segments": segments,
            "core": opts,
        }),
        subtasks,
        activity: binding,
    })
}
