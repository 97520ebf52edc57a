//! Damped-least-squares inverse kinematics with null-space posture control.
//!
//! # Method
//!
//! Each iteration computes the pose error `e = [p* − p; rotvec(R* Rᵀ)]`
//! (metres and radians, base frame; see [`pose_error`]) and the joint step
//!
//! ```text
//! Δq = J⁺_λ e + N z,      N = I − J⁺ J (exact projector; see dls_step)
//! ```
//!
//! * `J⁺_λ = Σ σᵢ / (σᵢ² + λ²) vᵢ uᵢᵀ` is the damped pseudo-inverse with
//!
//!   ```text
//!   λ² = (1 − (σ_min / ε)²) · min(λ_max², |e|²)   if σ_min < ε, else 0
//!   ```
//!
//!   where `ε` is [`IkConfig::singular_value_threshold`] and `λ_max` is
//!   [`IkConfig::damping`]. The first factor is the classic adaptive damping
//!   (Maciejewski & Klein, Chiaverini): none in the well-conditioned part of
//!   the workspace, so convergence is Newton-fast there, growing smoothly as
//!   `σ_min → 0` so that steps stay bounded at the stretched-elbow (`q4 = 0`)
//!   and aligned-axis singularities. The second factor lets the damping fade
//!   with the error, as in Levenberg–Marquardt IK (Sugihara 2011): with a
//!   fixed `λ` the error along a near-singular direction shrinks only by
//!   `σ²/(σ² + λ²)` per iteration, so poses *near* (not at) a singularity
//!   would take thousands of iterations to reach 10 µm; capping `λ` by `|e|`
//!   restores fast final convergence while the step along a singular
//!   direction stays below `|e|/(2|e|) = 0.5` rad.
//! * `z = −∇H` with `H = ½ k_p |q − q_posture|² + ½ k_l Σ max(0, b − dᵢ)²`,
//!   where `dᵢ` is the distance of joint `i` to its (margin-reduced) limit and
//!   `b` is [`IkConfig::limit_activation_rad`]. Projected into the null space
//!   of the 7-DoF arm's task Jacobian this moves the single redundant degree
//!   of freedom (the "elbow angle") toward the demonstrated posture and away
//!   from the joint limits without disturbing the flange pose to first order.
//! * Hard limits are enforced by a clamping loop (Baerlocher & Boulic): a
//!   joint whose step would leave `[−limit + margin, limit − margin]` is
//!   moved exactly onto that bound, its column is removed from `J`, and the
//!   step of the remaining joints is recomputed so that they compensate. The
//!   returned solution is therefore always inside the margin-reduced limits.
//!
//! The iteration continues after the pose tolerance is met until the
//! null-space motion has settled (or the iteration budget is spent), so the
//! posture objective is actually optimised rather than left wherever the
//! task first converged. If the pose tolerance is never met the solver fails
//! with [`IkError::Unreachable`]; it never returns an approximate pose.
//! Before giving up, an attempt that stalls (no 1 % improvement for 30
//! iterations) is retried from up to [`IkConfig::restarts`] deterministic
//! perturbations of the seed, which gets the solver past saddle points
//! such as the stretched elbow; results are reproducible.

use nalgebra::{Isometry3, SVector, Vector3, Vector6};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::forward::{
    frames, shoulder_position, wrist_centre, FLANGE_M, FOREARM_M, MAX_REACH_M, UPPER_ARM_M,
};
use super::jacobian::{jacobian_from_frames, Jacobian};
use super::limits::JointLimits;
use super::JOINTS;

type VectorQ = SVector<f64, JOINTS>;

