//! dmp-planning: learning an activity from demonstrations and planning it, in the
//! demonstrator's style, for new starts and moved objects. The one place where the service
//! calls the DMP core: turning validated trials into a learned model ([`learn`]), rebuilding
//! stored models into the core's primitives ([`codec`]), choosing the demonstration recorded
//! nearest to the objects ([`select`]), and rolling them out into plans the robot can execute
//! ([`plan`]: inverse kinematics, time scaling, grasp search, every limit checked).
//!
//! No I/O: no async runtime, database, web server or drawing code. Its inputs and outputs are
//! the learned model as stored ([`model`]), and its errors are typed ([`PlanError`], with
//! [`Refusal`] for a plan the robot must not execute and [`PoorFit`] for a learn above its
//! threshold). The service stores the models and answers HTTP around it.

pub mod codec;
pub mod error;
pub mod generalise;
pub mod keep_shape;
pub mod learn;
pub mod live;
pub mod model;
pub mod plan;
pub mod refusal;
pub mod select;
mod settings;
pub mod synthetic;

pub use codec::{compile, Compiled, CompiledSubtask, ModelCache};
pub use error::{code, PlanError, PlanResult};
pub use learn::{
    learn, learn_reporting, subtask_demos, work_units, ActivityContext, LearnControl,
    PoorDimension, PoorFit, SubtaskDemo,
};
pub use plan::{plan, plan_checked, Plan, PlanSpec, PlannedActivity, Selection, DEFAULT_DT};
pub use refusal::{Refusal, RefusalFields, SubtaskRef};
pub use settings::{LearnSettings, MAX_KERNELS};
pub use synthetic::{learn_synthetic, live_synthetic, SyntheticLearnError};

/// Column names of a Cartesian pose: position (m), then the unit quaternion.
pub const CARTESIAN_COLUMNS: [&str; 7] = ["x", "y", "z", "qw", "qx", "qy", "qz"];
