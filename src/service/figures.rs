//! The data behind the figures, computed from a stored model and the demonstration it was
//! learned from: the demonstration as the core saw it (filtered, cut, averaged), the learned
//! primitive rolled out on the same grid, the kernel layouts, plans. This is the only place
//! the figures touch the core; [`crate::plots`] receives plain numbers.

use crate::activities::{ActivityBinding, Grid};
use crate::dmp::critical_points::critical_points;
use crate::dmp::layout::kernels;
use crate::dmp::metrics::normaliser;
use crate::dmp::{CriticalKind, DimensionPrimitive, LayoutKind, LearnOptions, RolloutSpec};
use crate::kinematics::forward;
use crate::plots::comparison::{Comparison, Dimension};
use crate::plots::error::{ErrorCurve, ErrorOverTime};
use crate::plots::fan::{Fan, Path, View};
use crate::plots::kernels::{Critical, KernelLayouts, Layout};
use crate::service::error::{code, ServiceError};
use crate::service::learning::codec::{Compiled, CompiledSubtask};
use crate::service::learning::generalise::grid_objects;
use crate::service::learning::learn::{subtask_demos, SubtaskDemo};
use crate::service::learning::plan::{plan, Plan, PlanSpec};
use crate::service::learning::{LearnSettings, PlanError};
use crate::storage::{Boundaries, Demonstration, Space, StoredModel};
use nalgebra::Vector3;
use std::sync::Arc;

/// Why a figure cannot be made from this model.
fn unusable(m: impl Into<String>) -> ServiceError {
    ServiceError::invalid(code::FIGURE_UNAVAILABLE, m)
}

/// A subtask's demonstration and its reproduction by the learned primitive, column by column.
struct Reproduced {
    t_start: f64,
    names: Vec<String>,
    /// Seconds from the subtask's start.
    times: Vec<f64>,
    demo: Vec<Vec<f64>>,
    learned: Vec<Vec<f64>>,
}

/// Linear interpolation of `(xs, ys)` at `x` (`xs` increasing).
fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    let k = xs.partition_point(|&v| v < x);
    if k == 0 {
        return ys[0];
    }
    if k >= xs.len() {
        return ys[ys.len() - 1];
    }
    let (x0, x1) = (xs[k - 1], xs[k]);
    let w = if x1 > x0 { (x - x0) / (x1 - x0) } else { 0.0 };
    ys[k - 1] + w * (ys[k] - ys[k - 1])
}

/// `columns` sampled at `from` (normalised), resampled at the normalised `to`.
fn resample(from: &[f64], columns: Vec<Vec<f64>>, to: &[f64]) -> Vec<Vec<f64>> {
    if from.len() == to.len() {
        return columns;
    }
    columns
        .iter()
        .map(|c| to.iter().map(|&s| interpolate(from, c, s)).collect())
        .collect()
}

fn normalised(times: &[f64]) -> Vec<f64> {
    let (t0, t1) = (times[0], times[times.len() - 1]);
    let d = if t1 > t0 { t1 - t0 } else { 1.0 };
    times.iter().map(|t| (t - t0) / d).collect()
}

/// What a stored model was learned with: the settings, the boundaries and the cost limit on
/// its samples (absent from models learned before there was one).
struct LearnedWith {
    settings: LearnSettings,
    boundaries: Option<Boundaries>,
    max_samples: Option<usize>,
}

fn settings_of(model: &StoredModel) -> Result<LearnedWith, ServiceError> {
    let corrupt = |e: serde_json::Error| ServiceError::Internal(format!("stored options: {e}"));
    let o = &model.model.options;
    Ok(LearnedWith {
        settings: LearnSettings::stored_in(o).map_err(corrupt)?,
        boundaries: serde_json::from_value(o["boundaries"].clone()).map_err(corrupt)?,
        max_samples: serde_json::from_value(o["max_samples"].clone()).map_err(corrupt)?,
    })
}

fn core_options(model: &StoredModel) -> Result<LearnOptions, ServiceError> {
    serde_json::from_value(model.model.options["core"].clone())
        .map_err(|e| ServiceError::Internal(format!("stored core options: {e}")))
}