/// Tuning of [`inverse`]. `Default` is tuned for the LWR 4+: 10 µm /
/// 0.1 mrad accuracy with typically 10–20 iterations (well under a
/// millisecond per solve in a release build). Deserialisation fills missing
/// fields from `Default`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct IkConfig {
    /// Maximum damping `λ_max` (in the units of the singular values: m/rad
    /// for the position rows, 1 for the orientation rows), reached when `J`
    /// is exactly singular and the pose error is at least `λ_max`. Larger
    /// values give smaller, smoother steps near singularities at the cost of
    /// slower convergence there. Default `0.05`.
    pub damping: f64,
    /// Smallest singular value below which damping starts to act. Above it
    /// the plain pseudo-inverse is used. Default `0.05`.
    pub singular_value_threshold: f64,
    /// Iteration budget of each attempt (see [`IkConfig::restarts`]).
    /// Default `300`.
    pub max_iterations: usize,
    /// Required flange position accuracy, m. Default `1e-5`.
    pub position_tolerance_m: f64,
    /// Required flange orientation accuracy (rotation angle), rad.
    /// Default `1e-4`.
    pub orientation_tolerance_rad: f64,
    /// Gain `k_p` of the null-space pull toward the posture, as the fraction
    /// of the (projected) posture error removed per iteration. `0` disables
    /// it. Default `0.25`.
    pub posture_gain: f64,
    /// Gain `k_l` of the null-space push away from the joint limits. `0`
    /// disables it (the hard clamp still applies). Default `0.25`.
    pub limit_gain: f64,
    /// Width `b` of the band inside the margin-reduced limits in which the
    /// limit push acts, rad. Default `0.3` (about 17°).
    pub limit_activation_rad: f64,
    /// Distance kept from the mechanical joint limits, rad; no solution
    /// closer than this to a hard stop is returned. Default 5°.
    pub limit_margin_rad: f64,
    /// Largest change of any joint in one iteration, rad. Keeps the
    /// linearisation valid for far-away targets. Default `0.3`.
    pub max_step_rad: f64,
    /// Once the pose tolerance is met, iteration stops when the joint step
    /// (mostly null-space motion) falls below this norm, rad. Default `1e-4`.
    pub nullspace_tolerance_rad: f64,
    /// Additional attempts from deterministically perturbed copies of the
    /// seed when an attempt stalls without meeting the tolerance (damped
    /// least squares can get stuck at saddle points such as the stretched
    /// elbow). `0` makes the solver purely local. Default `3`.
    pub restarts: usize,
    /// Half-width of the uniform perturbation applied to the seed for each
    /// restart, rad. Default `0.5`.
    pub restart_spread_rad: f64,
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            damping: 0.05,
            singular_value_threshold: 0.05,
            max_iterations: 300,
            position_tolerance_m: 1e-5,
            orientation_tolerance_rad: 1e-4,
            posture_gain: 0.25,
            limit_gain: 0.25,
            limit_activation_rad: 0.3,
            limit_margin_rad: 5f64.to_radians(),
            max_step_rad: 0.3,
            nullspace_tolerance_rad: 1e-4,
            restarts: 3,
            restart_spread_rad: 0.5,
        }
    }
}

/// Why an inverse kinematics request failed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IkError {
    /// The target flange position is further from the shoulder than the
    /// stretched arm (detected before iterating).
    #[error("target flange position is {distance_m:.4} m from the shoulder, beyond the arm's reach of {reach_m:.4} m")]
    OutOfReach {
        /// Distance of the target flange position from the shoulder, m.
        distance_m: f64,
        /// [`MAX_REACH_M`].
        reach_m: f64,
    },
    /// The wrist centre implied by the target pose is outside the band of
    /// shoulder distances the elbow (axis A4, within its limits) can produce
    /// (detected before iterating).
    #[error("target needs the wrist centre {distance_m:.4} m from the shoulder; the elbow allows only [{min_m:.4}, {max_m:.4}] m")]
    WristOutOfReach {
        /// Distance of the implied wrist centre from the shoulder, m.
        distance_m: f64,
        /// Smallest distance the elbow limit allows, m.
        min_m: f64,
        /// Largest distance (arm stretched), m.
        max_m: f64,
    },
    /// The solver did not reach the pose within tolerance (the target is
    /// outside the limit-constrained workspace, or the solver got stuck).
    /// The errors are those of the best iterate found.
    #[error("target not reached within tolerance: position error {position_error_m:.3e} m, orientation error {orientation_error_rad:.3e} rad")]
    Unreachable {
        /// Remaining flange position error of the best iterate, m.
        position_error_m: f64,
        /// Remaining flange orientation error of the best iterate, rad.
        orientation_error_rad: f64,
    },
    /// A non-finite input or an inconsistent configuration.
    #[error("invalid IK input: {0}")]
    InvalidInput(String),
}

impl IkError {
    /// True if the target itself could not be attained (any of the
    /// reachability failures), false for invalid input.
    pub fn is_unreachable(&self) -> bool {
        !matches!(self, IkError::InvalidInput(_))
    }
}

/// A successful IK solve with its diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IkSolution {
    /// Joint angles, rad, within the margin-reduced limits.
    pub q: [f64; JOINTS],
    /// Iterations used, summed over all attempts.
    pub iterations: usize,
    /// Final flange position error, m (≤ the tolerance).
    pub position_error_m: f64,
    /// Final flange orientation error, rad (≤ the tolerance).
    pub orientation_error_rad: f64,
}

