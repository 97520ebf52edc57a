//! Speed of the core: fit, rollout, integration and kernel-count search of a 7-dimensional, 1000-sample
//! trajectory. Run with `cargo bench --bench dmp`; the README quotes the medians. "fit" learns
//! the weights (what other DMP libraries' fit does); "with-report" also reconstructs the
//! demonstration for NDE and MSI, as `learn` does.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use dmp_planner::dmp::superposition::UnitResponses;
use dmp_planner::dmp::transformation::{Boundary, EulerBatch, Forcing, TransformationSystem};
use dmp_planner::dmp::{
    fit_weights, learn, KernelCount, LayoutKind, LearnOptions, RegressionKind, RolloutSpec,
    Trajectory,
};

/// Seven smooth joint-like curves, 1000 samples over 2 s.
fn joints() -> Trajectory {
    let n = 1000;
    let times: Vec<f64> = (0..n).map(|k| 2.0 * k as f64 / (n - 1) as f64).collect();
    let columns = (0..7)
        .map(|d| {
            times
                .iter()
                .map(|t| {
                    let s = t / 2.0;
                    let mj = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
                    0.2 * d as f64
                        + (0.4 + 0.1 * d as f64) * mj
                        + 0.1 * (std::f64::consts::PI * (2.0 + d as f64 * 0.3) * s).sin()
                })
                .collect()
        })
        .collect();
    Trajectory::new((1..=7).map(|j| format!("j{j}")).collect(), times, columns).unwrap()
}

fn fit(c: &mut Criterion) {
    let demo = joints();
    let mut group = c.benchmark_group("fit_7x1000");
    for regression in [RegressionKind::Ls, RegressionKind::Lwr] {
        for layout in [LayoutKind::Equal, LayoutKind::Optimized] {
            for n in [30, 300] {
                let opts = LearnOptions {
                    layout,
                    regression,
                    kernels: KernelCount::Fixed(n),
                    ..Default::default()
                };
                group.bench_with_input(
                    BenchmarkId::new(format!("{layout}-{regression}"), n),
                    &opts,
                    |b, o| b.iter(|| fit_weights(black_box(&demo), o).unwrap()),
                );
                group.bench_with_input(
                    BenchmarkId::new(format!("{layout}-{regression}-with-report"), n),
                    &opts,
                    |b, o| b.iter(|| learn(black_box(&demo), o).unwrap()),
                );
            }
        }
    }
    group.finish();
}

fn rollout(c: &mut Criterion) {
    let demo = joints();
    let mut group = c.benchmark_group("rollout_7x1000");
    for n in [30, 300] {
        let p = learn(
            &demo,
            &LearnOptions {
                kernels: KernelCount::Fixed(n),
                ..Default::default()
            },
        )
        .unwrap()
        .primitive;
        let spec = RolloutSpec {
            goal: Some(p.goal().iter().map(|g| g + 0.1).collect()),
            ..Default::default()
        };
        // Warm: the primitive remembers the forcing profile of its grid (a bridge planning at a
        // fixed cycle); cold: a fresh copy computes it every time.
        group.bench_with_input(BenchmarkId::new("equal-ls-warm", n), &spec, |b, s| {
            b.iter(|| p.rollout(black_box(s)).unwrap())
        });
        group.bench_with_input(BenchmarkId::new("equal-ls-cold", n), &spec, |b, s| {
            b.iter(|| p.clone().rollout(black_box(s)).unwrap())
        });
    }
    group.finish();
}

/// The integration alone, 7 dimensions x 1000 steps (the rollout's inner loop): the blocked
/// integrator against the plain loop it replaces, in one run.
fn integrate(c: &mut Criterion) {
    let system = TransformationSystem::default();
    let samples = 1001;
    let bounds: Vec<Boundary> = (0..7)
        .map(|d| Boundary {
            start: 0.1 * d as f64,
            start_velocity: 0.0,
            goal: 1.0 - 0.1 * d as f64,
        })
        .collect();
    let profiles: Vec<Vec<f64>> = (0..7)
        .map(|d| {
            (0..samples)
                .map(|k| (0.01 * (k * (d + 1)) as f64).sin())
                .collect()
        })
        .collect();
    let amplitudes = vec![1.0; 7];
    let batch = EulerBatch {
        tau: 2.0,
        boundaries: &bounds,
        forcing: Forcing::new(&profiles, &amplitudes),
        h: 2.0 / (samples - 1) as f64,
        samples,
        stride: 7,
    };
    let mut group = c.benchmark_group("euler_7x1000_keep_every_7th");
    group.bench_function("blocked", |b| {
        b.iter(|| system.euler_many::<true>(black_box(&batch)))
    });
    group.bench_function("plain-loop", |b| {
        b.iter(|| system.euler_many_reference(black_box(&batch)))
    });
    group.finish();

    // 146 kept samples of 7 dimensions (a 100 Hz plan's subtask), integrated with m sub-steps
    // each, or summed from unit responses as a rollout does.
    let mut group = c.benchmark_group("euler_7x146_kept");
    for m in [1usize, 2, 4, 7] {
        let samples = 145 * m + 1;
        let profiles: Vec<Vec<f64>> = (0..7)
            .map(|d| {
                (0..samples)
                    .map(|k| (0.01 * (k * (d + 1)) as f64 / m as f64).sin())
                    .collect()
            })
            .collect();
        let batch = EulerBatch {
            forcing: Forcing::new(&profiles, &amplitudes),
            h: 2.0 / (samples - 1) as f64,
            samples,
            stride: m,
            ..batch
        };
        group.bench_with_input(BenchmarkId::new("integrated", m), &m, |b, _| {
            b.iter(|| system.euler_many::<true>(black_box(&batch)))
        });
        let responses = UnitResponses::integrate(&system, &profiles, samples, m);
        group.bench_with_input(BenchmarkId::new("superposed", m), &m, |b, _| {
            b.iter(|| {
                (0..7)
                    .map(|d| responses.states(d, black_box(bounds[d]), 1.0, 2.0))
                    .collect::<Vec<_>>()
            })
        });
    }
    group.finish();
}

fn search(c: &mut Criterion) {
    let demo = joints();
    let mut group = c.benchmark_group("kernel_search_7x1000");
    for (layout, regression) in [
        (LayoutKind::Equal, RegressionKind::Ls),
        (LayoutKind::Optimized, RegressionKind::Lwr),
    ] {
        let opts = LearnOptions {
            layout,
            regression,
            ..Default::default()
        };
        group.bench_function(format!("{layout}-{regression}"), |b| {
            b.iter(|| learn(black_box(&demo), &opts).unwrap())
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = fit, rollout, integrate, search
}
criterion_main!(benches);