/// The learned primitive of `sub` in `space`, rolled out with the demonstration's start, goal
/// and duration, on the demonstration's normalised times.
fn reproduce(
    sub: &CompiledSubtask,
    space: Space,
    demo: &[f64],
) -> Result<Vec<Vec<f64>>, ServiceError> {
    let failed = |e: crate::dmp::DmpError| ServiceError::Internal(format!("reproduction: {e}"));
    match space {
        Space::Joint => {
            let p = sub
                .joint
                .as_ref()
                .ok_or_else(|| unusable("This task was not learned in joint space."))?;
            let r = p.rollout(&RolloutSpec::default()).map_err(failed)?;
            Ok(resample(&normalised(&r.times), r.position, demo))
        }
        Space::Cartesian => {
            let p = sub
                .cartesian
                .as_ref()
                .ok_or_else(|| unusable("This task was not learned in Cartesian space."))?;
            let r = p.rollout(None, None, None, None).map_err(failed)?;
            let mut cols: Vec<Vec<f64>> =
                (0..7).map(|_| Vec::with_capacity(r.poses.len())).collect();
            for pose in &r.poses {
                let o = pose.orientation.into_inner();
                let row = [
                    pose.position.x,
                    pose.position.y,
                    pose.position.z,
                    o.w,
                    o.i,
                    o.j,
                    o.k,
                ];
                for (c, v) in cols.iter_mut().zip(row) {
                    c.push(v);
                }
            }
            Ok(resample(&normalised(&r.times[..r.poses.len()]), cols, demo))
        }
    }
}

/// What every figure of a learned task is drawn from: its stored model, rebuilt, and its
/// newest demonstration (the one the model was learned from, unless it is being learned).
pub struct Learned {
    pub stored: Arc<StoredModel>,
    pub compiled: Arc<Compiled>,
    pub demonstration: Demonstration,
}

fn reproduced(learned: &Learned, space: Space) -> Result<Vec<Reproduced>, ServiceError> {
    let (model, compiled, demonstration) =
        (&learned.stored, &learned.compiled, &learned.demonstration);
    if demonstration.id != model.demonstration_id {
        return Err(ServiceError::Conflict(
            "The task's newest demonstration is being learned; try again in a moment.".into(),
        ));
    }
    let with = settings_of(model)?;
    let demos: Vec<SubtaskDemo> = subtask_demos(
        &demonstration.trials,
        with.boundaries.as_ref(),
        &with.settings,
        model
            .model
            .activity
            .is_some()
            .then_some(compiled.subtasks.len()),
        with.max_samples,
    )?;
    if demos.len() != compiled.subtasks.len() {
        return Err(ServiceError::Internal(
            "the demonstration no longer segments into the stored subtasks".into(),
        ));
    }
    demos
        .iter()
        .zip(&compiled.subtasks)
        .map(|(d, sub)| {
            let traj = match space {
                Space::Joint => &d.joint,
                Space::Cartesian => d
                    .cartesian
                    .as_ref()
                    .ok_or_else(|| unusable("This task was not learned in Cartesian space."))?,
            };
            let s = normalised(&traj.times);
            let mut learned = reproduce(sub, space, &s)?;
            if space == Space::Cartesian {
                // q and -q are the same orientation: show the learned one on the demo's side.
                let flip: Vec<bool> = (0..s.len())
                    .map(|k| {
                        (3..7)
                            .map(|i| learned[i][k] * traj.columns[i][k])
                            .sum::<f64>()
                            < 0.0
                    })
                    .collect();
                for column in &mut learned[3..7] {
                    for (v, &f) in column.iter_mut().zip(&flip) {
                        if f {
                            *v = -*v;
                        }
                    }
                }
            }
            Ok(Reproduced {
                t_start: d.t_start,
                names: traj.names.clone(),
                times: traj.times.clone(),
                demo: traj.columns.clone(),
                learned,
            })
        })
        .collect()
}

/// Display unit and scale of a column: joints in degrees, positions in millimetres.
fn unit(space: Space, column: usize) -> (&'static str, f64) {
    match (space, column) {
        (Space::Joint, _) => ("deg", 180.0 / std::f64::consts::PI),
        (Space::Cartesian, 0..=2) => ("mm", 1000.0),
        (Space::Cartesian, _) => ("1", 1.0),
    }
}

/// The smallest span an axis in `unit` shows: 1 deg, 1 mm, 0.01 of a quaternion component.
/// Smaller movements are drawn flat.
pub(crate) fn min_span(unit: &str) -> f64 {
    match unit {
        "1" => 0.01,
        _ => 1.0,
    }
}

fn scaled(v: &[f64], k: f64) -> Vec<f64> {
    v.iter().map(|x| x * k).collect()
}