/// Failure of [`inverse_path`]: which target failed and why.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("IK failed at path point {index}: {source}")]
pub struct PathIkError {
    /// 0-based index of the first target that could not be solved.
    pub index: usize,
    /// The underlying failure.
    #[source]
    pub source: IkError,
}

/// Pose error `[p_target − p_current; rotvec(R_target R_currentᵀ)]` in the
/// base frame (m, rad).
///
/// The rotation vector of the relative rotation is the shortest rotation
/// (angle in `[0, π]`) taking the current orientation to the target, which
/// pairs with the angular rows of the geometric Jacobian.
pub fn pose_error(target: &Isometry3<f64>, current: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr: Vector3<f64> = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// The distances from the shoulder the elbow can put the wrist centre at, m: with A4 at its
/// margin-reduced limit (folded) and straight. `sqrt(a² + b² + 2ab cos q4)`, `a` and `b` the
/// upper arm and forearm.
pub fn wrist_range(limits: &JointLimits, margin_rad: f64) -> (f64, f64) {
    let q4_max = limits.upper(3, margin_rad).clamp(0.0, std::f64::consts::PI);
    let (a, b) = (UPPER_ARM_M, FOREARM_M);
    let min_m = (a * a + b * b + 2.0 * a * b * q4_max.cos()).max(0.0).sqrt();
    (min_m, a + b)
}

/// Cheap necessary conditions for reachability, checked before iterating.
///
/// 1. The flange must be within [`MAX_REACH_M`] of the shoulder.
/// 2. The wrist centre (flange minus 0.078 m along the flange z axis) must be
///    at a shoulder distance the elbow can produce: for this arm that
///    distance is `sqrt(a² + b² + 2ab cos q4)` with `a`, `b` the upper arm
///    and forearm lengths, so it lies in `[r(q4_max), a + b]` where `q4_max`
///    is the margin-reduced A4 limit.
///
/// `slack_m` widens both checks (use the position tolerance) so that targets
/// exactly on the workspace boundary are not refused.
pub fn check_reach(
    target: &Isometry3<f64>,
    limits: &JointLimits,
    margin_rad: f64,
    slack_m: f64,
) -> Result<(), IkError> {
    let shoulder = shoulder_position();
    let distance_m = (target.translation.vector - shoulder).norm();
    if distance_m > MAX_REACH_M + slack_m {
        return Err(IkError::OutOfReach {
            distance_m,
            reach_m: MAX_REACH_M,
        });
    }
    let r = (wrist_centre(target) - shoulder).norm();
    let (min_m, max_m) = wrist_range(limits, margin_rad);
    if r > max_m + slack_m || r < min_m - slack_m {
        return Err(IkError::WristOutOfReach {
            distance_m: r,
            min_m,
            max_m,
        });
    }
    Ok(())
}

/// Solves the inverse kinematics for a flange pose in the base frame.
///
/// * `seed` — initial joint angles (rad); clamped into the margin-reduced
///   limits first. The solver is local: it finds the solution connected to
///   the seed, so seed with the previous configuration when tracking.
/// * `posture` — preferred joint angles (rad), typically the demonstrated
///   posture; the redundant DoF is pulled toward it (see
///   [`IkConfig::posture_gain`]). It need not be reachable or within limits.
/// * `limits`, `cfg.limit_margin_rad` — the returned solution satisfies
///   `limits.check_position(&q, cfg.limit_margin_rad)`.
///
/// Returns [`IkError::OutOfReach`] / [`IkError::WristOutOfReach`] for targets
/// that fail the pre-check, [`IkError::Unreachable`] if the tolerance is not
/// met within the iteration budget.
pub fn inverse(
    target: &Isometry3<f64>,
    seed: &[f64; JOINTS],
    posture: &[f64; JOINTS],
    limits: &JointLimits,
    cfg: &IkConfig,
) -> Result<[f64; JOINTS], IkError> {
    inverse_detailed(target, seed, posture, limits, cfg).map(|s| s.q)
}

/// Like [`inverse`], but also reports iterations and the final errors.
pub fn inverse_detailed(
    target: &Isometry3<f64>,
    seed: &[f64; JOINTS],
    posture: &[f64; JOINTS],
    limits: &JointLimits,
    cfg: &IkConfig,
) -> Result<IkSolution, IkError> {
    let Prepared { seed, held } = prepare(target, seed, posture, limits, cfg)?;

    let mut best: Option<Attempt> = None;
    let mut iterations = 0;
    for attempt in 0..=cfg.restarts {
        let mut q0 = seed;
        if attempt > 0 {
            // Deterministic spread around the seed: reproducible results,
            // and still local enough to stay near the intended branch.
            let mut state = 0x5EED_u64.wrapping_add(attempt as u64);
            for i in 0..JOINTS {
                let u = splitmix(&mut state);
                q0[i] = (q0[i] + cfg.restart_spread_rad * (2.0 * u - 1.0))
                    .clamp(held.lo[i], held.hi[i]);
            }
        }
        let result = solve_from(target, q0, &held, cfg);
        iterations += result.iterations;
        if let Some(mut sol) = result.solution {
            sol.iterations = iterations;
            return Ok(sol);
        }
        if best
            .as_ref()
            .is_none_or(|b| result.best_score < b.best_score)
        {
            best = Some(result);
        }
    }
    Err(best.expect("at least one attempt is made").unreachable())
}

/// A request checked and ready to iterate: the seed clamped into the margin-reduced limits,
/// and what every iterate is held to.
struct Prepared {
    seed: VectorQ,
    held: Held,
}

/// What every iterate of one solve is held to: the posture the redundant DoF is pulled
/// toward and the margin-reduced joint limits.
#[derive(Debug, Clone)]
struct Held {
    posture: VectorQ,
    lo: [f64; JOINTS],
    hi: [f64; JOINTS],
}

impl Held {
    /// `posture` within `limits` less `margin` rad at either end.
    fn new(posture: &[f64; JOINTS], limits: &JointLimits, margin: f64) -> Held {
        Held {
            posture: VectorQ::from(*posture),
            lo: std::array::from_fn(|i| limits.lower(i, margin)),
            hi: std::array::from_fn(|i| limits.upper(i, margin)),
        }
    }
}

/// Checks a request's numbers and the cheap reach test of [`check_reach`], widened by what an
/// orientation within tolerance moves the wrist centre (at most `FLANGE_M * tolerance`), and
/// prepares it: what [`inverse_detailed`] and [`IkRun::start`] both begin with.
fn prepare(
    target: &Isometry3<f64>,
    seed: &[f64; JOINTS],
    posture: &[f64; JOINTS],
    limits: &JointLimits,
    cfg: &IkConfig,
) -> Result<Prepared, IkError> {
    validate(target, seed, posture, limits, cfg)?;
    let slack = cfg.position_tolerance_m + FLANGE_M * cfg.orientation_tolerance_rad;
    check_reach(target, limits, cfg.limit_margin_rad, slack)?;
    let margin = cfg.limit_margin_rad;
    Ok(Prepared {
        seed: VectorQ::from(limits.clamp_position(seed, margin)),
        held: Held::new(posture, limits, margin),
    })
}

/// Outcome of one damped-least-squares descent from one start point.
#[derive(Debug, Clone)]
struct Attempt {
    /// The last iterate that met the tolerance, if any.
    solution: Option<IkSolution>,
    /// Iterations spent.
    iterations: usize,
    /// Tolerance-normalised error of the best iterate.
    best_score: f64,
    /// (position, orientation) error of the best iterate.
    best_errors: (f64, f64),
}

impl Attempt {
    /// The refusal of an attempt that never met the tolerance: its best iterate's errors.
    fn unreachable(&self) -> IkError {
        IkError::Unreachable {
            position_error_m: self.best_errors.0,
            orientation_error_rad: self.best_errors.1,
        }
    }
}

/// Iterations without a 1 % improvement after which an attempt that has
/// not yet met the tolerance is considered stuck (typically at the
/// stretched-elbow saddle `q4 = 0`, from which DLS cannot escape).
const STALL_ITERATIONS: usize = 30;

fn solve_from(target: &Isometry3<f64>, q: VectorQ, held: &Held, cfg: &IkConfig) -> Attempt {
    let mut descent = Descent::new(*target, q, held.clone(), *cfg);
    while !descent.advance(usize::MAX) {}
    descent.out
}

/// One damped-least-squares descent, resumable: [`Descent::advance`] runs a given number of
/// iterations and can be called again where it stopped, so a caller with a time budget (a
/// control cycle) can spread one solve over many calls with the same result as in one go.
#[derive(Debug, Clone)]
struct Descent {
    target: Isometry3<f64>,
    q: VectorQ,
    held: Held,
    cfg: IkConfig,
    /// The next iteration's index.
    it: usize,
    last_improvement: usize,
    done: bool,
    out: Attempt,
}

impl Descent {
    fn new(target: Isometry3<f64>, q: VectorQ, held: Held, cfg: IkConfig) -> Self {
        Self {
            target,
            q,
            held,
            cfg,
            it: 0,
            last_improvement: 0,
            done: false,
            out: Attempt {
                solution: None,
                iterations: 0,
                best_score: f64::INFINITY,
                best_errors: (f64::NAN, f64::NAN),
            },
        }
    }

    /// Runs at most `budget` iterations; true once the descent has ended (met the pose and
    /// settled, stalled, or spent [`IkConfig::max_iterations`]).
    fn advance(&mut self, budget: usize) -> bool {
        let cfg = &self.cfg;
        let mut spent = 0;
        while !self.done && spent < budget {
            spent += 1;
            let it = self.it;
            self.it += 1;
            self.out.iterations = it;
            let fr = frames(&self.q.into());
            let e = pose_error(&self.target, &fr[JOINTS]);
            let pos_err = e.fixed_rows::<3>(0).norm();
            let ori_err = e.fixed_rows::<3>(3).norm();
            let ok =
                pos_err <= cfg.position_tolerance_m && ori_err <= cfg.orientation_tolerance_rad;
            let score =
                pos_err / cfg.position_tolerance_m + ori_err / cfg.orientation_tolerance_rad;
            if score < self.out.best_score {
                if score < 0.99 * self.out.best_score {
                    self.last_improvement = it;
                }
                self.out.best_score = score;
                self.out.best_errors = (pos_err, ori_err);
            }
            if ok {
                self.out.solution = Some(IkSolution {
                    q: self.q.into(),
                    iterations: it,
                    position_error_m: pos_err,
                    orientation_error_rad: ori_err,
                });
            } else if self.out.solution.is_none() && it - self.last_improvement > STALL_ITERATIONS {
                self.done = true;
                break;
            }
            if it == cfg.max_iterations {
                self.done = true;
                break;
            }

            let j = jacobian_from_frames(&fr);
            let held = &self.held;
            let z = nullspace_gradient(&self.q, held, cfg);
            let dq = clamped_step(&j, &e, &z, &self.q, &held.lo, &held.hi, cfg);
            if ok && dq.norm() < cfg.nullspace_tolerance_rad {
                self.done = true;
                break;
            }
            self.q += dq;
            for i in 0..JOINTS {
                self.q[i] = self.q[i].clamp(self.held.lo[i], self.held.hi[i]);
            }
        }
        self.done
    }
}

/// Where a [`IkRun`] stands after [`IkRun::advance`].
#[derive(Debug, Clone, PartialEq)]
pub enum IkProgress {
    /// Iterations remain.
    Running,
    Solved(IkSolution),
    Failed(IkError),
}

/// [`inverse_detailed`] spread over calls of a bounded number of iterations, for a caller that
/// must not spend more than a share of a control cycle on one solve (the live executor solving
/// a moved object's target while it keeps stepping). One attempt from the seed, no restarts
/// (a restart from a perturbed seed is a choice of branch the caller makes, not the solver);
/// otherwise the same descent, so the same solution as [`inverse_detailed`] with
/// `restarts: 0`.
#[derive(Debug, Clone)]
pub struct IkRun {
    descent: Descent,
}

impl IkRun {
    /// Checks the request (and the cheap reach test of [`check_reach`]) now, iterates later.
    pub fn start(
        target: &Isometry3<f64>,
        seed: &[f64; JOINTS],
        posture: &[f64; JOINTS],
        limits: &JointLimits,
        cfg: &IkConfig,
    ) -> Result<Self, IkError> {
        let p = prepare(target, seed, posture, limits, cfg)?;
        Ok(Self {
            descent: Descent::new(*target, p.seed, p.held, *cfg),
        })
    }

    /// Runs at most `budget` more iterations.
    pub fn advance(&mut self, budget: usize) -> IkProgress {
        if !self.descent.advance(budget) {
            return IkProgress::Running;
        }
        let out = &self.descent.out;
        match out.solution {
            Some(sol) => IkProgress::Solved(sol),
            None => IkProgress::Failed(out.unreachable()),
        }
    }

    /// Iterations spent so far.
    pub fn iterations(&self) -> usize {
        self.descent.it
    }
}

/// SplitMix64 step mapped to a uniform number in `[0, 1)`.
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Tracks a Cartesian path: solves each target seeded with the previous
/// solution (the first with `start`).
///
/// The posture objective is `posture` if given (e.g. the demonstrated
/// posture), otherwise the previous solution, which keeps the redundant DoF
/// from drifting along the path. Seeding from the previous point keeps the
/// solutions on one IK branch, so consecutive configurations stay close as
/// long as the targets are closely spaced; compare consecutive differences
/// against [`JointLimits::check_velocity`] to validate timing.
///
/// Returns the joint path (one entry per target) or the index of the first
/// target that failed.
pub fn inverse_path(
    targets: &[Isometry3<f64>],
    start: &[f64; JOINTS],
    posture: Option<&[f64; JOINTS]>,
    limits: &JointLimits,
    cfg: &IkConfig,
) -> Result<Vec<[f64; JOINTS]>, PathIkError> {
    let mut out: Vec<[f64; JOINTS]> = Vec::with_capacity(targets.len());
    let mut prev = *start;
    for (index, target) in targets.iter().enumerate() {
        // A held pose keeps its joints: solving it again would let the posture pull carry on
        // in the null space, and the arm would move while the hand should be still.
        if index > 0 && *target == targets[index - 1] {
            out.push(prev);
            continue;
        }
        let p = posture.copied().unwrap_or(prev);
        let q = inverse(target, &prev, &p, limits, cfg)
            .map_err(|source| PathIkError { index, source })?;
        out.push(q);
        prev = q;
    }
    Ok(out)
}

fn validate(
    target: &Isometry3<f64>,
    seed: &[f64; JOINTS],
    posture: &[f64; JOINTS],
    limits: &JointLimits,
    cfg: &IkConfig,
) -> Result<(), IkError> {
    let bad = |s: &str| Err(IkError::InvalidInput(s.to_owned()));
    if !target.translation.vector.iter().all(|v| v.is_finite())
        || !target.rotation.coords.iter().all(|v| v.is_finite())
    {
        return bad("target pose is not finite");
    }
    if !seed.iter().all(|v| v.is_finite()) {
        return bad("seed is not finite");
    }
    if !posture.iter().all(|v| v.is_finite()) {
        return bad("posture is not finite");
    }
    let positive = [
        cfg.position_tolerance_m,
        cfg.orientation_tolerance_rad,
        cfg.max_step_rad,
        cfg.singular_value_threshold,
    ];
    if !positive.iter().all(|v| v.is_finite() && *v > 0.0) {
        return bad("tolerances, max_step_rad and singular_value_threshold must be positive");
    }
    let non_negative = [
        cfg.damping,
        cfg.posture_gain,
        cfg.limit_gain,
        cfg.limit_activation_rad,
        cfg.limit_margin_rad,
        cfg.nullspace_tolerance_rad,
        cfg.restart_spread_rad,
    ];
    if !non_negative.iter().all(|v| v.is_finite() && *v >= 0.0) {
        return bad("gains, damping, margins and tolerances must be non-negative");
    }
    for i in 0..JOINTS {
        let (lo, hi) = (
            limits.lower(i, cfg.limit_margin_rad),
            limits.upper(i, cfg.limit_margin_rad),
        );
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(IkError::InvalidInput(format!(
                "joint {} has no admissible range with a margin of {} rad",
                i + 1,
                cfg.limit_margin_rad
            )));
        }
    }
    Ok(())
}

