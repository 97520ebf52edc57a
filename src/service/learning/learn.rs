//! The learning pipeline of an upload (paper III.B): low-pass filter, segment into subtasks,
//! average the trials of each subtask, learn it in joint space and in Cartesian space (the
//! flange pose recorded, or by LWR 4+ forward kinematics).

use super::codec::{split_cartesian, split_joint};
use super::{LearnSettings, CARTESIAN_COLUMNS};
use crate::activities::{ActivityBinding, ActivityTemplate, SubtaskRecording};
use crate::dmp::preprocess::{low_pass, mean_of_trials, segment, SegmentOptions};
use crate::dmp::{learn_cartesian, CartesianDemo, DimensionReport, DmpError, Pose, Trajectory};
use crate::http::error::{code, ApiError};
use crate::kinematics::forward::pose_from_joints;
use crate::service::upload::MIN_SAMPLES;
use crate::storage::{LearnedModel, RawTrial, Space, SubtaskModel};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde_json::json;
use std::collections::BTreeMap;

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

/// Sample ranges of the subtasks of one trial: at the given boundaries (adjacent ranges
/// share their boundary sample, so subtasks chain) or by the speed threshold (paper III.B).
fn subtask_ranges(t: &Trajectory, boundaries: Option<&[f64]>) -> Vec<std::ops::Range<usize>> {
    match boundaries {
        Some(b) => {
            let mut cuts = vec![0];
            for &x in b {
                cuts.push(t.times.partition_point(|&s| s < x).min(t.len() - 1));
            }
            cuts.push(t.len() - 1);
            cuts.windows(2).map(|w| w[0]..w[1] + 1).collect()
        }
        None => segment(t, &SegmentOptions::default()),
    }
}

/// Average the slices `ranges[i][s]` of every trial into one trajectory per subtask.
fn subtask_means(
    trials: &[Trajectory],
    ranges: &[Vec<std::ops::Range<usize>>],
    samples: &[Option<usize>],
) -> Result<Vec<(f64, f64, Trajectory)>, ApiError> {
    let count = ranges[0].len();
    (0..count)
        .map(|s| {
            let samples = samples[s];
            let slices: Vec<Trajectory> = trials
                .iter()
                .zip(ranges)
                .map(|(t, r)| t.slice(r[s].clone()))
                .collect();
            let t_start = trials
                .iter()
                .zip(ranges)
                .map(|(t, r)| t.times[r[s].start])
                .sum::<f64>()
                / trials.len() as f64;
            let mean = if slices.len() == 1 && samples.is_none() {
                let mut only = slices.into_iter().next().expect("one slice");
                let t0 = only.times[0];
                only.times.iter_mut().for_each(|x| *x -= t0);
                only
            } else {
                mean_of_trials(&slices, samples).map_err(learning_failed)?
            };
            let t_end = t_start + mean.duration();
            Ok((t_start, t_end, mean))
        })
        .collect()
}

/// The mean joint trajectory of each subtask bound to its activity.
fn bind(context: &ActivityContext, demos: &[SubtaskDemo]) -> Result<serde_json::Value, ApiError> {
    let rows: Vec<Vec<[f64; 7]>> = demos
        .iter()
        .map(|d| {
            let t = &d.joint;
            (0..t.len())
                .map(|k| std::array::from_fn(|j| t.columns[j][k]))
                .collect()
        })
        .collect();
    let recordings: Vec<SubtaskRecording> = demos
        .iter()
        .zip(&rows)
        .map(|(d, joints)| SubtaskRecording {
            times: &d.joint.times,
            joints,
        })
        .collect();
    let binding = ActivityBinding::bind(&context.template, &context.objects, &recordings)?;
    Ok(serde_json::to_value(&binding).expect("a binding serialises"))
}

/// The demonstration of one subtask as the core learns it: filtered, cut, averaged over the
/// trials, time from the subtask's first sample.
pub struct SubtaskDemo {
    /// Seconds from the first sample of the (mean) demonstration.
    pub t_start: f64,
    pub t_end: f64,
    pub joint: Trajectory,
    /// The flange pose (x y z qw qx qy qz), when Cartesian space was asked for.
    pub cartesian: Option<Trajectory>,
}

