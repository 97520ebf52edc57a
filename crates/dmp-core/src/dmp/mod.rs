//! The DMP core: pure math on nalgebra, no I/O. A Dynamic Movement Primitive (Ijspeert et al.
//! 2013, as used by Lauretti et al. 2017) is composed of named parts, each in its own file:
//!
//! | part | file | paper |
//! |---|---|---|
//! | phase (canonical system) | [`phase`] | eq. 4 |
//! | transformation system and integrators | [`transformation`] | eq. 1 |
//! | Gaussian kernels and their evaluation | [`basis`] | eq. 3 |
//! | forcing term (function approximator) | [`forcing`] | eq. 2 |
//! | amplitude scaling, the `g ~ y0` case | [`amplitude`] | eq. 2 |
//! | kernel layouts: equal and optimized | [`layout`] | eq. 5-9 |
//! | critical points of a demonstration | [`critical_points`] | II.B |
//! | derivatives consistent with the integrator | [`derivatives`] | eq. 10 |
//! | regression: LWR and least squares | [`regression`] | eq. 11-12 |
//! | one learned dimension and its fit | [`dimension`] | eq. 10 |
//! | multi-dimensional primitive, rollout | [`primitive`] | |
//! | caches of rollouts kept beside a primitive | [`memo`] | |
//! | a rollout as a sum of unit responses | [`superposition`] | eq. 1 |
//! | generalisation to a new start and goal: eq. 2 or shape-kept offsets | [`generalisation`] | eq. 2 |
//! | a rollout brought to rest at both ends, on its goal | [`landing`] | |
//! | online integration one cycle at a time: goal filtering, rate | [`live`] | Ijspeert 2013 |
//! | learning, kernel-count search | [`learn`], [`search`] | III.B |
//! | metrics: NDE, MSI, memory, T_ind | [`metrics`] | eq. 13-16 |
//! | unit-quaternion orientation DMP | [`quaternion`] | Ude et al. 2014 |
//! | Cartesian pose primitive | [`cartesian`] | |
//! | filtering, segmentation, trial mean and alignment | [`preprocess`] | III.B |
//! | a trial cut into a known number of subtasks, alignment landmarks | [`segmentation`] | III.B |

pub mod amplitude;
pub mod basis;
pub mod cartesian;
pub mod critical_points;
pub mod derivatives;
pub mod dimension;
mod error;
pub mod forcing;
pub mod generalisation;
pub mod landing;
pub mod layout;
pub mod learn;
pub mod live;
pub mod memo;
pub mod metrics;
pub mod phase;
pub mod preprocess;
pub mod primitive;
pub mod quaternion;
pub mod regression;
pub mod search;
pub mod segmentation;
pub mod superposition;
pub mod trajectory;
pub mod transformation;

pub use amplitude::{Amplitude, NEAR_GOAL_FRACTION};
pub use basis::Kernels;
pub use cartesian::{
    learn_cartesian, CartesianDemo, CartesianPrimitive, CartesianRollout, CartesianSpec,
    LearnedCartesian, Pose,
};
pub use critical_points::{CriticalKind, CriticalPoint, CriticalPointOptions};
pub use dimension::DimensionPrimitive;
pub use error::DmpError;
pub use generalisation::GoalScaling;
pub use layout::{LayoutKind, LayoutParams};
pub use learn::{
    fit_weights, learn, learn_each, DimensionReport, KernelCount, LearnOptions, Learned,
};
pub use memo::RolloutMemo;
pub use metrics::{Nde, NdeKind, Normaliser};
pub use phase::PhaseSystem;
pub use primitive::{Primitive, Rollout, RolloutSpec, TimeGrid};
pub use quaternion::{OrientationSpec, QuaternionPrimitive};
pub use regression::RegressionKind;
pub use trajectory::Trajectory;
pub use transformation::{Integrator, TransformationSystem};
