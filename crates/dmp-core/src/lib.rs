//! dmp-core: Dynamic Movement Primitives learned from demonstrations, with the kernels
//! concentrated around the demonstration's critical points and their number searched until the
//! reproduction error is below a threshold, plus what a planner for a robot arm needs around
//! them. Pure math with no I/O beyond reading a CSV table: no async runtime, database, web
//! server or drawing code, so another robotics team can depend on this crate alone.
//!
//! - [`dmp`]: the primitive (phase system, transformation system, forcing-term approximator),
//!   learning, the kernel layouts, generalisation to new starts and goals.
//! - [`kinematics`]: forward and inverse kinematics and the limits of the KUKA LWR 4+.
//! - [`activities`]: activity templates (subtasks bound to objects), the table scene, grasp
//!   constraints and synthetic demonstrations.
//! - [`csv_table`]: reading and writing the CSV tables people and tools exchange.
//! - [`lasa`]: the LASA handwriting data set's loader, for the benchmark tables.
//!
//! Learning a primitive from one demonstration and planning it to a new goal:
//!
//! ```
//! use dmp_core::dmp::{learn, LearnOptions, RolloutSpec, Trajectory};
//!
//! // A demonstration: 2 s of a smooth reach from 0 to 1, at 100 Hz.
//! let times: Vec<f64> = (0..=200).map(|i| i as f64 * 0.01).collect();
//! let x: Vec<f64> = times.iter().map(|&t| 0.5 - 0.5 * (std::f64::consts::PI * t / 2.0).cos()).collect();
//! let demo = Trajectory::new(vec!["x".into()], times, vec![x]).unwrap();
//!
//! let learned = learn(&demo, &LearnOptions::default()).unwrap();
//! let plan = learned
//!     .primitive
//!     .rollout(&RolloutSpec { goal: Some(vec![1.5]), ..Default::default() })
//!     .unwrap();
//! let end = *plan.position[0].last().unwrap();
//! assert!((end - 1.5).abs() < 0.01, "ends at {end}");
//! ```
//!
//! `cargo run -p dmp-core --example reach` prints the same reach planned to several goals.
pub mod activities;
pub mod csv_table;
pub mod dmp;
pub mod kinematics;
pub mod lasa;
