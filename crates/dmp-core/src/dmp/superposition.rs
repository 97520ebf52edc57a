//! A semi-implicit Euler rollout as a weighted sum of unit responses.
//!
//! One step of the scheme ([`TransformationSystem::euler`]) is linear in the state `(y, z)` and
//! in the drive `alpha_y beta_y g + a f_k`. So the state after `k` steps is
//!
//! `y0 Y_start(k) + z0 Y_velocity(k) + g Y_goal(k) + a Y_forcing(k)`
//!
//! where each `Y` is the scheme run from one unit input with the others zero (and the same for
//! `z`; the acceleration is then computed from the summed state and the drive, as the scheme
//! does). The first three
//! are the same for every dimension (they are the spring-damper's own responses); the last
//! depends only on the dimension's forcing profile. Integrated in normalised time (`tau = 1`,
//! step `1 / steps`) they do not depend on the duration either: the velocity is divided by `tau`
//! and the acceleration by `tau^2` at the end, and `z0 = tau y0'`.
//!
//! **Choice: every Euler rollout is such a sum.** On a given grid the responses are integrated
//! once (the forcing responses remembered by the primitive, see [`super::primitive::Primitive`],
//! the spring's shared by all primitives, see [`spring_responses`]); each rollout for
//! a new start, goal, start velocity, amplitude or duration is then a few multiply-adds per kept
//! sample, with no step waiting on the one before. A robot bridge planning at its fixed cycle
//! pays the integration once instead of on every plan. Measured on 146 kept samples of 7
//! dimensions (`cargo bench --bench dmp -- euler_7x146`): integrating with 1, 2, 4 and 7
//! sub-steps per sample took 3.4, 4.0, 5.7 and 8.4 us, the sum 2.0-2.3 us at every sub-step
//! count. The price is the first rollout on a grid, which integrates the responses and sums
//! them, and memory: the sum reads stored responses, so a service planning for many patients
//! in turn, whose responses are not in cache, gains less. The sum rounds differently from stepping
//! the state itself, by a few units of the last place of the movement's size (tests bound it);
//! it is used on the first rollout of a grid too, so a plan does not depend on what was
//! remembered.

use super::transformation::{Boundary, EulerBatch, Forcing, States, TransformationSystem};
use std::sync::{Arc, Mutex};

/// The unit responses of a primitive's dimensions on one uniform grid of normalised time,
/// keeping every `stride`-th of `samples` states.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitResponses {
    pub samples: usize,
    pub stride: usize,
    /// The gains the responses were integrated with (the acceleration needs them too).
    system: TransformationSystem,
    spring: Arc<SpringResponses>,
    /// Each dimension's forcing profile at amplitude 1, from rest at 0 towards 0.
    forcing: Vec<Response>,
    /// Each dimension's forcing profile at the kept samples.
    forcing_kept: Vec<Vec<f64>>,
}

/// One unit response at the kept samples: `y` and `z` (velocity in normalised time). The
/// acceleration is not summed: it follows from the summed state and the drive, as the scheme
/// itself computes it.
#[derive(Debug, Clone, PartialEq)]
struct Response {
    position: Vec<f64>,
    velocity: Vec<f64>,
}

impl From<States> for Response {
    fn from(s: States) -> Self {
        Response {
            position: s.position,
            velocity: s.velocity,
        }
    }
}

/// The spring-damper's own responses on a grid: they depend on the gains and the grid alone,
/// so every primitive planned on that grid shares them (see [`spring_responses`]).
#[derive(Debug, Clone, PartialEq)]
struct SpringResponses {
    /// From `y0 = 1`, no forcing, goal 0.
    start: Response,
    /// From `z0 = 1`.
    velocity: Response,
    /// Towards goal 1.
    goal: Response,
}

/// Grids whose spring responses are kept for the whole process; more are integrated again.
const SHARED_GRIDS: usize = 16;

/// The spring responses of `system` on the grid, from a small process-wide table: a robot or a
/// service plans many primitives on few grids (the same cycle and similar durations), and a
/// primitive seen for the first time then integrates only its own forcing responses. The
/// table's content is a pure function of its key, so what it holds never changes a result.
fn spring_responses(
    system: &TransformationSystem,
    samples: usize,
    stride: usize,
) -> Arc<SpringResponses> {
    type Key = (u64, u64, usize, usize);
    static TABLE: Mutex<Vec<(Key, Arc<SpringResponses>)>> = Mutex::new(Vec::new());
    let key = (
        system.alpha_y.to_bits(),
        system.beta_y.to_bits(),
        samples,
        stride,
    );
    let lock = || TABLE.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, hit)) = lock().iter().find(|(k, _)| *k == key) {
        return hit.clone();
    }
    let unit = |start, start_velocity, goal| Boundary {
        start,
        start_velocity,
        goal,
    };
    let quiet = vec![vec![0.0; samples]; 3];
    let [start, velocity, goal]: [Response; 3] = normalised(
        system,
        &[
            unit(1.0, 0.0, 0.0),
            unit(0.0, 1.0, 0.0),
            unit(0.0, 0.0, 1.0),
        ],
        &Forcing::new(&quiet, &[0.0; 3]),
        samples,
        stride,
    )
    .try_into()
    .expect("three responses");
    let made = Arc::new(SpringResponses {
        start,
        velocity,
        goal,
    });
    let mut table = lock();
    if table.len() >= SHARED_GRIDS {
        table.remove(0);
    }
    table.push((key, made.clone()));
    made
}

