//! The live executor's compute per 1 kHz cycle on drinking learned from three synthetic
//! trials: criterion's figures for a cycle with no object update and for cycles with the glass
//! updated every 10 ms, then 10 000 cycles of each timed one by one, whose p50, p99 and max are
//! printed (the target is p99 under 50 us per cycle, and no cycle doing unbounded work).
//!
//! `cargo bench -p dmp-planning --bench live`

use criterion::{criterion_group, Criterion};
use dmp_core::activities::Scene;
use dmp_planning::live::{LiveExecutor, LiveSettings, Measurement, Step};
use dmp_planning::live_synthetic;
use nalgebra::Vector3;
use std::hint::black_box;
use std::time::Instant;

fn executor() -> (LiveExecutor, Vector3<f64>) {
    let scene = Scene::default();
    let program = live_synthetic("drinking", &scene, 3, 1).unwrap();
    let exec = LiveExecutor::new(
        program,
        LiveSettings::default(),
        scene.rest_joints,
        scene.objects.clone(),
    )
    .unwrap();
    (exec, scene.objects["glass"])
}

/// A robot following the setpoints exactly; the glass, if `updates`, reported every 10th cycle
/// (moving 2 cm during the reach, then still, with tracker noise).
struct Loop {
    fresh: LiveExecutor,
    exec: LiveExecutor,
    glass: Vector3<f64>,
    updates: bool,
    k: usize,
    joints: [f64; 7],
}

impl Loop {
    fn new(updates: bool) -> Self {
        let (exec, glass) = executor();
        Self {
            joints: exec.joints(),
            fresh: exec.clone(),
            exec,
            glass,
            updates,
            k: 0,
        }
    }

    /// One cycle: the update (every 10th), the step; a finished or stopped activity starts
    /// again (outside the cycle's work: it is not timed by `cycle_timed`).
    fn cycle(&mut self) {
        if self.updates && self.k % 10 == 0 {
            let t = self.k as f64 * 0.001;
            // 2 cm over the first 1.5 s, then still, with +-0.3 mm of tracker noise.
            let drift = 0.02 * (t / 1.5).min(1.0);
            let noise = 0.0003 * ((self.k as f64 * 0.7).sin());
            let at = self.glass + Vector3::new(noise, drift + noise, 0.0);
            let _ = self.exec.update_object("glass", at);
        }
        let step = self.exec.step(&Measurement {
            joints: self.joints,
            force: Vector3::zeros(),
        });
        self.k += 1;
        match step {
            Step::Setpoint(s) => self.joints = black_box(s).joints,
            Step::Finished | Step::Stopped(_) => self.restart(step),
        }
    }

    fn restart(&mut self, why: Step) {
        if let Step::Stopped(r) = why {
            panic!("the benchmarked movement stopped: {r}");
        }
        self.exec = self.fresh.clone();
        self.joints = self.exec.joints();
        self.k = 0;
    }
}

fn cycles(c: &mut Criterion) {
    let mut group = c.benchmark_group("live_cycle_1khz");
    for updates in [false, true] {
        let mut l = Loop::new(updates);
        let name = if updates {
            "glass_every_10ms"
        } else {
            "no_updates"
        };
        group.bench_function(name, |b| b.iter(|| l.cycle()));
    }
    group.finish();
}

/// 10 000 cycles timed one by one (the restarts excluded), the same deterministic sequence run
/// [`REPEATS`] times and each cycle's fastest kept, whose p50, p99 and max are printed: on a
/// shared machine a cycle preempted by another process reads as milliseconds in one run, but
/// a cycle whose own work is long is long in every run. The cycles that start a subtask or
/// take an object update are reported apart.
fn percentiles() {
    for updates in [false, true] {
        let mut best = vec![f64::INFINITY; 10_000];
        let mut special = vec![false; 10_000];
        for _ in 0..REPEATS {
            let mut l = Loop::new(updates);
            let mut n = 0;
            while n < best.len() {
                let before_k = l.k;
                let before_subtask = l.exec.subtask();
                let update = l.updates && l.k % 10 == 0;
                let started = Instant::now();
                l.cycle();
                let took = started.elapsed().as_secs_f64() * 1e6;
                if l.k > before_k {
                    best[n] = best[n].min(took);
                    special[n] = update || l.exec.subtask() != before_subtask;
                    n += 1;
                }
            }
        }
        let mut apart: Vec<f64> = best
            .iter()
            .zip(&special)
            .filter(|(_, s)| **s)
            .map(|(t, _)| *t)
            .collect();
        apart.sort_by(f64::total_cmp);
        let mut times = best;
        times.sort_by(f64::total_cmp);
        let at = |times: &[f64], p: f64| times[((times.len() - 1) as f64 * p).round() as usize];
        println!(
            "live cycle, {}: 10000 cycles, fastest of {REPEATS} runs each: p50 {:.1} us, p99 {:.1} us, max {:.1} us; the {} cycles that start a subtask or take an update: p50 {:.1} us, max {:.1} us",
            if updates {
                "glass updated every 10 ms"
            } else {
                "no updates"
            },
            at(&times, 0.5),
            at(&times, 0.99),
            times[times.len() - 1],
            apart.len(),
            at(&apart, 0.5),
            apart[apart.len() - 1],
        );
    }
}

/// Runs of the timed sequence (see [`percentiles`]).
const REPEATS: usize = 5;

criterion_group!(benches, cycles);

fn main() {
    percentiles();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
