//! The README's table of generalisation to moved objects, on both demonstration generators:
//! for each generator, activity and seed, a demonstration (5 trials at 1 kHz, with the objects'
//! positions) uploaded as the service's JSON, learned as an upload is, and planned for the 24
//! displaced positions of the 5 x 5 grid with the plan endpoint's default request (only the
//! objects), each plan judged independently (`tests/support/judge.rs`).
//!
//! ```sh
//! cargo test --test generalisation -- --ignored --nocapture table
//! ```
//!
//! `DMP_TABLE_GENERATORS` (`synthetic,kinesthetic`), `DMP_TABLE_ACTIVITIES`
//! (`drinking,eating,pouring`), `DMP_TABLE_SEEDS` (`1,2,3,4,5`) and `DMP_TABLE_BOUNDARIES`
//! (what the uploads carry: `per-trial`, one list per trial, by default; `mean`, the mean over
//! the trials of each boundary; `none`, the service segments) narrow or change it.
//! The one test that always runs checks a single position of each generator, so the command
//! cannot rot.

#[path = "support/judge.rs"]
mod judge;
#[path = "support/kinesthetic/mod.rs"]
mod kinesthetic;

use std::collections::BTreeMap;
use std::time::Instant;

use dmp_planner::activities::{builtin, generate_demonstration, Grid, Scene, SyntheticConfig};
use dmp_planner::cli::adl::upload_json;
use dmp_planner::service::activities::positions;
use dmp_planner::service::error::ServiceError;
use dmp_planner::service::learning::{compile, learn, plan, ActivityContext, Compiled, PlanSpec};
use judge::{judge, reachable, Planned, Truth, Verdict};
use kinesthetic::Boundaries;
use nalgebra::Vector3;
use serde_json::Value;

/// One demonstration to evaluate.
struct Case {
    generator: &'static str,
    activity: String,
    seed: u64,
    upload: Value,
    truth: Truth,
    /// How the scene differs: the object's distance from the base and side, the table height.
    scene: String,
}

fn synthetic(activity: &str, seed: u64, boundaries: Boundaries) -> Case {
    let template = builtin(activity).unwrap();
    let scene = Scene::default();
    // Seeds 1, 11, 21, ...: five trials each, none shared.
    let first = 1 + 10 * (seed - 1);
    let trials =
        generate_demonstration(&template, &scene, 5, first, &SyntheticConfig::default()).unwrap();
    let truth = judge::truth_of_synthetic(&template, &scene, &trials);
    let o = scene.objects[truth.moved_object()];
    let mut upload = upload_json(&trials);
    match boundaries {
        Boundaries::None => {}
        Boundaries::Mean => {
            let n = trials.len() as f64;
            let mean: Vec<f64> = (0..trials[0].boundaries.len())
                .map(|i| trials.iter().map(|t| t.boundaries[i]).sum::<f64>() / n)
                .collect();
            upload["boundaries"] = serde_json::json!(mean);
        }
        Boundaries::PerTrial => upload = dmp_planner::cli::adl::upload_json_per_trial(&trials),
    }
    Case {
        generator: "synthetic",
        activity: activity.into(),
        seed,
        upload,
        scene: format!("{:.2} m, y {:+.2}, table {:+.2}", o.xy().norm(), o.y, -0.30),
        truth,
    }
}

fn kinesthetic_case(activity: &str, seed: u64, boundaries: Boundaries) -> Case {
    let d = kinesthetic::demonstration(activity, seed, &kinesthetic::Config::default());
    let truth = judge::truth_of_kinesthetic(&d);
    let o = d.scene.objects[truth.moved_object()];
    Case {
        generator: "kinesthetic",
        activity: activity.into(),
        seed,
        upload: d.upload(boundaries),
        scene: format!(
            "{:.2} m, y {:+.2}, table {:+.2}",
            o.xy().norm(),
            o.y,
            d.scene.table_z
        ),
        truth,
    }
}