/// The scheme run from `bounds` with `forcing` in normalised time (`tau = 1`, step
/// `1 / (samples - 1)`), every `stride`-th state kept.
fn normalised(
    system: &TransformationSystem,
    bounds: &[Boundary],
    forcing: &Forcing,
    samples: usize,
    stride: usize,
) -> Vec<Response> {
    system
        .euler_many::<false>(&EulerBatch {
            tau: 1.0,
            boundaries: bounds,
            forcing: *forcing,
            h: 1.0 / (samples.max(2) - 1) as f64,
            samples,
            stride,
        })
        .into_iter()
        .map(Response::from)
        .collect()
}

impl UnitResponses {
    /// Integrates the responses of `system` to the forcing `profiles` (each `samples` long).
    pub fn integrate(
        system: &TransformationSystem,
        profiles: &[Vec<f64>],
        samples: usize,
        stride: usize,
    ) -> Self {
        let rest = Boundary {
            start: 0.0,
            start_velocity: 0.0,
            goal: 0.0,
        };
        let forcing = normalised(
            system,
            &vec![rest; profiles.len()],
            &Forcing::new(profiles, &vec![1.0; profiles.len()]),
            samples,
            stride,
        );
        Self {
            samples,
            stride,
            system: *system,
            spring: spring_responses(system, samples, stride),
            forcing,
            forcing_kept: profiles
                .iter()
                .map(|p| {
                    p[..samples]
                        .iter()
                        .step_by(stride.max(1))
                        .copied()
                        .collect()
                })
                .collect(),
        }
    }

    /// Dimension `d`'s states from boundary `b` with forcing amplitude `amplitude` over a
    /// duration `tau` (seconds).
    pub fn states(&self, d: usize, b: Boundary, amplitude: f64, tau: f64) -> States {
        let z0 = tau * b.start_velocity;
        let (inv_tau, inv_tau2) = (1.0 / tau, 1.0 / (tau * tau));
        let f = &self.forcing[d];
        let spring = &*self.spring;
        // `y0 s + z0 v + (g g_k + a f_k)` over the kept samples, as one zipped pass over the
        // four inputs (no indexing, so it vectorises).
        let sum = |s: &[f64], v: &[f64], g: &[f64], f: &[f64]| -> Vec<f64> {
            s.iter()
                .zip(v)
                .zip(g)
                .zip(f)
                .map(|(((s, v), g), f)| b.start * s + z0 * v + (b.goal * g + amplitude * f))
                .collect()
        };
        let position = sum(
            &spring.start.position,
            &spring.velocity.position,
            &spring.goal.position,
            &f.position,
        );
        let mut velocity = sum(
            &spring.start.velocity,
            &spring.velocity.velocity,
            &spring.goal.velocity,
            &f.velocity,
        );
        // The scheme's own acceleration of the summed state: `tau z' = drive - a b y - a z`.
        let (alpha, alpha_beta) = (
            self.system.alpha_y,
            self.system.alpha_y * self.system.beta_y,
        );
        let pull = alpha_beta * b.goal;
        let acceleration = self.forcing_kept[d]
            .iter()
            .zip(&position)
            .zip(&velocity)
            .map(|((kept, y), z)| {
                let drive = pull + amplitude * kept;
                (drive - alpha_beta * y - alpha * z) * inv_tau2
            })
            .collect();
        for v in &mut velocity {
            *v *= inv_tau;
        }
        States {
            position,
            velocity,
            acceleration,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sum_of_responses_is_the_integrated_rollout() {
        let system = TransformationSystem::default();
        let (samples, stride) = (1016, 7);
        let profiles: Vec<Vec<f64>> = (0..4)
            .map(|d| {
                (0..samples)
                    .map(|k| 300.0 * (0.004 * (k * (d + 2)) as f64).sin())
                    .collect()
            })
            .collect();
        let responses = UnitResponses::integrate(&system, &profiles, samples, stride);
        let bounds: Vec<Boundary> = (0..4)
            .map(|d| Boundary {
                start: 0.3 - 0.2 * d as f64,
                start_velocity: 0.1 * d as f64 - 0.15,
                goal: 1.2 + 0.5 * d as f64,
            })
            .collect();
        let amplitudes = [0.7, -1.3, 2.0, 0.01];
        for tau in [0.4, 1.0, 3.7] {
            let direct = system.euler_many::<true>(&EulerBatch {
                tau,
                boundaries: &bounds,
                forcing: Forcing::new(&profiles, &amplitudes),
                h: tau / (samples - 1) as f64,
                samples,
                stride,
            });
            for d in 0..4 {
                let sum = responses.states(d, bounds[d], amplitudes[d], tau);
                let close = |a: &[f64], b: &[f64], scale: f64, what: &str| {
                    assert_eq!(a.len(), b.len());
                    let worst = a
                        .iter()
                        .zip(b)
                        .map(|(x, y)| (x - y).abs())
                        .fold(0.0, f64::max);
                    assert!(
                        worst <= 1e-12 * scale,
                        "{what} of dimension {d}, tau {tau}: off by {worst:e}"
                    );
                };
                let peak = |v: &[f64]| v.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
                let e = &direct[d];
                close(&sum.position, &e.position, peak(&e.position), "position");
                close(&sum.velocity, &e.velocity, peak(&e.velocity), "velocity");
                close(
                    &sum.acceleration,
                    &e.acceleration,
                    peak(&e.acceleration),
                    "acceleration",
                );
            }
        }
    }
}
