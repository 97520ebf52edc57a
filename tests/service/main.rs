//! Integration tests: the real server over HTTP, on SQLite. `tests/service_postgres` runs
//! these same files on PostgreSQL: a test module added here is added there too, which
//! `every_module_also_runs_on_postgres` below checks.

/// The storage every test of this target runs on (see `support`).
const BACKEND: support::Backend = support::Backend::Sqlite;

mod access;
mod activities;
mod audit_log;
mod bad_input;
mod concurrency;
mod contract;
mod fetchable;
mod fields;
#[path = "../support/judge.rs"]
mod judge;
#[path = "../support/kinesthetic/mod.rs"]
mod kinesthetic;
mod lifecycle;
mod limits;
mod live;
mod plan_grid;
mod plots;
mod postgres_db;
mod robot_link;
mod seams;
mod shutdown;
mod strict_input;
mod support;

/// The PostgreSQL target compiles each file of this one again (`#[path = "../service/x.rs"]`):
/// a module left out there would silently run on SQLite only.
#[test]
fn every_module_also_runs_on_postgres() {
    let here = include_str!("main.rs");
    let there = include_str!("../service_postgres/main.rs");
    let modules: Vec<&str> = here
        .lines()
        .filter_map(|l| l.strip_prefix("mod ")?.strip_suffix(';'))
        .collect();
    assert!(modules.len() > 10, "{modules:?}");
    for m in modules {
        let included = there.contains(&format!("mod {m};"));
        assert!(included, "tests/service_postgres/main.rs leaves out `{m}`");
    }
}