/// The upload learned as the service learns it.
fn learned(case: &Case) -> Result<Compiled, ServiceError> {
    let upload = dmp_planner::service::upload::from_json(case.upload.to_string().as_bytes())?;
    let context = ActivityContext {
        template: builtin(&case.activity).unwrap(),
        objects: positions(upload.objects.as_ref().unwrap())?,
    };
    let model = learn(
        &upload.trials,
        upload.boundaries.as_ref(),
        &upload.options,
        Some(&context),
    )?;
    Ok(compile(&model).unwrap())
}

/// What became of one position.
enum Outcome {
    Planned(Verdict),
    Refused { code: String, detail: String },
}

struct Row {
    reachable: usize,
    succeeded: usize,
    refused_right: usize,
    /// Positions that count against the planner: a failed plan, or a refusal where a grasp
    /// was reachable.
    wrong: Vec<String>,
    worst_correlation: f64,
    worst_position_mm: f64,
    slowed: usize,
    seconds: f64,
}

fn evaluate(case: &Case, only: Option<usize>) -> Result<Row, ServiceError> {
    let started = Instant::now();
    let model = learned(case)?;
    let object = case.truth.moved_object().to_string();
    let recorded = case.truth.objects[&object];
    let object_subtasks: Vec<usize> = (0..case.truth.goals.len())
        .filter(|&i| matches!(case.truth.goals[i], judge::TrueGoal::Object { .. }))
        .collect();
    let mut row = Row {
        reachable: 0,
        succeeded: 0,
        refused_right: 0,
        wrong: Vec::new(),
        worst_correlation: 1.0,
        worst_position_mm: 0.0,
        slowed: 0,
        seconds: 0.0,
    };
    for (k, d) in Grid::default().displacements().into_iter().enumerate() {
        if only.is_some_and(|o| o != k) {
            continue;
        }
        let at = recorded + d;
        let (now, spec) = moved(case, &object, at);
        let outcome = match plan(&model, &spec, 1_000_000) {
            Ok(p) => {
                if p.time_scale.iter().any(|s| *s > 1.0) {
                    row.slowed += 1;
                }
                Outcome::Planned(judge(&case.truth, &now, &Planned::from_plan(&p)))
            }
            Err(e) => Outcome::Refused {
                code: e.code().to_string(),
                detail: e.to_string(),
            },
        };
        let is_reachable = |i: &usize| reachable(&case.truth, *i, &at);
        match outcome {
            Outcome::Planned(v) => {
                row.reachable += 1;
                row.worst_correlation = row.worst_correlation.min(v.worst_correlation);
                row.worst_position_mm = row.worst_position_mm.max(v.worst_position_m * 1e3);
                if v.success {
                    row.succeeded += 1;
                } else {
                    row.wrong.push(format!(
                        "({:+.1}, {:+.1}) planned: {}",
                        d.x,
                        d.y,
                        v.failures.join("; ")
                    ));
                }
            }
            Outcome::Refused { code, detail } => {
                if object_subtasks.iter().all(is_reachable) {
                    row.reachable += 1;
                    row.wrong.push(format!(
                        "({:+.1}, {:+.1}) refused {code}: {detail}",
                        d.x, d.y
                    ));
                } else {
                    row.refused_right += 1;
                }
            }
        }
    }
    row.seconds = started.elapsed().as_secs_f64();
    Ok(row)
}

/// The case's objects with `object` moved to `at`, and the plan request a bridge sends for
/// them (only the objects: everything else the plan endpoint's default).
fn moved(
    case: &Case,
    object: &str,
    at: Vector3<f64>,
) -> (BTreeMap<String, Vector3<f64>>, PlanSpec) {
    let now: BTreeMap<String, Vector3<f64>> = case
        .truth
        .objects
        .iter()
        .map(|(n, p)| (n.clone(), if n == object { at } else { *p }))
        .collect();
    let spec = PlanSpec {
        objects: Some(
            now.iter()
                .map(|(n, p)| (n.clone(), vec![p.x, p.y, p.z]))
                .collect(),
        ),
        ..Default::default()
    };
    (now, spec)
}

