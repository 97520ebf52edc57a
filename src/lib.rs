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

/// The layering of this crate's modules, checked from the sources: each top-level module may
/// use only the modules after it in [`LAYERS`] (and the workspace's crates), so no two modules
/// depend on each other. A `use crate::x` or `crate::x::...` path in code (not in comments)
/// counts as a dependency.
#[cfg(test)]
mod layering {
    use std::collections::BTreeSet;
    use std::path::Path;

    /// Top to bottom.
    const LAYERS: [&str; 6] = [
        "bench_bridge",
        "server",
        "cli",
        "http",
        "service",
        "storage",
    ];

    fn sources(path: &Path, out: &mut Vec<String>) {
        if path.is_dir() {
            for entry in std::fs::read_dir(path).unwrap() {
                sources(&entry.unwrap().path(), out);
            }
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(std::fs::read_to_string(path).unwrap());
        }
    }

    /// The crate's top-level modules that `module`'s code names.
    fn uses(module: &str) -> BTreeSet<String> {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let mut files = Vec::new();
        let dir = src.join(module);
        sources(
            &if dir.is_dir() {
                dir
            } else {
                src.join(format!("{module}.rs"))
            },
            &mut files,
        );
        let mut found = BTreeSet::new();
        for text in &files {
            for line in text.lines() {
                let code = line.split("//").next().unwrap_or("");
                for (i, _) in code.match_indices("crate::") {
                    let name: String = code[i + 7..]
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    if LAYERS.contains(&name.as_str()) && name != module {
                        found.insert(name);
                    }
                }
            }
        }
        found
    }

    #[test]
    fn every_module_uses_only_the_layers_below_it() {
        let mut wrong = Vec::new();
        for (i, module) in LAYERS.iter().enumerate() {
            for used in uses(module) {
                if !LAYERS[i + 1..].contains(&used.as_str()) {
                    wrong.push(format!("{module} uses {used}"));
                }
            }
        }
        assert!(
            wrong.is_empty(),
            "against the layering {LAYERS:?}: {wrong:?}"
        );
    }

    #[test]
    fn the_check_sees_a_dependency() {
        // The service plans for the HTTP layer, which uses it: the check must see that edge,
        // or it would pass on anything.
        assert!(uses("http").contains("service"));
        assert!(uses("server").contains("http"));
    }
}
