//! dmp-planner: learns Dynamic Movement Primitives from demonstrations of activities of daily
//! living and plans them, in the patient's own style, for new starts and goals.
//!
//! The workspace's crates, each depending only on those above it:
//!
//! | crate | re-exported here as | contents |
//! |---|---|---|
//! | `dmp-core` | [`dmp`], [`kinematics`], [`activities`], [`csv_table`], [`lasa`] | the learning core, the LWR 4+ kinematics, activity templates: pure math, no I/O |
//! | `dmp-fri` | [`fri`] | the KUKA FRI 1.x codec and the safety guard, pure like the core |
//! | `dmp-plots` | [`plots`] | the figures a clinician reads (SVG, server-side), fed by plain data |
//! | `dmp-rt` | | SCHED_FIFO, latency histograms, the block-then-spin receive |
//! | `dmp-wire` | [`wire`] | what the bridge and the service exchange (link reports, trace limits) |
//! | `dmp-bridge` | [`bridge`] | the robot bridge: FRI remote side and the service's client; its own binary |
//! | `dmp-krc-sim` | [`krc_sim`] | a simulated KRC speaking FRI over UDP |
//! | `dmp-planner` (this one) | | the service: the modules below |
//!
//! This crate's modules, each using only those after it (and the crates above):
//! - [`cli`]: the command-line front end (`fit`, `rollout`, `evaluate`, `tune`, `check`).
//! - [`storage`]: the storage trait and its SQLite and PostgreSQL backends.
//! - [`http`]: routes, errors as problem+json, extractors, auth, formats.
//! - [`service`]: what a request can ask, without HTTP: state, uploads, learning and planning,
//!   robots, metrics, and the one error type.
//! - [`server`]: the process: [`server::run`] (the HTTP API on a listener until shutdown),
//!   `serve`'s configuration and the operator commands.
//! - [`bench_bridge`]: `dmp-planner bench-bridge`, the bridge's latency with this service
//!   under load (the one place that needs the bridge, the simulator and the service at once).
pub use dmp_bridge as bridge;
pub use dmp_core::{activities, csv_table, dmp, kinematics, lasa};
pub use dmp_fri as fri;
pub use dmp_krc_sim as krc_sim;
pub use dmp_plots as plots;
pub use dmp_wire as wire;

pub mod bench_bridge;
pub mod cli;
pub mod http;
pub mod server;
pub mod service;
pub mod storage;

pub use server::run;
pub use service::{AppState, ServiceConfig};