/// The comma-separated numbers of `var`, or of `default`.
fn numbers<T: std::str::FromStr>(var: &str, default: &str) -> Vec<T>
where
    T::Err: std::fmt::Debug,
{
    list(var, default)
        .iter()
        .map(|s| s.parse().unwrap_or_else(|e| panic!("{var}: {s:?}: {e:?}")))
        .collect()
}

fn list(var: &str, default: &str) -> Vec<String> {
    std::env::var(var)
        .unwrap_or_else(|_| default.into())
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect()
}

/// The cases the environment names, generator by generator, activity by activity, seed by
/// seed (`DMP_TABLE_GENERATORS`, `DMP_TABLE_ACTIVITIES` and `DMP_TABLE_SEEDS`, comma-separated,
/// each defaulting to the list given), each built when it is reached.
fn cases(
    generators: &str,
    activities: &str,
    seeds: &str,
    boundaries: Boundaries,
) -> impl Iterator<Item = Case> {
    let activities = list("DMP_TABLE_ACTIVITIES", activities);
    let seeds: Vec<u64> = numbers("DMP_TABLE_SEEDS", seeds);
    list("DMP_TABLE_GENERATORS", generators)
        .into_iter()
        .flat_map(move |g| {
            let seeds = seeds.clone();
            activities.clone().into_iter().flat_map(move |a| {
                let g = g.clone();
                seeds.clone().into_iter().map(move |seed| match g.as_str() {
                    "synthetic" => synthetic(&a, seed, boundaries),
                    _ => kinesthetic_case(&a, seed, boundaries),
                })
            })
        })
}

/// The case's upload segmented, lined up and averaged per subtask, as the service learns it.
fn averaged_subtasks(case: &Case) -> Vec<dmp_planner::service::learning::SubtaskDemo> {
    let upload =
        dmp_planner::service::upload::from_json(case.upload.to_string().as_bytes()).unwrap();
    dmp_planner::service::learning::subtask_demos(
        &upload.trials,
        upload.boundaries.as_ref(),
        &upload.options,
        Some(case.truth.goals.len()),
        None,
    )
    .unwrap()
}

