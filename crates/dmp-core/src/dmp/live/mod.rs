//! Online integration of a learned primitive, one control cycle at a time, for a robot that
//! executes the movement itself instead of replaying sampled setpoints: the goal may move while
//! the movement runs, and the movement may be slowed or held by its coupling to the patient.
//!
//! | part | file | equation |
//! |---|---|---|
//! | first-order goal filter, position and orientation | [`goal_filter`] | Ijspeert et al. 2013, goal changes |
//! | a [`Primitive`](super::Primitive) (joints, or the hand's position) | [`primitive`] | paper eq. 1, 2, 4 |
//! | a [`QuaternionPrimitive`](super::QuaternionPrimitive) (the hand's orientation) | [`orientation`] | Ude et al. 2014 |
//! | a [`CartesianPrimitive`](super::CartesianPrimitive): both on one phase | [`cartesian`] | |
//!
//! **The state.** Each integrator keeps the transformation system's state `(y, z)`, the
//! normalised time `s = t / tau` (the phase is `x = exp(-alpha_x s)`, eq. 4, read in closed
//! form as the offline rollouts read it), the goal `g` the spring pulls to and the target `g*`
//! the goal follows. A cycle of `dt` seconds makes the same semi-implicit Euler sub-steps
//! as the offline rollout on a grid of step `dt` ([`super::Primitive::euler_substeps`]), through
//! the same step functions ([`super::TransformationSystem::step`],
//! [`super::QuaternionPrimitive::step`]) and the same forcing term (the learned kernels and
//! weights, [`super::Kernels::mix_at`]): with the goal never moved and the rate at 1, a live
//! movement is the offline rollout of [`super::GoalScaling::Paper`] sample for sample (the
//! tests bound the difference).
//!
//! **Goal changes** (Ijspeert et al. 2013, section on goal changes): a new target does not
//! replace the goal, the goal follows it through `tau g' = alpha_g (g* - g)`, so the spring's
//! pull, and with it the acceleration, changes continuously and the setpoints never jump. The
//! forcing term's amplitude (`g - y0`, eq. 2) follows the filtered goal too.
//!
//! **The rate** (phase stopping, Ijspeert et al. 2013: `tau x' = -alpha_x x / (1 + alpha_e
//! e^2)`). Every cycle takes a rate `r` in `[0, 1]`, the slow-down factor the caller's
//! coupling law computed from the tracking error and the force (the law and its thresholds
//! are the executor's, not the primitive's). **Choice: the rate scales the time of the whole
//! system, not only the phase.** The phase advances by `r dt / tau`, as phase stopping has it
//! with `r = 1 / (1 + alpha_e e^2)`; the transformation system and the goal filter advance by
//! the same normalised step (`tau` becomes `tau / r`). With the phase alone stopped the spring
//! would carry on towards the equilibrium of the frozen forcing term, `g + f / (alpha_y
//! beta_y)`, so the hand would not hold where it was; scaled as a whole the movement follows
//! the same path more slowly and, at `r = 0`, stands still with its state kept, and resumes
//! along the same path when the rate comes back. Velocities are `r z / tau`; a rate that
//! changes abruptly changes them abruptly, so the caller changes it gradually.

//! **Past the demonstrated duration** (`s > 1`) the movement goes on until its caller ends
//! it, and the forcing term fades out along the minimum-jerk ramp over [`FADE_S`] of
//! normalised time ([`forcing_fade`]). The phase alone would take long to silence it: the last
//! kernels' weights are large (regression divides the forcing target by a phase of 1 % there),
//! so at `x = exp(-alpha_x s)` the hand stayed 1.5 mm from a moved goal 0.75 `tau` after the
//! end (the 3-dimensional reach of this module's tests). Faded, the spring alone settles it on
//! the goal. Up to `s = 1`, where the offline rollout ends, nothing changes.

pub mod cartesian;
pub mod goal_filter;
pub mod orientation;
pub mod primitive;

pub use cartesian::{LiveCartesian, LiveCartesianSpec};
pub use goal_filter::GoalFilter;
pub use orientation::LiveOrientation;
pub use primitive::{LivePrimitive, LiveSpec};

use super::DmpError;

/// Normalised time over which the forcing term fades out past the demonstrated end.
pub const FADE_S: f64 = 0.2;

/// The factor of the forcing term at normalised time `s`: 1 up to the demonstrated end, then
/// down to 0 along the minimum-jerk ramp over [`FADE_S`].
#[inline]
pub fn forcing_fade(s: f64) -> f64 {
    if s <= 1.0 {
        1.0
    } else {
        1.0 - super::generalisation::ramp((s - 1.0) / FADE_S).0
    }
}

/// Checks a cycle's rate (see the module's choice): a finite number in `[0, 1]`.
fn check_rate(rate: f64) -> Result<(), DmpError> {
    if (0.0..=1.0).contains(&rate) {
        Ok(())
    } else {
        Err(DmpError::InvalidParameter(format!(
            "the rate of a live cycle is a slow-down factor in [0, 1], not {rate}"
        )))
    }
}

/// Checks a cycle length: a positive finite number of seconds.
fn check_dt(dt: f64) -> Result<(), DmpError> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(DmpError::InvalidParameter(format!(
            "the cycle of a live movement must be a positive number of seconds, not {dt}"
        )))
    }
}
