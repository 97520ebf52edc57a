//! `generate` and `check`: synthetic demonstrations of an activity of daily living, and the
//! generalisation check of the paper's second session on one, without the service. `check`
//! learns exactly as an upload to the service does and runs the same check as its
//! `generalisation` endpoint, so the README's table comes from these two commands.

use std::path::PathBuf;

use clap::Args;

use super::{write_file, CliError};
use crate::activities::{
    builtin, generate_demonstration, Grid, Scene, SyntheticConfig, SyntheticTrial,
};
use crate::dmp::GoalScaling;
use crate::service::activities::positions;
use crate::service::learning::generalise::{check, CheckReport, CheckSpec};
use crate::service::learning::plan::OnTooFast;
use crate::service::learning::{compile, learn, ActivityContext, LearnSettings};
use crate::storage::Space;

/// Arguments of `generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// drinking, eating or pouring.
    pub activity: String,
    /// Trials to generate (each with its own variation and noise).
    #[arg(long, default_value_t = 5)]
    pub trials: usize,
    /// Seed of the first trial (the others take the next ones).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Recording rate, Hz.
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// Where to write the upload (the service's JSON demonstration format, with `objects`).
    #[arg(short = 'o', long)]
    pub output: PathBuf,
}

/// Arguments of `check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// A demonstration in the service's JSON upload format with `objects` (e.g. from
    /// `generate`).
    pub demonstration: PathBuf,
    /// The built-in activity it shows: drinking, eating or pouring.
    #[arg(long)]
    pub activity: String,
    /// Plan space: cartesian (checked through its joint setpoints) or joint; by default the
    /// plan endpoint's (cartesian for an activity, the measured best).
    #[arg(long)]
    pub space: Option<String>,
    /// How the plans reach the moved goals: similarity (the demonstrated path moved, turned and
    /// scaled onto the new start and goal), offset (the demonstrated shape plus the goal's
    /// offset) or paper (eq. 2, the forcing term scaled by the goal's displacement); by
    /// default the plan endpoint's (similarity).
    #[arg(long)]
    pub generalisation: Option<String>,
    /// Judge a plan that is too fast for the robot at the demonstrated pace as refused,
    /// instead of slowing it as the plan endpoint does by default.
    #[arg(long)]
    pub refuse_too_fast: bool,
    /// Grid positions per side (odd).
    #[arg(long, default_value_t = 5)]
    pub grid: usize,
    /// Distance between grid positions, m.
    #[arg(long, default_value_t = 0.1)]
    pub spacing: f64,
    /// Also write the whole report as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Learn with this kernel layout instead of the upload's (equal, optimized, equal-phase).
    #[arg(long)]
    pub layout: Option<String>,
    /// Learn with this regression instead of the upload's (ls, lwr).
    #[arg(long)]
    pub regression: Option<String>,
}

/// What was learned for the check: the figures `check` prints before the grid.
#[derive(Debug, Clone)]
pub struct Learned {
    pub layout: String,
    pub regression: String,
    pub subtasks: usize,
    pub dimensions: usize,
    pub kernels: usize,
    pub parameter_bytes: u64,
    /// Median and largest NDE max over the dimensions, fractions.
    pub nde_median: f64,
    pub nde_worst: f64,
    pub seconds: f64,
}

impl Learned {
    fn of(model: &crate::storage::LearnedModel, settings: &LearnSettings, seconds: f64) -> Learned {
        let dims: Vec<&crate::storage::DimensionModel> =
            model.subtasks.iter().flat_map(|s| &s.dimensions).collect();
        let mut nde: Vec<f64> = dims.iter().map(|d| d.nde_max).collect();
        nde.sort_by(f64::total_cmp);
        Learned {
            layout: settings.layout.clone(),
            regression: settings.regression.clone(),
            subtasks: model.subtasks.len(),
            dimensions: dims.len(),
            kernels: dims.iter().map(|d| d.kernels).sum(),
            parameter_bytes: model.parameter_bytes(),
            nde_median: nde.get(nde.len() / 2).copied().unwrap_or(f64::NAN),
            nde_worst: nde.last().copied().unwrap_or(f64::NAN),
            seconds,
        }
    }
}

