//! The one place where the service calls the DMP core: turning validated trials into a
//! stored model ([`learn`]), rebuilding stored models into the core's primitives ([`codec`]),
//! and rolling them out into plans ([`plan`]). Everything else in the service deals only in
//! storage types and HTTP.

pub mod codec;
mod figures;
pub mod generalise;
pub mod keep_shape;
mod learn;
pub mod plan;
pub mod refusal;
pub mod select;
mod settings;

pub use codec::{compile, Compiled, CompiledSubtask, ModelCache};
pub use figures::{
    error_figure, fan_figure, kernel_figure, plan_figure, reproduction_figure, FanGrid,
};
pub use learn::{
    learn, learn_reporting, subtask_demos, work_units, ActivityContext, LearnControl,
    PoorDimension, PoorFit, SubtaskDemo,
};
pub use plan::{plan, plan_checked, Plan, PlanSpec, PlannedActivity, Selection, DEFAULT_DT};
pub use refusal::{Refusal, RefusalFields, SubtaskRef};
pub use settings::{LearnSettings, MAX_KERNELS};

/// Column names of a Cartesian pose: position (m), then the unit quaternion.
pub const CARTESIAN_COLUMNS: [&str; 7] = ["x", "y", "z", "qw", "qx", "qy", "qz"];