/// Samples each subtask's trials are averaged onto: `settings.samples`, or the longest trial's
/// (what [`mean_of_trials`] takes by default); with `max_samples`, scaled down so that the
/// subtasks together have at most that many (each at least [`MIN_SAMPLES`]), and an explicit
/// `samples` over it refused.
fn samples_per_subtask(
    ranges: &[Vec<std::ops::Range<usize>>],
    settings: &LearnSettings,
    max_samples: Option<usize>,
) -> Result<Vec<Option<usize>>, ApiError> {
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
                return Err(ApiError::invalid(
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

/// Filter, segment and average the trials of an upload: what [`learn`] fits, and what the
/// figures compare the learned primitive with (with the `max_samples` it was learned with).
pub fn subtask_demos(
    trials: &[RawTrial],
    boundaries: Option<&[f64]>,
    settings: &LearnSettings,
    max_samples: Option<usize>,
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
    let ranges: Vec<Vec<std::ops::Range<usize>>> = joints
        .iter()
        .map(|t| subtask_ranges(t, boundaries))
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
                "Automatic segmentation found {} subtasks in trial 0 but {} in trial {i}; the trials must show the same subtasks. Give the boundaries explicitly.",
                ranges[0].len(),
                r.len()
            ),
        ));
    }
    let samples = samples_per_subtask(&ranges, settings, max_samples)?;
    let joint_means = subtask_means(&joints, &ranges, &samples)?;
    let mut cartesian_means = if settings.spaces.contains(&Space::Cartesian) {
        let cart: Vec<Trajectory> = trials
            .iter()
            .map(|t| cartesian_trajectory(t).map(filter))
            .collect::<Result<_, _>>()
            .map_err(learning_failed)?;
        Some(subtask_means(&cart, &ranges, &samples)?.into_iter())
    } else {
        None
    };
    Ok(joint_means
        .into_iter()
        .map(|(t_start, t_end, joint)| SubtaskDemo {
            t_start,
            t_end,
            joint,
            cartesian: cartesian_means
                .as_mut()
                .and_then(|m| m.next())
                .map(|(_, _, c)| c),
        })
        .collect())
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

fn abandoned() -> ApiError {
    ApiError::Unavailable(
        "The service is shutting down, and this learn did not finish before its deadline: nothing was stored. Send the upload again once the service is back.".into(),
    )
}

/// Learn every subtask of an upload in the requested spaces: filter, segment, average, learn;
/// with an activity, bind the demonstration to it.
pub fn learn(
    trials: &[RawTrial],
    boundaries: Option<&[f64]>,
    settings: &LearnSettings,
    activity: Option<&ActivityContext>,
) -> Result<LearnedModel, ApiError> {
    learn_reporting(trials, boundaries, settings, activity, &LearnControl::NONE)
}

/// [`learn`], reporting progress and stopping as `control` says. A learn where some dimension
/// misses `max_nde` is refused with its figures ([`PoorFit`]) unless `keep_poor_fit`.
pub fn learn_reporting(
    trials: &[RawTrial],
    boundaries: Option<&[f64]>,
    settings: &LearnSettings,
    activity: Option<&ActivityContext>,
    control: &LearnControl<'_>,
) -> Result<LearnedModel, ApiError> {
    let opts = settings.core_options()?;
    let demos = subtask_demos(trials, boundaries, settings, control.max_samples)?;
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
            let learned = crate::dmp::learn_each(&demo.joint, &opts, &mut |_| {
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
            let learned = learn_cartesian(&cartesian_demo(cart), &opts).map_err(learning_failed)?;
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
        return Err(ApiError::PoorFit(Box::new(PoorFit {
            max_nde: settings.max_nde,
            dimensions: poor,
        })));
    }
    Ok(LearnedModel {
        options: json!({
            "settings": settings,
            "boundaries": boundaries,
            "max_samples": control.max_samples,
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