/// A demonstration as the service's JSON upload: trials of `t` and `joints`, and the objects'
/// positions. Boundaries are left to the service's segmentation (the trials pause between
/// subtasks).
pub fn upload_json(trials: &[SyntheticTrial]) -> serde_json::Value {
    let objects: serde_json::Map<String, serde_json::Value> = trials
        .first()
        .map(|t| {
            t.objects
                .iter()
                .map(|(k, v)| (k.clone(), serde_json::json!([v.x, v.y, v.z])))
                .collect()
        })
        .unwrap_or_default();
    serde_json::json!({
        "trials": trials
            .iter()
            .map(|t| serde_json::json!({ "t": t.times, "joints": t.joints }))
            .collect::<Vec<_>>(),
        "objects": objects,
    })
}

/// [`upload_json`] with each trial's own boundaries: where the generator ended each subtask,
/// one list per trial.
pub fn upload_json_per_trial(trials: &[SyntheticTrial]) -> serde_json::Value {
    let mut upload = upload_json(trials);
    upload["boundaries"] =
        serde_json::json!(trials.iter().map(|t| &t.boundaries).collect::<Vec<_>>());
    upload
}

fn input(e: impl std::fmt::Display) -> CliError {
    CliError::Input(e.to_string())
}

pub fn generate(args: &GenerateArgs) -> Result<(), CliError> {
    let activity = builtin(&args.activity).ok_or_else(|| {
        CliError::Input(format!(
            "{}: the generator knows drinking, eating and pouring",
            args.activity
        ))
    })?;
    if !(1..=50).contains(&args.trials) || !(100.0..=1000.0).contains(&args.rate) {
        return Err(CliError::Input(
            "--trials must be 1 to 50 and --rate 100 to 1000 Hz".into(),
        ));
    }
    let cfg = SyntheticConfig {
        rate_hz: args.rate,
        ..Default::default()
    };
    let trials = generate_demonstration(&activity, &Scene::default(), args.trials, args.seed, &cfg)
        .map_err(|e| CliError::Failed(e.to_string()))?;
    write_file(&args.output, &upload_json(&trials).to_string())?;
    println!(
        "{}: {} trials at {} Hz, {:.1} s each on average -> {}",
        args.activity,
        trials.len(),
        args.rate,
        trials
            .iter()
            .map(|t| t.times.last().copied().unwrap_or(0.0))
            .sum::<f64>()
            / trials.len() as f64,
        args.output.display()
    );
    Ok(())
}

/// Learns the demonstration and checks it over the grid.
pub fn check_file(args: &CheckArgs) -> Result<(Learned, CheckReport), CliError> {
    let template = builtin(&args.activity).ok_or_else(|| {
        CliError::Input(format!(
            "--activity {}: one of drinking, eating, pouring",
            args.activity
        ))
    })?;
    let space = match args.space.as_deref() {
        None => None,
        Some("joint") => Some(Space::Joint),
        Some("cartesian") => Some(Space::Cartesian),
        Some(other) => {
            return Err(CliError::Input(format!(
                "--space {other}: joint or cartesian"
            )))
        }
    };
    let generalisation = match args.generalisation.as_deref() {
        None => None,
        Some("offset") => Some(GoalScaling::Offset),
        Some("paper") => Some(GoalScaling::Paper),
        Some("similarity") => Some(GoalScaling::Similarity),
        Some(other) => {
            return Err(CliError::Input(format!(
                "--generalisation {other}: similarity, offset or paper"
            )))
        }
    };
    let bytes = std::fs::read(&args.demonstration)
        .map_err(|e| CliError::Input(format!("{}: {e}", args.demonstration.display())))?;
    let mut upload = crate::service::upload::from_json(&bytes).map_err(input)?;
    if let Some(l) = &args.layout {
        upload.options.layout = l.clone();
    }
    if let Some(r) = &args.regression {
        upload.options.regression = r.clone();
    }
    upload.options.validate().map_err(input)?;
    let objects = upload.objects.as_ref().ok_or_else(|| {
        CliError::Input("the demonstration has no \"objects\": where each object stood".into())
    })?;
    let context = ActivityContext {
        template,
        objects: positions(objects).map_err(input)?,
    };
    let started = std::time::Instant::now();
    let model = learn(
        &upload.trials,
        upload.boundaries.as_ref(),
        &upload.options,
        Some(&context),
    )
    .map_err(input)?;
    let learned = Learned::of(&model, &upload.options, started.elapsed().as_secs_f64());
    let compiled = compile(&model).map_err(|e| CliError::Failed(e.to_string()))?;
    let spec = CheckSpec {
        grid: Grid {
            size: args.grid,
            spacing_m: args.spacing,
        },
        space,
        generalisation,
        on_too_fast: args.refuse_too_fast.then_some(OnTooFast::Refuse),
        ..Default::default()
    };
    Ok((learned, check(&compiled, &spec, 1_000_000).map_err(input)?))
}