/// `−∇H` of the secondary objective (posture attraction + limit repulsion).
fn nullspace_gradient(q: &VectorQ, held: &Held, cfg: &IkConfig) -> VectorQ {
    let b = cfg.limit_activation_rad;
    let mut z = (held.posture - q) * cfg.posture_gain;
    for i in 0..JOINTS {
        let d_lo = q[i] - held.lo[i];
        let d_hi = held.hi[i] - q[i];
        if d_lo < b {
            z[i] += cfg.limit_gain * (b - d_lo);
        }
        if d_hi < b {
            z[i] -= cfg.limit_gain * (b - d_hi);
        }
    }
    z
}

/// One DLS step with null-space term and the joint clamping loop.
fn clamped_step(
    j: &Jacobian,
    e: &Vector6<f64>,
    z: &VectorQ,
    q: &VectorQ,
    lo: &[f64; JOINTS],
    hi: &[f64; JOINTS],
    cfg: &IkConfig,
) -> VectorQ {
    let mut locked = [false; JOINTS];
    let mut dq_locked = VectorQ::zeros();
    // Each pass locks at least one more joint, so JOINTS + 1 passes suffice.
    for _ in 0..=JOINTS {
        let mut ja = *j;
        let mut zf = *z;
        for i in (0..JOINTS).filter(|&i| locked[i]) {
            ja.column_mut(i).fill(0.0);
            zf[i] = 0.0;
        }
        let e_rem = e - j * dq_locked;
        let mut dq = dls_step(&ja, &e_rem, &zf, cfg);
        let peak = dq.amax();
        if peak > cfg.max_step_rad {
            dq *= cfg.max_step_rad / peak;
        }
        let mut newly_locked = false;
        for i in 0..JOINTS {
            if locked[i] {
                continue;
            }
            let next = q[i] + dq[i];
            let bound = if next > hi[i] {
                hi[i]
            } else if next < lo[i] {
                lo[i]
            } else {
                continue;
            };
            locked[i] = true;
            dq_locked[i] = bound - q[i];
            newly_locked = true;
        }
        if !newly_locked {
            // Locked joints move exactly onto their bound (the SVD leaves
            // round-off in their zeroed columns).
            for i in (0..JOINTS).filter(|&i| locked[i]) {
                dq[i] = dq_locked[i];
            }
            return dq;
        }
    }
    dq_locked
}

