//! Integration tests: the real server over HTTP, on SQLite. `tests/service_postgres` runs
//! these same files on PostgreSQL: a test module added here is added there too.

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
mod plan_grid;
mod plots;
mod postgres_db;
mod robot_link;
mod seams;
mod shutdown;
mod strict_input;
mod support;