#[test]
#[ignore = "the README's table: run with --ignored --nocapture"]
fn table() {
    let boundaries = match std::env::var("DMP_TABLE_BOUNDARIES").as_deref() {
        Ok("none") => Boundaries::None,
        Ok("mean") => Boundaries::Mean,
        _ => Boundaries::PerTrial,
    };
    println!("| generator | activity | seed | object recorded at | reachable | succeeded | refused, rightly | slowed | worst shape | worst end (mm) |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut details = Vec::new();
    let (mut total_reachable, mut total_succeeded) = (0, 0);
    for case in cases(
        "synthetic,kinesthetic",
        "drinking,eating,pouring",
        "1,2,3,4,5",
        boundaries,
    ) {
        match evaluate(&case, None) {
            Ok(r) => {
                total_reachable += r.reachable;
                total_succeeded += r.succeeded;
                println!(
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {:.2} | {:.1} |",
                    case.generator,
                    case.activity,
                    case.seed,
                    case.scene,
                    r.reachable,
                    r.succeeded,
                    r.refused_right,
                    r.slowed,
                    r.worst_correlation,
                    r.worst_position_mm
                );
                for w in r.wrong {
                    details.push(format!(
                        "{} {} {}: {w}",
                        case.generator, case.activity, case.seed
                    ));
                }
                eprintln!(
                    "  ({} {} {}: {:.1} s)",
                    case.generator, case.activity, case.seed, r.seconds
                );
            }
            Err(e) => {
                println!(
                    "| {} | {} | {} | {} | upload refused: {} | | | | | |",
                    case.generator, case.activity, case.seed, case.scene, e
                );
            }
        }
    }
    println!("\n{total_succeeded} of {total_reachable} reachable positions succeeded");
    // What failed, by kind (a position can fail in several ways).
    let mut kinds: BTreeMap<String, usize> = BTreeMap::new();
    for d in &details {
        for part in d
            .split(": ")
            .skip(1)
            .collect::<Vec<_>>()
            .join(": ")
            .split("; ")
        {
            let kind: String = part
                .split_whitespace()
                .filter(|w| !w.chars().any(|c| c.is_ascii_digit()))
                .take(6)
                .collect::<Vec<_>>()
                .join(" ");
            *kinds.entry(kind).or_default() += 1;
        }
    }
    for (k, n) in &kinds {
        println!("{n:>4}  {k}");
    }
    if std::env::var("DMP_TABLE_DETAILS").is_ok() {
        for d in details {
            println!("- {d}");
        }
    }
}

/// The command above stays runnable: one position of each generator, learned and judged.
#[test]
fn one_position_of_each_generator_is_judged() {
    for case in [
        synthetic("drinking", 1, Boundaries::Mean),
        kinesthetic_case("drinking", 2, Boundaries::Mean),
    ] {
        let row = evaluate(&case, Some(12)).unwrap();
        assert_eq!(row.reachable + row.refused_right, 1);
    }
}

/// Near-row positions of the second generator whose hand path passes inside the elbow's inner
/// limit, deeper than the bend reaches (pouring seed 1 "put the bottle back", eating seed 5
/// "take the food to the mouth", at (-0.2, 0.0)): followed in joint space within the joint
/// ranges, they are planned and judged a success (both were refused `path_unreachable`).
#[test]
fn near_row_positions_past_the_elbow_are_planned() {
    for (activity, seed) in [("pouring", 1), ("eating", 5)] {
        let case = kinesthetic_case(activity, seed, Boundaries::PerTrial);
        let row = evaluate(&case, Some(2)).unwrap();
        assert_eq!(
            (row.reachable, row.succeeded),
            (1, 1),
            "{activity} {seed}: {:?}",
            row.wrong
        );
    }
}

/// Where a subtask's hand-speed profile is lost: its correlation with the demonstration's (the
/// generator's truth) for the averaged demonstration the service learns from, the learned
/// rollout at the demonstrated goal as it is and held at rest on its goal, and the plan for the
/// objects where they were recorded (its hand poses, and the forward kinematics of its joint
/// setpoints as the judge takes them).
///
/// ```sh
/// cargo test --test generalisation -- --ignored --nocapture shape_losses
/// ```
#[test]
#[ignore = "a diagnostic: run with --ignored --nocapture"]
fn shape_losses() {
    use dmp_planner::dmp::{CartesianSpec, GoalScaling};
    use dmp_planner::service::learning::DEFAULT_DT;
    let profile = |times: &[f64], xyz: [&[f64]; 3]| {
        let p: Vec<Vector3<f64>> = (0..times.len())
            .map(|k| Vector3::new(xyz[0][k], xyz[1][k], xyz[2][k]))
            .collect();
        judge::movement_profile(times, &p)
    };
    println!("| case | subtask | demo | rollout | held | plan | plan FK | time_scale |");
    println!("|---|---|---|---|---|---|---|---|");
    for mut case in cases(
        "synthetic,kinesthetic",
        "drinking",
        "1,2",
        Boundaries::PerTrial,
    ) {
        let (g, a, seed) = (case.generator, case.activity.clone(), case.seed);
        if let Ok(k) = std::env::var("DMP_SHAPE_KERNELS") {
            case.upload["options"]["kernels"] = serde_json::json!(k.parse::<u64>().unwrap());
        }
        let demos = averaged_subtasks(&case);
        let model = learned(&case).unwrap();
        let spec = PlanSpec {
            objects: Some(
                case.truth
                    .objects
                    .iter()
                    .map(|(n, p)| (n.clone(), vec![p.x, p.y, p.z]))
                    .collect(),
            ),
            ..Default::default()
        };
        let plan = plan(&model, &spec, 1_000_000).unwrap();
        let fk = Planned::from_plan(&plan);
        {
            // How the plan ends: the last speeds of the hand, its orientation and the
            // joints (backward differences over the last three samples, as the judge).
            let n = plan.times.len();
            let h = plan.times[n - 1] - plan.times[n - 2];
            let d3 = |c: &[f64]| (3.0 * c[n - 1] - 4.0 * c[n - 2] + c[n - 3]) / (2.0 * h);
            let linear = (0..3)
                .map(|j| d3(&plan.position[j]).powi(2))
                .sum::<f64>()
                .sqrt();
            let q = |k: usize| {
                nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    plan.position[3][k],
                    plan.position[4][k],
                    plan.position[5][k],
                    plan.position[6][k],
                ))
            };
            let angular = q(n - 2).angle_to(&q(n - 1)) / h;
            let joints = (0..7)
                .map(|j| {
                    let c: Vec<f64> = fk.joints.iter().map(|r| r[j]).collect();
                    d3(&c).abs()
                })
                .fold(0.0, f64::max);
            println!(
                "end of {g} {a} {seed}: hand {:.4} mm/s, {:.4} deg/s; joints {:.4} deg/s",
                linear * 1e3,
                angular.to_degrees(),
                joints.to_degrees()
            );
        }
        for (i, sub) in model.subtasks.iter().enumerate() {
            let truth = &case.truth.profiles[i];
            let r = |p: Vec<f64>| dmp_planner::activities::shape::correlation(&p, truth);
            let c = demos[i].cartesian.as_ref().unwrap();
            let demo = r(profile(
                &c.times,
                [&c.columns[0], &c.columns[1], &c.columns[2]],
            ));
            let cart = sub.cartesian.as_ref().unwrap();
            let mut roll = cart
                .rollout_with(&CartesianSpec {
                    dt: Some(DEFAULT_DT),
                    scaling: GoalScaling::Similarity,
                    ..Default::default()
                })
                .unwrap();
            let xyz = |roll: &dmp_planner::dmp::CartesianRollout| {
                let cols: Vec<Vec<f64>> = (0..3)
                    .map(|j| roll.poses.iter().map(|p| p.position[j]).collect())
                    .collect();
                r(profile(&roll.times, [&cols[0], &cols[1], &cols[2]]))
            };
            let raw = xyz(&roll);
            roll.settle(cart.goal());
            let held = xyz(&roll);
            let a0 = plan.subtask_starts[i];
            let b0 = plan
                .subtask_starts
                .get(i + 1)
                .copied()
                .unwrap_or(plan.times.len() - 1);
            let span = &plan.times[a0..=b0];
            let planned = r(profile(
                span,
                [
                    &plan.position[0][a0..=b0],
                    &plan.position[1][a0..=b0],
                    &plan.position[2][a0..=b0],
                ],
            ));
            let by_fk = r(judge::joints_profile(span, &fk.joints[a0..=b0]));
            println!(
                        "| {g} {a} {seed} | {i} | {demo:.3} | {raw:.3} | {held:.3} | {planned:.3} | {by_fk:.3} | {:.2} | {} |",
                        plan.time_scale.get(i).copied().unwrap_or(f64::NAN),
                        cart.parameter_count()
                    );
        }
    }
}