fn nde_note(model: &StoredModel, space: Space, column: usize) -> Option<String> {
    let nde: Vec<f64> = model
        .model
        .subtasks
        .iter()
        .filter_map(|s| {
            s.dimensions
                .iter()
                .find(|d| d.space == space && d.index == column)
                .map(|d| d.nde_max)
        })
        .collect();
    let worst = nde.iter().copied().fold(f64::NAN, f64::max);
    worst
        .is_finite()
        .then(|| format!("NDE max {:.2} %", 100.0 * worst))
}

fn space_title(space: Space) -> &'static str {
    match space {
        Space::Joint => "joint space",
        Space::Cartesian => "Cartesian space",
    }
}

/// Demonstration against learned reproduction, per dimension (paper Fig. 5, 6).
pub fn reproduction_figure(learned: &Learned, space: Space) -> Result<Comparison, ServiceError> {
    let (model, demonstration) = (&learned.stored, &learned.demonstration);
    let subs = reproduced(learned, space)?;
    let names = subs[0].names.clone();
    let dims = names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let (u, k) = unit(space, i);
            let mut d = Dimension {
                name: name.clone(),
                unit: u.into(),
                note: if i < 3 || space == Space::Joint {
                    nde_note(model, space, i)
                } else {
                    None
                },
                t: Vec::new(),
                reference: Vec::new(),
                other: Vec::new(),
                min_span: min_span(u),
            };
            for (j, s) in subs.iter().enumerate() {
                // Chained subtasks share their boundary sample: keep it once.
                let skip = usize::from(j > 0);
                d.t.extend(s.times.iter().skip(skip).map(|t| t + s.t_start));
                d.reference
                    .extend(scaled(&s.demo[i], k).into_iter().skip(skip));
                d.other
                    .extend(scaled(&s.learned[i], k).into_iter().skip(skip));
            }
            d
        })
        .collect();
    Ok(Comparison {
        title: format!("{}: demonstration and learned primitive", model.task),
        subtitle: Some(format!(
            "{}, {} subtask(s), {} trial(s) averaged; shaded: the error between them",
            space_title(space),
            subs.len(),
            demonstration.trials.len()
        )),
        reference_label: "demonstration (filtered, trial mean)".into(),
        other_label: "learned primitive".into(),
        band_label: Some("error".into()),
        x_label: "time (s)".into(),
        dims,
        boundaries: subs.iter().skip(1).map(|s| s.t_start).collect(),
        events: Vec::new(),
    })
}

/// Reproduction error over the task's normalised time, in percent of each dimension's NDE
/// normaliser (eq. 13). Cartesian space shows the position; orientation has its own measure.
pub fn error_figure(learned: &Learned, space: Space) -> Result<ErrorOverTime, ServiceError> {
    let model = &learned.stored;
    let subs = reproduced(learned, space)?;
    let total = subs
        .last()
        .map(|s| s.t_start + s.times[s.times.len() - 1])
        .filter(|t| *t > 0.0)
        .unwrap_or(1.0);
    let columns = match space {
        Space::Joint => subs[0].names.len(),
        Space::Cartesian => 3,
    };
    let curves = (0..columns)
        .map(|i| {
            let mut c = ErrorCurve {
                name: subs[0].names[i].clone(),
                s: Vec::new(),
                percent: Vec::new(),
            };
            for s in &subs {
                let (_, scale) = normaliser(&s.demo[i]);
                let scale = if scale > 0.0 { scale } else { 1.0 };
                c.s.extend(s.times.iter().map(|t| (t + s.t_start) / total));
                c.percent.extend(
                    s.demo[i]
                        .iter()
                        .zip(&s.learned[i])
                        .map(|(a, b)| 100.0 * (a - b).abs() / scale),
                );
            }
            c
        })
        .collect();
    let settings = settings_of(model)?.settings;
    Ok(ErrorOverTime {
        title: format!("{}: reproduction error", model.task),
        subtitle: Some(format!(
            "{}; per subtask, in percent of the NDE normaliser (goal offset or range of motion)",
            space_title(space)
        )),
        curves,
        threshold_percent: settings
            .kernels
            .is_none()
            .then_some(100.0 * settings.max_nde),
        boundaries: subs.iter().skip(1).map(|s| s.t_start / total).collect(),
    })
}

fn kind_name(k: CriticalKind) -> &'static str {
    match k {
        CriticalKind::Minimum => "minimum",
        CriticalKind::Maximum => "maximum",
        CriticalKind::Inflection => "inflection",
    }
}

