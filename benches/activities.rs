//! A full drinking plan with inverse kinematics: the glass moved, the patient's learned
//! drinking (5 generated trials at 1 kHz) planned in joint space (IK of the moved goals, the
//! limit and velocity checks) and in Cartesian space turned into joint setpoints (IK of every
//! sample at 100 Hz), both at the slowest pace either space needs to stay within the velocity
//! limits at that position. `cargo bench --bench activities`; the README quotes the medians.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dmp_planner::activities::{builtin, generate_demonstration, Grid, Scene, SyntheticConfig};
use dmp_planner::service::learning::{
    compile, learn, plan, plan_at_feasible_pace, ActivityContext, Compiled, PlanSpec,
};
use dmp_planner::storage::{RawTrial, Space};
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

fn spec(space: Space, glass: [f64; 3], duration: Option<f64>) -> PlanSpec {
    PlanSpec {
        space: Some(space),
        objects: Some(BTreeMap::from([("glass".to_string(), glass.to_vec())])),
        joint_setpoints: space == Space::Cartesian,
        duration,
        ..Default::default()
    }
}

fn full_plan(c: &mut Criterion) {
    let (model, scene) = drinking();
    let g = scene.objects["glass"];
    // The first grid position that both spaces plan (a refusal would time the refusal), at
    // the duration the slower of the two needs.
    let (glass, duration) = Grid::default()
        .displacements()
        .into_iter()
        .map(|d| [g.x + d.x, g.y + d.y, g.z + d.z])
        .find_map(|p| {
            let mut duration = None::<f64>;
            for s in [Space::Joint, Space::Cartesian] {
                let (plan, _) = plan_at_feasible_pace(&model, &spec(s, p, None), 1_000_000).ok()?;
                let t = plan.times[plan.times.len() - 1];
                duration = Some(duration.map_or(t, |d| d.max(t)));
            }
            Some((p, duration))
        })
        .expect("a grid position both spaces plan");
    eprintln!("glass at {glass:?}, plans lasting {duration:?} s");
    let mut group = c.benchmark_group("drinking_plan_moved_glass");
    for (name, space) in [
        ("joint_ik_goals", Space::Joint),
        ("cartesian_ik_setpoints", Space::Cartesian),
    ] {
        let s = spec(space, glass, duration);
        group.bench_function(name, |b| {
            b.iter(|| plan(black_box(&model), black_box(&s), 1_000_000).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, full_plan);
criterion_main!(benches);