/// Where a subtask's shape is lost at moved objects, stage by stage, for the grid positions
/// `DMP_SHAPE_POSITIONS` (indices into the grid's 24 displacements, default `0,5,12,18,23`):
/// the correlation with the truth of the similarity rollout between the plan's own start and
/// end of the subtask (`roll`; `offset` marks where the similarity fell back to offsets, with the
/// demonstrated displacement, the path's extent, the asked displacement and the cosine between
/// the two displacements; `asked` where its scale was brought into range), the same held at rest (`held`), the plan's Cartesian path (after any bend, `plan`) and the
/// forward kinematics of its joint setpoints (`FK`, what the judge takes), with the subtask's
/// time scale, whether it was followed in joint space and the plan's bend.
///
/// ```sh
/// DMP_TABLE_GENERATORS=kinesthetic DMP_TABLE_ACTIVITIES=eating DMP_TABLE_SEEDS=1 \
///   cargo test --test generalisation -- --ignored --nocapture moved_shape
/// ```
#[test]
#[ignore = "a diagnostic: run with --ignored --nocapture"]
fn moved_shape() {
    use dmp_planner::dmp::generalisation::{extent, Ends, Similarity};
    use dmp_planner::dmp::{CartesianSpec, GoalScaling, Pose};
    let positions: Vec<usize> = numbers("DMP_SHAPE_POSITIONS", "0,5,12,18,23");
    println!("| case | position | subtask | roll | held | plan | FK | time_scale | joint space | bend mm | scale |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for case in cases("kinesthetic", "eating", "1", Boundaries::PerTrial) {
        let (g, a, seed) = (case.generator, case.activity.clone(), case.seed);
        let model = learned(&case).unwrap();
        let object = case.truth.moved_object().to_string();
        let recorded = case.truth.objects[&object];
        let grid = Grid::default().displacements();
        for &k in &positions {
            let d = grid[k];
            let (_, spec) = moved(&case, &object, recorded + d);
            let plan = match plan(&model, &spec, 1_000_000) {
                Ok(p) => p,
                Err(e) => {
                    println!(
                        "| {g} {a} {seed} | {k} ({:+.1}, {:+.1}) | refused: {e} |",
                        d.x, d.y
                    );
                    continue;
                }
            };
            let fk = Planned::from_plan(&plan);
            let pose_at = |k: usize| Pose {
                position: Vector3::new(
                    plan.position[0][k],
                    plan.position[1][k],
                    plan.position[2][k],
                ),
                orientation: nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    plan.position[3][k],
                    plan.position[4][k],
                    plan.position[5][k],
                    plan.position[6][k],
                )),
            };
            for (i, sub) in model.subtasks.iter().enumerate() {
                let truth = &case.truth.profiles[i];
                let r = |p: Vec<f64>| dmp_planner::activities::shape::correlation(&p, truth);
                let a0 = plan.subtask_starts[i];
                let b0 = plan.subtask_end(i);
                let span = &plan.times[a0..=b0];
                let cart = sub.cartesian.as_ref().unwrap();
                let (s, e) = (pose_at(a0), pose_at(b0));
                let mut roll = cart
                    .rollout_with(&CartesianSpec {
                        start: Some(s),
                        goal: Some(e),
                        duration: Some(span[span.len() - 1] - span[0]),
                        dt: Some(plan.dt),
                        scaling: GoalScaling::Similarity,
                    })
                    .unwrap();
                let xyz = |roll: &dmp_planner::dmp::CartesianRollout| {
                    let p: Vec<Vector3<f64>> = roll.poses.iter().map(|p| p.position).collect();
                    r(judge::movement_profile(&roll.times, &p))
                };
                let raw = xyz(&roll);
                roll.settle(e);
                let held = xyz(&roll);
                let own = cart
                    .rollout_with(&CartesianSpec {
                        scaling: GoalScaling::Similarity,
                        ..Default::default()
                    })
                    .unwrap();
                let cols: Vec<Vec<f64>> = (0..3)
                    .map(|j| own.poses.iter().map(|p| p.position[j]).collect())
                    .collect();
                let (ds, dg) = (cart.start().position, cart.goal().position);
                let sim = Similarity::within_scale_range(&Ends {
                    start: ds.as_slice(),
                    goal: dg.as_slice(),
                    new_start: s.position.as_slice(),
                    new_goal: e.position.as_slice(),
                    extent: extent(&cols),
                    up: Some(2),
                });
                let p: Vec<Vector3<f64>> = (a0..=b0).map(|k| pose_at(k).position).collect();
                let planned = r(judge::movement_profile(span, &p));
                let by_fk = r(judge::joints_profile(span, &fk.joints[a0..=b0]));
                println!(
                            "| {g} {a} {seed} | {k} ({:+.1}, {:+.1}) | {i} | {raw:.3} | {held:.3} | {planned:.3} | {by_fk:.3} | {:.2} | {} | {:.1} | {} |",
                            d.x,
                            d.y,
                            plan.time_scale.get(i).copied().unwrap_or(f64::NAN),
                            plan.joint_space_subtasks.contains(&i),
                            plan.path_bend_m.unwrap_or(0.0) * 1e3,
                            sim.map_or_else(
                                || {
                                    let (d0, d1) = (dg - ds, e.position - s.position);
                                    format!(
                                        "offset ({:.3} of {:.3} m; asked {:.3} m, cos {:+.2})",
                                        d0.norm(),
                                        extent(&cols),
                                        d1.norm(),
                                        d0.dot(&d1) / (d0.norm() * d1.norm())
                                    )
                                },
                                |(s, _)| {
                                    if s.scale() == s.asked_scale() {
                                        format!("{:.2}", s.scale())
                                    } else {
                                        format!(
                                            "{:.2} (asked {:.2}; the rest along its path)",
                                            s.scale(),
                                            s.asked_scale()
                                        )
                                    }
                                }
                            ),
                        );
            }
        }
    }
}