fn dimension_of<'a>(
    sub: &'a CompiledSubtask,
    space: Space,
    name: Option<&str>,
) -> Result<(usize, &'a DimensionPrimitive, crate::dmp::PhaseSystem), ServiceError> {
    let (dims, phase) = match space {
        Space::Joint => {
            let p = sub
                .joint
                .as_ref()
                .ok_or_else(|| unusable("This task was not learned in joint space."))?;
            (&p.dims, p.phase)
        }
        Space::Cartesian => {
            let p = sub
                .cartesian
                .as_ref()
                .ok_or_else(|| unusable("This task was not learned in Cartesian space."))?;
            (&p.position.dims, p.position.phase)
        }
    };
    let i = match name {
        None => 0,
        Some(n) => dims.iter().position(|d| d.name == n).ok_or_else(|| {
            let known: Vec<&str> = dims.iter().map(|d| d.name.as_str()).collect();
            ServiceError::InvalidParameter(format!(
                "dimension {n:?} is not one of {}.",
                known.join(", ")
            ))
        })?,
    };
    Ok((i, &dims[i], phase))
}

/// Kernel centres and widths of one dimension of one subtask (paper Fig. 2), with the layout
/// not in use computed for the same kernel count beside it.
pub fn kernel_figure(
    learned: &Learned,
    space: Space,
    subtask: usize,
    dimension: Option<&str>,
) -> Result<KernelLayouts, ServiceError> {
    let (model, compiled) = (&learned.stored, &learned.compiled);
    let sub = compiled.subtasks.get(subtask).ok_or_else(|| {
        ServiceError::InvalidParameter(format!(
            "subtask {subtask} does not exist; this task has {} (numbered from 0).",
            compiled.subtasks.len()
        ))
    })?;
    let (i, dim, phase) = dimension_of(sub, space, dimension)?;
    let subs = reproduced(learned, space)?;
    let demo = &subs[subtask];
    let s = normalised(&demo.times);
    let opts = core_options(model)?;
    let critical: Vec<Critical> = if dim.critical_points.is_empty() {
        critical_points(&s, &demo.demo[i], &opts.critical_points)
    } else {
        dim.critical_points.clone()
    }
    .into_iter()
    .map(|c| Critical {
        s: c.s,
        kind: kind_name(c.kind).into(),
    })
    .collect();
    let k = &dim.forcing.kernels;
    let n = k.centres.len();
    let mut layouts = vec![Layout {
        name: dim.layout.to_string(),
        in_use: true,
        centres: k.centres.clone(),
        widths: k.widths.clone(),
    }];
    let other = match dim.layout {
        LayoutKind::Optimized => LayoutKind::Equal,
        LayoutKind::Equal | LayoutKind::EqualPhase => LayoutKind::Optimized,
    };
    let crit_s: Vec<f64> = critical.iter().map(|c| c.s).collect();
    if let Ok(alt) = kernels(other, n, &crit_s, &opts.layout_params(), &phase) {
        let alt_layout = Layout {
            name: other.to_string(),
            in_use: false,
            centres: alt.centres,
            widths: alt.widths,
        };
        // Equal first, as in the paper's figure.
        if other == LayoutKind::Equal {
            layouts.insert(0, alt_layout);
        } else {
            layouts.push(alt_layout);
        }
    }
    Ok(KernelLayouts {
        title: format!(
            "{}: kernels of {} in subtask {}",
            model.task, dim.name, subtask
        ),
        subtitle: Some(format!(
            "{}, {} kernels, {} critical point(s); the same count in both layouts",
            space_title(space),
            n,
            critical.len()
        )),
        layouts,
        critical,
        demo_s: s,
        demo_y: demo.demo[i].clone(),
    })
}

fn joint_views(recorded: &Plan, planned: &[Plan], space: Space) -> Vec<View> {
    recorded
        .names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let (u, k) = unit(space, i);
            View {
                title: name.clone(),
                x_label: "time (s)".into(),
                y_label: format!("{name} ({u})"),
                recorded: Path {
                    x: recorded.times.clone(),
                    y: scaled(&recorded.position[i], k),
                },
                plans: planned
                    .iter()
                    .map(|p| Path {
                        x: p.times.clone(),
                        y: scaled(&p.position[i], k),
                    })
                    .collect(),
                goals: Path {
                    x: planned.iter().map(|p| p.times[p.times.len() - 1]).collect(),
                    y: planned
                        .iter()
                        .map(|p| k * p.position[i][p.times.len() - 1])
                        .collect(),
                },
                equal_aspect: false,
                min_y_span: min_span(u),
            }
        })
        .collect()
}

