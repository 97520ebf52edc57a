//! Trials of one activity whose timing differs: each is cut where it really rested, by its
//! own boundaries or automatically, and every learned target is the mean of where each trial
//! ended its subtask. One shared list of boundaries (the first form of the contract) is
//! measured beside them, to show what per-trial cutting fixes.
//!
//! The segmentation's constants were chosen on the service's own generator
//! (`crates/dmp-core/src/activities/synthetic/`, the first test); the second test holds the same claims on the
//! independent generator of `tests/support/kinesthetic/` (LASA-bent paths, skewed and
//! two-peaked speed profiles, pauses of 0.2-0.9 s, tremor), which they were not tuned on.

#[path = "support/kinesthetic/mod.rs"]
mod kinesthetic;

use dmp_planner::activities::{
    builtin, generate_demonstration, ActivityBinding, Scene, SyntheticConfig, SyntheticTrial,
};
use dmp_planner::cli::adl::upload_json;
use dmp_planner::kinematics::forward;
use dmp_planner::service::activities::positions;
use dmp_planner::service::learning::{learn, ActivityContext};
use dmp_planner::service::upload::from_json;
use dmp_planner::storage::LearnedModel;
use nalgebra::Vector3;
use serde_json::{json, Value};

/// Trials whose subtasks and pauses vary by up to 25 % from trial to trial: the boundaries of
/// five trials spread over 0.3-0.9 s.
fn uneven() -> SyntheticConfig {
    SyntheticConfig {
        duration_jitter: 0.25,
        ..SyntheticConfig::default()
    }
}

fn trials(activity: &str, seed: u64) -> Vec<SyntheticTrial> {
    generate_demonstration(
        &builtin(activity).unwrap(),
        &Scene::default(),
        5,
        seed,
        &uneven(),
    )
    .unwrap()
}

/// Where each trial really ended each subtask (its hand at the generator's boundary, in the
/// middle of the rest, and at its last sample), averaged over the trials.
fn true_ends(trials: &[SyntheticTrial]) -> Vec<Vector3<f64>> {
    let n = trials[0].boundaries.len() + 1;
    (0..n)
        .map(|s| {
            trials
                .iter()
                .map(|t| {
                    let k = match t.boundaries.get(s) {
                        Some(b) => t.times.partition_point(|x| x < b),
                        None => t.times.len() - 1,
                    };
                    forward(&t.joints[k]).translation.vector
                })
                .sum::<Vector3<f64>>()
                / trials.len() as f64
        })
        .collect()
}

fn learned(activity: &str, body: &Value) -> LearnedModel {
    let upload = from_json(body.to_string().as_bytes()).unwrap();
    let context = ActivityContext {
        template: builtin(activity).unwrap(),
        objects: positions(upload.objects.as_ref().unwrap()).unwrap(),
    };
    learn(
        &upload.trials,
        upload.boundaries.as_ref(),
        &upload.options,
        Some(&context),
    )
    .unwrap()
}

/// The largest distance of a learned target from where the trials ended that subtask, m.
fn worst_target_error(model: &LearnedModel, truth: &[Vector3<f64>]) -> f64 {
    let binding: ActivityBinding = serde_json::from_value(model.activity.clone().unwrap()).unwrap();
    binding
        .subtasks
        .iter()
        .zip(truth)
        .map(|(s, t)| (s.goal_pose.to_isometry().translation.vector - t).norm())
        .fold(0.0, f64::max)
}

fn mean_duration(trials: &[SyntheticTrial]) -> f64 {
    trials
        .iter()
        .map(|t| t.times[t.times.len() - 1])
        .sum::<f64>()
        / trials.len() as f64
}