/// `J⁺_λ e + (I − J⁺J) z`, with adaptive damping.
///
/// Where the arm is well conditioned (`σ_min > ε`, which holds exactly when `J Jᵀ − ε² I` is
/// positive definite, so a Cholesky factorisation of it succeeds) there is no damping and the
/// step is the plain pseudo-inverse one, `z + Jᵀ (J Jᵀ)⁻¹ (e − J z)`: the same vector as the
/// SVD's sum, from two 6 × 6 Cholesky factorisations instead of a 6 × 7 SVD, which is most of
/// an iteration's cost. Near a singularity (or with a joint locked by the clamping loop, which
/// makes the rank 6 at most only by luck) the SVD gives the singular values the damping needs.
fn dls_step(j: &Jacobian, e: &Vector6<f64>, z: &VectorQ, cfg: &IkConfig) -> VectorQ {
    let eps = cfg.singular_value_threshold;
    let jjt = j * j.transpose();
    let shifted = jjt - nalgebra::Matrix6::identity() * (eps * eps);
    if shifted.cholesky().is_some() {
        if let Some(c) = jjt.cholesky() {
            return z + j.transpose() * c.solve(&(e - j * z));
        }
    }
    dls_step_svd(j, e, z, cfg)
}

/// [`dls_step`] by the SVD: `Σ σᵢ / (σᵢ² + λ²) vᵢ uᵢᵀ e` plus `z` less its part in the row
/// space, with the damping of the module's method.
fn dls_step_svd(j: &Jacobian, e: &Vector6<f64>, z: &VectorQ, cfg: &IkConfig) -> VectorQ {
    const RANK_EPS: f64 = 1e-9;
    let svd = j.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u.as_ref(), svd.v_t.as_ref()) else {
        return VectorQ::zeros();
    };
    let sigma = &svd.singular_values;
    let sigma_min = sigma.min();
    let eps = cfg.singular_value_threshold;
    let lambda2 = if sigma_min < eps {
        (1.0 - (sigma_min / eps).powi(2)) * (cfg.damping * cfg.damping).min(e.norm_squared())
    } else {
        0.0
    };
    let mut dq = VectorQ::zeros();
    let mut null = *z;
    for k in 0..sigma.len() {
        let s = sigma[k];
        if s <= RANK_EPS {
            continue;
        }
        let v = v_t.row(k).transpose();
        let coeff = s / (s * s + lambda2) * u.column(k).dot(e);
        dq += v * coeff;
        null -= v * v.dot(z);
    }
    dq + null
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::jacobian::jacobian;

    const Q: [f64; JOINTS] = [0.3, 0.7, -0.4, -1.1, 0.5, 0.9, -0.2];

    #[test]
    fn a_run_spread_over_calls_gives_the_one_go_solution() {
        // Three iterations a call, as a control cycle would: the same joints and iteration
        // count as one call of inverse_detailed without restarts, and a far-off target fails
        // the same way.
        let limits = JointLimits::default();
        let cfg = IkConfig {
            restarts: 0,
            ..IkConfig::default()
        };
        let target = crate::kinematics::forward(&Q);
        let seed = [0.1, 0.4, -0.1, -0.8, 0.2, 0.6, 0.1];
        let one_go = inverse_detailed(&target, &seed, &seed, &limits, &cfg).unwrap();
        let mut run = IkRun::start(&target, &seed, &seed, &limits, &cfg).unwrap();
        let mut calls = 0;
        let spread = loop {
            calls += 1;
            match run.advance(3) {
                IkProgress::Running => continue,
                IkProgress::Solved(s) => break s,
                IkProgress::Failed(e) => panic!("{e}"),
            }
        };
        assert!(calls > 1, "solved in one call of three iterations");
        assert_eq!(spread, one_go);
        let far = Isometry3::translation(2.0, 0.0, 0.3);
        assert!(matches!(
            IkRun::start(&far, &seed, &seed, &limits, &cfg),
            Err(IkError::OutOfReach { .. })
        ));
    }

    #[test]
    fn nullspace_step_does_not_move_the_flange() {
        let j = jacobian(&Q);
        let z = VectorQ::from([0.3, -0.2, 0.5, 0.1, -0.4, 0.2, 0.6]);
        let dq = dls_step(&j, &Vector6::zeros(), &z, &IkConfig::default());
        assert!(dq.norm() > 1e-3, "projection removed everything");
        assert!((j * dq).norm() < 1e-12, "J N z = {}", (j * dq).norm());
        // Projecting twice changes nothing (N is idempotent).
        let dq2 = dls_step(&j, &Vector6::zeros(), &dq, &IkConfig::default());
        assert!((dq2 - dq).norm() < 1e-12);
    }

    #[test]
    fn the_cholesky_step_is_the_svds_where_no_damping_acts() {
        let cfg = IkConfig::default();
        let mut state = 7u64;
        let mut u = |scale: f64| scale * (2.0 * splitmix(&mut state) - 1.0);
        let mut undamped = 0;
        for _ in 0..500 {
            let q: [f64; JOINTS] = std::array::from_fn(|_| u(2.5));
            let j = jacobian(&q);
            let e = Vector6::from_fn(|_, _| u(0.02));
            let z = VectorQ::from_fn(|_, _| u(0.2));
            let svd = dls_step_svd(&j, &e, &z, &cfg);
            let fast = dls_step(&j, &e, &z, &cfg);
            assert!(
                (fast - svd).norm() <= 1e-10 * (1.0 + svd.norm()),
                "at {q:?}: {fast} against {svd}"
            );
            if j.svd(false, false).singular_values.min() > cfg.singular_value_threshold {
                undamped += 1;
            }
        }
        assert!(
            undamped > 250,
            "only {undamped} of 500 poses without damping"
        );
        // At the stretched arm (rank 5) the damped SVD step is taken.
        let j = jacobian(&[0.0; JOINTS]);
        let e = Vector6::new(1e-3, 0.0, 0.0, 0.0, 1e-3, 0.0);
        let z = VectorQ::from([0.1; JOINTS]);
        assert_eq!(dls_step(&j, &e, &z, &cfg), dls_step_svd(&j, &e, &z, &cfg));
    }

    #[test]
    fn task_step_is_exact_away_from_singularities() {
        let j = jacobian(&Q);
        let e = Vector6::new(1e-3, -2e-3, 5e-4, 1e-3, 0.0, -1e-3);
        let dq = dls_step(&j, &e, &VectorQ::zeros(), &IkConfig::default());
        assert!((j * dq - e).norm() < 1e-12);
    }

    #[test]
    fn clamping_loop_keeps_bounds_and_compensates() {
        let limits = JointLimits::default();
        let cfg = IkConfig::default();
        let Held { lo, hi, .. } = Held::new(&Q, &limits, cfg.limit_margin_rad);
        // Joint 4 sits on its upper bound; ask for a motion that a free
        // joint 4 would mostly perform.
        let mut q = VectorQ::from(Q);
        q[3] = hi[3];
        let qa: [f64; JOINTS] = q.into();
        let j = jacobian(&qa);
        let mut free_dq = VectorQ::zeros();
        free_dq[3] = 0.01;
        let e = j * free_dq;
        let dq = clamped_step(&j, &e, &VectorQ::zeros(), &q, &lo, &hi, &cfg);
        assert_eq!(dq[3], 0.0, "locked joint moved");
        for i in 0..JOINTS {
            assert!(q[i] + dq[i] <= hi[i] && q[i] + dq[i] >= lo[i]);
        }
        // The other joints take over part of the motion.
        let achieved = (j * dq).dot(&e) / e.norm_squared();
        assert!(achieved > 0.1, "only {achieved} of the requested motion");
    }
}