/// A requested plan against the recorded movement (the plan with every default), per column.
pub fn plan_figure(
    task: &str,
    compiled: &Compiled,
    spec: &PlanSpec,
    max_samples: usize,
) -> Result<Fan, ServiceError> {
    let space = spec
        .space
        .unwrap_or_else(|| crate::service::learning::plan::request::default_space(compiled));
    let recorded = plan(
        compiled,
        &PlanSpec {
            space: Some(space),
            dt: spec.dt,
            ..PlanSpec::default()
        },
        max_samples,
    )?;
    let planned = plan(compiled, spec, max_samples)?;
    let mut views = joint_views(&recorded, std::slice::from_ref(&planned), space);
    if space == Space::Cartesian {
        views.truncate(3);
    }
    Ok(Fan {
        title: format!("{task}: plan and recorded movement"),
        subtitle: Some(format!(
            "{}, {:.2} s at {} s; the cross marks where the plan ends",
            space_title(space),
            planned.times[planned.times.len() - 1],
            planned.dt
        )),
        goal_label: "where the plan ends".into(),
        views,
    })
}

/// The grid of a fan: `size` x `size` positions, `spacing` m apart on the table plane (the
/// activities' [`Grid`]); `None` takes the activity check's 0.1 m, or
/// [`GOAL_GRID_SPACING`] for a task that is not an activity.
pub struct FanGrid {
    pub size: usize,
    pub spacing: Option<f64>,
    /// The space an activity is planned in: the plan endpoint's default (Cartesian for an
    /// activity learned in it; every sample is then checked by inverse kinematics).
    pub space: Option<Space>,
}

/// Spacing of the goal grid of a task without objects: its final position is moved, and a
/// tenth of a metre would leave most of a small movement's grid out of reach.
pub const GOAL_GRID_SPACING: f64 = 0.05;

fn path(p: &[Vector3<f64>], a: usize, b: usize) -> Path {
    Path {
        x: p.iter().map(|v| 1000.0 * v[a]).collect(),
        y: p.iter().map(|v| 1000.0 * v[b]).collect(),
    }
}

/// The hand's path of a plan: its position columns (Cartesian), or forward kinematics of its
/// joints.
fn hand(p: &Plan) -> Vec<Vector3<f64>> {
    match p.space {
        Space::Cartesian => (0..p.times.len())
            .map(|k| Vector3::new(p.position[0][k], p.position[1][k], p.position[2][k]))
            .collect(),
        Space::Joint => (0..p.times.len())
            .map(|k| {
                forward(&std::array::from_fn(|j| p.position[j][k]))
                    .translation
                    .vector
            })
            .collect(),
    }
}

/// A hand path, and the points it was asked to reach.
type Reached = (Vec<Vector3<f64>>, Vec<Vector3<f64>>);

/// Plans the grid asks for: the hand path of each, and the points it was asked to reach.
struct Fanned {
    recorded: Vec<Vector3<f64>>,
    plans: Vec<Reached>,
    refused: usize,
    what: String,
    goal_label: &'static str,
}

/// A refusal of one grid position (unreachable, outside the limits) leaves it out; anything
/// else is the request's or the service's error.
fn planned_or_refused(r: Result<Plan, PlanError>) -> Result<Option<Plan>, ServiceError> {
    match r {
        Ok(p) => Ok(Some(p)),
        Err(PlanError::Refused(_) | PlanError::Invalid { .. }) => Ok(None),
        Err(e) => Err(e.into()),
    }
}

/// An activity: its objects moved together over the grid, as the generalisation check moves
/// them; the marks are the hand targets that moved with them.
fn activity_fan(
    compiled: &Compiled,
    binding: &ActivityBinding,
    grid: &Grid,
    space: Space,
    max_samples: usize,
) -> Result<Fanned, ServiceError> {
    let moved: Vec<String> = binding
        .anchored_objects()
        .iter()
        .map(|s| s.to_string())
        .collect();
    if moved.is_empty() {
        return Err(unusable(
            "No goal of this activity follows an object, so moving the objects changes nothing.",
        ));
    }
    let request = |objects| PlanSpec {
        space: Some(space),
        objects,
        ..PlanSpec::default()
    };
    let recorded = hand(&plan(compiled, &request(None), max_samples)?);
    let (mut plans, mut refused) = (Vec::new(), 0);
    for d in grid.displacements() {
        let objects = grid_objects(binding, d);
        let planned = plan(compiled, &request(Some(objects)), max_samples);
        match planned_or_refused(planned)? {
            Some(p) => {
                let targets = p
                    .activity
                    .iter()
                    .flat_map(|a| &a.subtasks)
                    .filter(|s| s.moved)
                    .map(|s| Vector3::new(s.target[0], s.target[1], s.target[2]))
                    .collect();
                plans.push((hand(&p), targets));
            }
            None => refused += 1,
        }
    }
    Ok(Fanned {
        recorded,
        plans,
        refused,
        what: format!(
            "{} moved on a {} x {} grid, {:.0} mm apart, {}",
            moved.join(" and "),
            grid.size,
            grid.size,
            1000.0 * grid.spacing_m,
            space_title(space)
        ),
        goal_label: "hand target that moved with the object",
    })
}