#[test]
fn every_target_is_where_the_trials_ended_it_with_per_trial_or_automatic_cuts() {
    for activity in ["drinking", "eating", "pouring"] {
        let trials = trials(activity, 11);
        let truth = true_ends(&trials);
        let base = upload_json(&trials);
        let per_trial: Vec<Vec<f64>> = trials.iter().map(|t| t.boundaries.clone()).collect();
        let count = per_trial[0].len();
        let shared: Vec<f64> = (0..count)
            .map(|k| per_trial.iter().map(|b| b[k]).sum::<f64>() / per_trial.len() as f64)
            .collect();
        let spread = (0..count)
            .map(|k| {
                let (lo, hi) = per_trial.iter().fold((f64::MAX, f64::MIN), |(lo, hi), b| {
                    (lo.min(b[k]), hi.max(b[k]))
                });
                hi - lo
            })
            .fold(0.0, f64::max);

        let with = |b: Value| {
            let mut body = base.clone();
            body["boundaries"] = b;
            learned(activity, &body)
        };
        let given = with(json!(per_trial));
        let one_list = with(json!(shared));
        let automatic = learned(activity, &base);
        let e_given = worst_target_error(&given, &truth);
        let e_auto = worst_target_error(&automatic, &truth);
        let e_shared = worst_target_error(&one_list, &truth);
        let last = |m: &LearnedModel| m.subtasks.last().unwrap().t_end;
        println!(
            "{activity}: boundaries spread up to {spread:.2} s; worst target error {:.2} mm per trial, {:.2} mm automatic, {:.2} mm one list; duration {:.2} s per trial, {:.2} s automatic, trials {:.2} s",
            e_given * 1e3,
            e_auto * 1e3,
            e_shared * 1e3,
            last(&given),
            last(&automatic),
            mean_duration(&trials)
        );
        assert!(spread > 0.14, "{activity}: the trials' timing must differ");
        assert!(e_given < 1e-3, "{activity}: {e_given}");
        assert!(e_auto < 1e-3, "{activity}: {e_auto}");
        // No slow end or rest lost: the automatic subtasks last as long as the trials.
        assert!(
            (last(&automatic) - mean_duration(&trials)).abs() < 0.02 * mean_duration(&trials),
            "{activity}"
        );
        // One list for trials that differ lands targets where no trial ended.
        assert!(e_shared > 3.0 * e_given.max(1e-4), "{activity}: {e_shared}");
    }
}

/// Where each trial of the second generator ended each subtask (its hand at the subtask's end
/// as the generator placed it), averaged over the trials.
fn kinesthetic_ends(d: &kinesthetic::Demonstration) -> Vec<Vector3<f64>> {
    (0..d.activity.subtasks.len())
        .map(|s| {
            d.trials
                .iter()
                .map(|t| t.ends[s].translation.vector)
                .sum::<Vector3<f64>>()
                / d.trials.len() as f64
        })
        .collect()
}

/// Seeds 1-5 of the second generator for `activity`: every target where the trials ended it,
/// with per-trial and automatic cuts, and automatic subtasks covering at least 85 % of the
/// trials (only the holds before the first movement and after the last, 0.2-0.6 s each of
/// 5-9 s, are trimmed, to 0.05 and 0.5 s). One test per activity, so they run side by side.
fn second_generator_targets(activity: &str) {
    use kinesthetic::{demonstration, Boundaries, Config};
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    let mut shortest = f64::INFINITY;
    for seed in 1..=5 {
        let d = demonstration(activity, seed, &Config::default());
        let truth = kinesthetic_ends(&d);
        let error = |b: Boundaries| worst_target_error(&learned(activity, &d.upload(b)), &truth);
        let (e_given, e_mean) = (error(Boundaries::PerTrial), error(Boundaries::Mean));
        let automatic = learned(activity, &d.upload(Boundaries::None));
        let e_auto = worst_target_error(&automatic, &truth);
        let mean_duration = d
            .trials
            .iter()
            .map(|t| t.times[t.times.len() - 1])
            .sum::<f64>()
            / d.trials.len() as f64;
        let duration = automatic.subtasks.last().unwrap().t_end - automatic.subtasks[0].t_start;
        println!(
            "{activity} seed {seed}: worst target error {:.2} mm per trial, {:.2} mm automatic, {:.2} mm one mean list; automatic subtasks {duration:.2} s of the trials' {mean_duration:.2} s",
            e_given * 1e3,
            e_auto * 1e3,
            e_mean * 1e3
        );
        worst = (
            worst.0.max(e_given),
            worst.1.max(e_auto),
            worst.2.max(e_mean),
        );
        shortest = shortest.min(duration / mean_duration);
        assert!(e_given < 2e-3, "{activity} seed {seed}: {e_given}");
        assert!(e_auto < 2e-3, "{activity} seed {seed}: {e_auto}");
    }
    println!(
        "{activity}, worst over 5 demonstrations: {:.2} mm per trial, {:.2} mm automatic, {:.2} mm one mean list; automatic subtasks cover at least {:.0} % of the trials",
        worst.0 * 1e3,
        worst.1 * 1e3,
        worst.2 * 1e3,
        shortest * 100.0
    );
    assert!(shortest > 0.85, "{activity}: {shortest}");
}

#[test]
fn on_the_second_generator_every_drinking_target_is_where_the_trials_ended_it() {
    second_generator_targets("drinking");
}

#[test]
fn on_the_second_generator_every_eating_target_is_where_the_trials_ended_it() {
    second_generator_targets("eating");
}

#[test]
fn on_the_second_generator_every_pouring_target_is_where_the_trials_ended_it() {
    second_generator_targets("pouring");
}
