//! A full drinking plan for a moved glass with the plan endpoint's default request (only the
//! objects, what the robot bridge sends): the patient's learned drinking (5 generated trials at
//! 1 kHz) planned in Cartesian space, the grasp searched where the demonstrated one cannot
//! reach the glass, joint setpoints by inverse kinematics of every sample at 100 Hz, checked
//! against every limit and slowed subtask by subtask where it is too fast.
//! `cargo bench --bench activities`; the README quotes the medians.
//!
//! The glass is put at the first position of the generalisation grid whose plan needs both a
//! grasp other than the demonstrated one and a slowed subtask (else the first that needs the
//! grasp search, else the first that plans), so that every step is timed.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dmp_planner::activities::{
    builtin, generate_demonstration, GraspChange, Grid, Scene, SyntheticConfig,
};
use dmp_planner::service::learning::{compile, learn, plan, ActivityContext, Compiled, PlanSpec};
use dmp_planner::storage::RawTrial;
use std::collections::BTreeMap;

fn drinking() -> (Compiled, Scene) {
    let scene = Scene::default();
    let activity = builtin("drinking").unwrap();
    let trials =
        generate_demonstration(&activity, &scene, 5, 1, &SyntheticConfig::default()).unwrap();
    let raw: Vec<RawTrial> = trials
        .iter()
        .map(|t| RawTrial {
            joint_names: (1..=7).map(|j| format!("j{j}")).collect(),
            times: t.times.clone(),
            joints: t.joints.clone(),
            pose: None,
        })
        .collect();
    let context = ActivityContext {
        template: activity,
        objects: scene.objects.clone(),
    };
    let model = learn(&raw, None, &Default::default(), Some(&context)).unwrap();
    (compile(&model).unwrap(), scene)
}

fn spec(glass: [f64; 3]) -> PlanSpec {
    PlanSpec {
        objects: Some(BTreeMap::from([("glass".to_string(), glass.to_vec())])),
        ..Default::default()
    }
}

fn full_plan(c: &mut Criterion) {
    let (model, scene) = drinking();
    let g = scene.objects["glass"];
    let planned: Vec<([f64; 3], bool, bool)> = Grid::default()
        .displacements()
        .into_iter()
        .map(|d| [g.x + d.x, g.y + d.y, g.z + d.z])
        .filter_map(|p| {
            let plan = plan(&model, &spec(p), 1_000_000).ok()?;
            let regrasped = plan
                .activity
                .as_ref()?
                .subtasks
                .iter()
                .any(|s| s.grasp.is_some_and(|g| g != GraspChange::NONE));
            let slowed = plan.time_scale.iter().any(|k| *k > 1.0);
            Some((p, regrasped, slowed))
        })
        .collect();
    let (glass, regrasped, slowed) = planned
        .iter()
        .find(|(_, r, s)| *r && *s)
        .or_else(|| planned.iter().find(|(_, r, _)| *r))
        .or_else(|| planned.first())
        .copied()
        .expect("a grid position that plans");
    let s = spec(glass);
    let p = plan(&model, &s, 1_000_000).unwrap();
    eprintln!(
        "glass at {glass:?}: grasp searched {regrasped}, slowed {slowed} (time scales {:?}), plan of {:.2} s, {} samples",
        p.time_scale,
        p.duration(),
        p.times.len()
    );
    let mut group = c.benchmark_group("drinking_plan_moved_glass");
    group.bench_function("default_request", |b| {
        b.iter(|| plan(black_box(&model), black_box(&s), 1_000_000).unwrap())
    });
    group.finish();
}

criterion_group!(benches, full_plan);
criterion_main!(benches);