/// A task without objects: its final position moved over the grid (orientation kept), in
/// Cartesian space.
fn goal_fan(compiled: &Compiled, grid: &Grid, max_samples: usize) -> Result<Fanned, ServiceError> {
    let cartesian = |goal| PlanSpec {
        space: Some(Space::Cartesian),
        goal,
        ..PlanSpec::default()
    };
    let recorded = plan(compiled, &cartesian(None), max_samples)?;
    let n = recorded.times.len();
    let last: Vec<f64> = recorded.position.iter().map(|c| c[n - 1]).collect();
    let (mut plans, mut refused) = (Vec::new(), 0);
    for d in grid.displacements() {
        let mut goal = last.clone();
        goal[0] += d.x;
        goal[1] += d.y;
        let target = Vector3::new(goal[0], goal[1], goal[2]);
        match planned_or_refused(plan(compiled, &cartesian(Some(goal)), max_samples))? {
            Some(p) => plans.push((hand(&p), vec![target])),
            None => refused += 1,
        }
    }
    Ok(Fanned {
        recorded: hand(&recorded),
        plans,
        refused,
        what: format!(
            "final position moved on a {} x {} grid, {:.0} mm apart",
            grid.size,
            grid.size,
            1000.0 * grid.spacing_m
        ),
        goal_label: "goal asked for",
    })
}

/// Generalisation (paper Fig. 7, 8): the hand's path as recorded and as planned for every
/// position of a grid, seen from above and from the front. An activity moves its objects (the
/// goals that follow them move too); another task moves its final position. Positions the
/// planner refuses (out of reach, outside the joint limits) are left out and counted.
pub fn fan_figure(
    model: &StoredModel,
    compiled: &Compiled,
    grid: &FanGrid,
    max_samples: usize,
) -> Result<Fan, ServiceError> {
    let default = match &compiled.binding {
        Some(_) => Grid::default().spacing_m,
        None => GOAL_GRID_SPACING,
    };
    let g = Grid {
        size: grid.size,
        spacing_m: grid.spacing.unwrap_or(default),
    };
    g.validate()?;
    let f = match &compiled.binding {
        Some(b) => activity_fan(
            compiled,
            b,
            &g,
            grid.space.unwrap_or_else(|| {
                crate::service::learning::plan::request::default_space(compiled)
            }),
            max_samples,
        )?,
        None => goal_fan(compiled, &g, max_samples)?,
    };
    let view = |title: &str, a: usize, b: usize, names: (&str, &str)| View {
        title: title.into(),
        x_label: format!("{} (mm)", names.0),
        y_label: format!("{} (mm)", names.1),
        recorded: path(&f.recorded, a, b),
        plans: f.plans.iter().map(|(p, _)| path(p, a, b)).collect(),
        goals: Path {
            x: f.plans
                .iter()
                .flat_map(|(_, g)| g.iter().map(|v| 1000.0 * v[a]))
                .collect(),
            y: f.plans
                .iter()
                .flat_map(|(_, g)| g.iter().map(|v| 1000.0 * v[b]))
                .collect(),
        },
        equal_aspect: true,
        min_y_span: min_span("mm"),
    };
    Ok(Fan {
        title: format!("{}: plans for a grid of positions", model.task),
        subtitle: Some(format!(
            "hand path; {}{}",
            f.what,
            if f.refused > 0 {
                format!("; {} of {} refused", f.refused, f.refused + f.plans.len())
            } else {
                String::new()
            }
        )),
        goal_label: f.goal_label.into(),
        views: vec![
            view("from above", 0, 1, ("x", "y")),
            view("from the front", 0, 2, ("x", "z")),
        ],
    })
}