/// Where the averaged demonstration loses a subtask's shape, on the second generator: for each
/// subtask, the correlation with the truth (the mean of the trials' own profiles) of every
/// trial's own hand path, of every trial as the service cut and lined it up (forward kinematics
/// of its aligned joints), and of their mean (what the service learns: forward kinematics of
/// its joints, `mean`, and its hand path, `hand mean`), with each trial's true movement and the
/// span the service cut.
///
/// ```sh
/// DMP_TABLE_ACTIVITIES=eating,pouring DMP_TABLE_SEEDS=1,2 \
///   cargo test --test generalisation -- --ignored --nocapture averaging
/// ```
#[test]
#[ignore = "a diagnostic: run with --ignored --nocapture"]
fn averaging() {
    let activities = list("DMP_TABLE_ACTIVITIES", "eating");
    let seeds: Vec<u64> = numbers("DMP_TABLE_SEEDS", "1");
    for a in &activities {
        for &seed in &seeds {
            let d = kinesthetic::demonstration(a, seed, &kinesthetic::Config::default());
            let case = kinesthetic_case(a, seed, Boundaries::PerTrial);
            let demos = averaged_subtasks(&case);
            for (i, demo) in demos.iter().enumerate() {
                let truth = &case.truth.profiles[i];
                let r = |p: Vec<f64>| dmp_planner::activities::shape::correlation(&p, truth);
                let own: Vec<String> = d
                    .subtask_hands(i)
                    .iter()
                    .map(|(t, h)| format!("{:.2}", r(judge::movement_profile(t, h))))
                    .collect();
                let fk = |t: &dmp_planner::dmp::Trajectory| {
                    let h: Vec<Vector3<f64>> = (0..t.len())
                        .map(|k| {
                            let q: [f64; 7] = std::array::from_fn(|j| t.columns[j][k]);
                            dmp_planner::kinematics::forward(&q).translation.vector
                        })
                        .collect();
                    r(judge::movement_profile(&t.times, &h))
                };
                let lined: Vec<String> = demo
                    .joint_trials
                    .iter()
                    .map(|t| format!("{:.2}", fk(t)))
                    .collect();
                let movements: Vec<String> = d
                    .trials
                    .iter()
                    .zip(&demo.spans)
                    .map(|(t, s)| {
                        format!(
                            "{:.2}-{:.2} in {:.2}-{:.2}",
                            t.movements[i].0, t.movements[i].1, s[0], s[1]
                        )
                    })
                    .collect();
                let hand = demo.cartesian.as_ref().map_or(f64::NAN, |c| {
                    let h: Vec<Vector3<f64>> = (0..c.len())
                        .map(|k| Vector3::new(c.columns[0][k], c.columns[1][k], c.columns[2][k]))
                        .collect();
                    r(judge::movement_profile(&c.times, &h))
                });
                println!(
                    "{a} {seed} subtask {i}: own {own:?} lined up {lined:?} mean {:.3} hand mean {hand:.3}; movements {movements:?}",
                    fk(&demo.joint)
                );
            }
        }
    }
}
