//! A full drinking plan for a moved glass with the plan endpoint's default request (only the
//! objects, what the robot bridge sends): the patient's learned drinking (5 generated trials at
//! 1 kHz) planned in Cartesian space, the grasp searched where the demonstrated one cannot
//! reach the glass, joint setpoints by inverse kinematics of every sample at 100 Hz, checked
//! against every limit and slowed subtask by subtask where it is too fast.
//! `cargo bench --bench activities`; the README quotes the medians.
//!
//! Three plans, so that every step is timed: `grid_position`, the glass at the first position
//! of the generalisation grid that plans, as the bridge asks (only the objects);
//! `too_fast_slowed`, the same asked to last 60 % of the demonstration, which the robot's limits
//! do not allow, so that it is slowed; `other_grasp`, the glass at the position nearest where
//! it was recorded, of a 7 x 7 grid 0.1 m apart (the generalisation grid and a ring beyond it),
//! whose plan needs a grasp other than the demonstrated one. A plan refused is not timed (it
//! says so). Each is timed by the wall clock and by the thread's CPU time (`*_cpu`): on a
//! machine shared with other work the wall clock counts the time the planner waited for a core.
//! A model remembers the rollouts of the last time grids it planned on, so these are the times
//! of a request the model has planned before; `grid_position_first_cpu` and `too_fast_slowed_first_cpu` time the first plan of
//! a model just rebuilt; `grid_cycled_cpu` and `too_fast_slowed_cycled_cpu` plan every grid
//! position in turn with one model kept warm, as the service's model cache keeps it.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dmp_planner::activities::{
    builtin, generate_demonstration, GraspChange, Grid, Scene, SyntheticConfig,
};
use dmp_planner::service::learning::{compile, learn, plan, ActivityContext, Compiled, PlanSpec};
use dmp_planner::storage::{LearnedModel, RawTrial};
use std::collections::BTreeMap;
use std::time::Duration;

/// CPU time of the calling thread.
fn thread_cpu_time() -> Duration {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid timespec for the call to write into.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    Duration::new(t.tv_sec as u64, t.tv_nsec as u32)
}

fn drinking() -> (LearnedModel, Scene) {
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
    (model, scene)
}

fn spec(glass: [f64; 3]) -> PlanSpec {
    PlanSpec {
        objects: Some(BTreeMap::from([("glass".to_string(), glass.to_vec())])),
        ..Default::default()
    }
}

fn full_plan(c: &mut Criterion) {
    let (learned, scene) = drinking();
    let model: Compiled = compile(&learned).unwrap();
    let g = scene.objects["glass"];
    let at = |d: nalgebra::Vector3<f64>| [g.x + d.x, g.y + d.y, g.z + d.z];
    let positions: Vec<[f64; 3]> = Grid::default()
        .displacements()
        .into_iter()
        .map(at)
        .collect();
    // The first position of the generalisation grid that plans.
    let first = *positions
        .iter()
        .find(|p| plan(&model, &spec(**p), 1_000_000).is_ok())
        .expect("a grid position that plans");
    // The position nearest the recorded one, of a 7 x 7 grid, that needs another grasp.
    let mut wider = Grid {
        size: 7,
        spacing_m: 0.1,
    }
    .displacements();
    wider.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    let regrasped = wider.into_iter().map(at).find(|p| {
        plan(&model, &spec(*p), 1_000_000).is_ok_and(|plan| {
            plan.activity.as_ref().is_some_and(|a| {
                a.subtasks
                    .iter()
                    .any(|s| s.grasp.is_some_and(|g| g != GraspChange::NONE))
            })
        })
    });
    let demonstrated = plan(&model, &spec(first), 1_000_000).unwrap().duration();
    let fast = PlanSpec {
        duration: Some(0.6 * demonstrated),
        ..spec(first)
    };
    let mut cases = vec![("grid_position", spec(first)), ("too_fast_slowed", fast)];
    if let Some(p) = regrasped {
        cases.push(("other_grasp", spec(p)));
    }
    let mut group = c.benchmark_group("drinking_plan_moved_glass");
    group.sample_size(20);
    for (name, s) in &cases {
        let p = match plan(&model, s, 1_000_000) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("{name}: refused, not timed: {e}");
                continue;
            }
        };
        let grasps: Vec<String> = p
            .activity
            .as_ref()
            .unwrap()
            .subtasks
            .iter()
            .filter_map(|s| s.grasp)
            .map(|g| format!("turn {:.0} tilt {:.0}", g.turn_deg, g.tilt_deg))
            .collect();
        eprintln!(
            "{name}: glass at {:?}, grasps {grasps:?}, time scales {:?}, plan of {:.2} s, {} samples",
            s.objects.as_ref().unwrap()["glass"],
            p.time_scale,
            p.duration(),
            p.times.len()
        );
        group.bench_function(*name, |b| {
            b.iter(|| plan(black_box(&model), black_box(s), 1_000_000).unwrap())
        });
        group.bench_function(format!("{name}_cpu"), |b| {
            b.iter_custom(|iters| {
                let start = thread_cpu_time();
                for _ in 0..iters {
                    black_box(plan(black_box(&model), black_box(s), 1_000_000).unwrap());
                }
                thread_cpu_time() - start
            })
        });
    }
    // The first plan with a model just rebuilt from storage: nothing of its rollouts
    // remembered (the figures above are of a model that has planned the same request before,
    // as the service's model cache keeps it), the time grids integrated afresh; for the slowed
    // plan, at every timing the slowing tries.
    for (name, s) in cases.iter().take(2) {
        group.bench_function(format!("{name}_first_cpu"), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let fresh = compile(&learned).unwrap();
                    let start = thread_cpu_time();
                    black_box(plan(black_box(&fresh), black_box(s), 1_000_000).unwrap());
                    total += thread_cpu_time() - start;
                }
                total
            })
        });
    }
    // A service's model cache keeps the model between requests, and a bridge asks for the
    // glass wherever it stands now: every position of the generalisation grid that plans, in
    // turn, at the demonstrated pace and at 60 % of it (slowed), the model kept warm between
    // them as the cache keeps it. A position's first plan integrates what its goals and
    // timings need that the last positions' did not leave behind.
    for (name, pace) in [("grid_cycled", None), ("too_fast_slowed_cycled", Some(0.6))] {
        let specs: Vec<PlanSpec> = positions
            .iter()
            .map(|p| PlanSpec {
                duration: pace.map(|k| k * demonstrated),
                ..spec(*p)
            })
            .filter(|s| plan(&model, s, 1_000_000).is_ok())
            .collect();
        eprintln!(
            "{name}: {} of {} grid positions plan",
            specs.len(),
            positions.len()
        );
        let warm = compile(&learned).unwrap();
        let mut next = 0;
        group.bench_function(format!("{name}_cpu"), |b| {
            b.iter_custom(|iters| {
                let start = thread_cpu_time();
                for _ in 0..iters {
                    let s = &specs[next % specs.len()];
                    next += 1;
                    black_box(plan(black_box(&warm), black_box(s), 1_000_000).unwrap());
                }
                thread_cpu_time() - start
            })
        });
    }
    group.finish();
}

criterion_group!(benches, full_plan);
criterion_main!(benches);