fn cell(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or("-".into(), |v| format!("{:.*}", digits, v * scale))
}

pub fn run_check(args: &CheckArgs) -> Result<(), CliError> {
    let (l, r) = check_file(args)?;
    println!(
        "learned with {} layout, {} regression: {} subtasks, {} dimensions, {} kernels ({} parameter bytes), NDE max median {:.3} %, worst {:.3} %, in {:.0} ms",
        l.layout,
        l.regression,
        l.subtasks,
        l.dimensions,
        l.kernels,
        l.parameter_bytes,
        100.0 * l.nde_median,
        100.0 * l.nde_worst,
        1e3 * l.seconds
    );
    println!(
        "{} ({} space, {} generalisation), objects moved: {}; criteria: hand within {} mm and {} deg of every subtask's target, no limit crossed, hand speed profile correlation >= {}",
        r.activity,
        r.space.as_str(),
        r.generalisation.as_str(),
        r.moved_objects.join(", "),
        r.criteria.position_tolerance_m * 1e3,
        r.criteria.orientation_tolerance_deg,
        r.criteria.min_speed_correlation
    );
    println!("dx (m)  dy (m)  ok   pos (mm)  ori (deg)  corr   v/vmax  T (s)  slowed  turn  tilt  bend (mm)  refused");
    for p in &r.results {
        let slowed = p.time_scale.iter().cloned().fold(f64::NAN, f64::max);
        let grasp = p
            .grasps
            .iter()
            .flatten()
            .fold((0.0f64, 0.0f64), |(t, l), g| {
                (t.max(g.turn_deg.abs()), l.max(g.tilt_deg))
            });
        println!(
            "{:>6.2}  {:>6.2}  {:<3}  {:>8}  {:>9}  {:>5}  {:>6}  {:>5}  {:>6}  {:>4.0}  {:>4.0}  {:>9}  {}",
            p.displacement_m[0],
            p.displacement_m[1],
            if p.success { "yes" } else { "no" },
            cell(p.position_error_m, 1e3, 2),
            cell(p.orientation_error_deg, 1.0, 2),
            cell(p.speed_correlation, 1.0, 3),
            cell(p.velocity_ratio, 1.0, 2),
            cell(p.duration_s, 1.0, 1),
            cell(slowed.is_finite().then_some(slowed), 1.0, 2),
            grasp.0,
            grasp.1,
            cell(p.path_bend_m, 1e3, 1),
            p.refused.as_deref().unwrap_or("")
        );
    }
    println!(
        "success {}/{} ({:.0} %, {} slowed, {} grasped otherwise); worst: position {} mm, orientation {} deg, correlation {}, velocity {} of the limit",
        r.succeeded,
        r.positions,
        r.success_rate * 100.0,
        r.succeeded_slowed,
        r.succeeded_regrasped,
        cell(r.worst_position_error_m, 1e3, 2),
        cell(r.worst_orientation_error_deg, 1.0, 2),
        cell(r.worst_speed_correlation, 1.0, 3),
        cell(r.worst_velocity_ratio, 1.0, 2)
    );
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&r).map_err(|e| CliError::Failed(e.to_string()))?;
        write_file(path, &text)?;
    }
    Ok(())
}
