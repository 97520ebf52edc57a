//! The service's integration tests on PostgreSQL: the files of `tests/service` compiled again
//! with the harness switched to a scratch PostgreSQL database per test, plus what only this
//! backend has (`isolation`: row-level security).
//!
//! They need a server: `DMP_TEST_POSTGRES_URL=postgres://<superuser>:<password>@127.0.0.1:<port>/postgres`
//! (`eval "$(.ci/postgres.sh start /tmp/dmp-pg)"` starts one and exports it; `.ci/run` does).
//! Without it this target is reported as one ignored test that says so.

#[cfg(dmp_postgres_tests)]
const BACKEND: support::Backend = support::Backend::Postgres;

#[cfg(dmp_postgres_tests)]
#[path = "../service/access.rs"]
mod access;
#[cfg(dmp_postgres_tests)]
#[path = "../service/activities.rs"]
mod activities;
#[cfg(dmp_postgres_tests)]
#[path = "../service/audit_log.rs"]
mod audit_log;
#[cfg(dmp_postgres_tests)]
#[path = "../service/bad_input.rs"]
mod bad_input;
#[cfg(dmp_postgres_tests)]
#[path = "../service/concurrency.rs"]
mod concurrency;
#[cfg(dmp_postgres_tests)]
#[path = "../service/contract.rs"]
mod contract;
#[cfg(dmp_postgres_tests)]
#[path = "../service/fetchable.rs"]
mod fetchable;
#[cfg(dmp_postgres_tests)]
#[path = "../service/fields.rs"]
mod fields;
#[cfg(dmp_postgres_tests)]
mod isolation;
#[cfg(dmp_postgres_tests)]
#[path = "../support/judge.rs"]
mod judge;
#[cfg(dmp_postgres_tests)]
#[path = "../support/kinesthetic/mod.rs"]
mod kinesthetic;
#[cfg(dmp_postgres_tests)]
#[path = "../service/lifecycle.rs"]
mod lifecycle;
#[cfg(dmp_postgres_tests)]
#[path = "../service/limits.rs"]
mod limits;
#[cfg(dmp_postgres_tests)]
#[path = "../service/live.rs"]
mod live;
#[cfg(dmp_postgres_tests)]
#[path = "../service/plan_grid.rs"]
mod plan_grid;
#[cfg(dmp_postgres_tests)]
#[path = "../service/plots.rs"]
mod plots;
#[cfg(dmp_postgres_tests)]
#[path = "../service/postgres_db.rs"]
mod postgres_db;
#[cfg(dmp_postgres_tests)]
mod replicas;
#[cfg(dmp_postgres_tests)]
#[path = "../service/robot_link.rs"]
mod robot_link;
#[cfg(dmp_postgres_tests)]
#[path = "../service/seams.rs"]
mod seams;
#[cfg(dmp_postgres_tests)]
#[path = "../service/shutdown.rs"]
mod shutdown;
#[cfg(dmp_postgres_tests)]
mod startup;
#[cfg(dmp_postgres_tests)]
#[path = "../service/strict_input.rs"]
mod strict_input;
#[cfg(dmp_postgres_tests)]
#[path = "../service/support.rs"]
mod support;

#[cfg(not(dmp_postgres_tests))]
#[test]
#[ignore = "SKIPPED: DMP_TEST_POSTGRES_URL is not set, so the PostgreSQL variant of the service tests did not run"]
fn postgres_variant_skipped() {}
