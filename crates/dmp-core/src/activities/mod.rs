//! Activities of daily living: what a drinking, eating or pouring movement is made of, the scene
//! it happens in, synthetic human-like demonstrations of it, and what a demonstration recorded
//! at known object positions says about it. Pure: no I/O.
//!
//! | concept | file |
//! |---|---|
//! | activity and subtask templates, goals fixed or attached to an object | [`template`] |
//! | the table scene: objects, grasps, mouth and other places, rest posture | [`scene`] |
//! | a demonstration bound to its activity: goals, hand-object offsets, moved targets, the lookup table | [`binding`] |
//! | other grasps of an object within what the task allows: turned about its axis, tilted | [`grasp`] |
//! | the shape measure: hand speed profiles and their correlation | [`shape`] |
//! | the grid of object positions of the generalisation check | [`grid`] |
//! | synthetic human-guided demonstrations (minimum jerk, trial variation, sensor noise, IK) | [`synthetic`] |

pub mod binding;
pub mod grasp;
pub mod grid;
pub mod scene;
pub mod shape;
pub mod synthetic;
pub mod template;

pub use binding::{nearest, ActivityBinding, BindError, BoundSubtask, SubtaskRecording, Target};
pub use grasp::GraspChange;
pub use grid::{Grid, GridError};
pub use scene::Scene;
pub use synthetic::{
    generate_demonstration, generate_trial, SyntheticConfig, SyntheticError, SyntheticTrial,
};
pub use template::{
    builtin, is_builtin, ActivityTemplate, GoalAnchor, GraspFreedom, SubtaskTemplate, TemplateError,
};
