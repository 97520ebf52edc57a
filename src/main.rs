//! The `dmp-planner` binary: parses the command line and runs the chosen command. With no
//! command it serves the HTTP API (`serve`).

use clap::{Parser, Subcommand};
use dmp_planner::cli;
use dmp_planner::server::config::{apply_schema, SchemaArgs};
use dmp_planner::server::config::{serve, ServeArgs};
use dmp_planner::server::healthcheck::{check, HealthcheckArgs};
use dmp_planner::server::migrate::{migrate, MigrateArgs};

/// mimalloc instead of the system allocator: a plan request allocates and frees its rollout
/// and response buffers on whichever worker runs it, and with glibc's malloc the service
/// benchmark spent about 15 % of its CPU in malloc and free. Alternating the benchmark built
/// with each (README, "Service benchmark"), 64 clients got 9261 and 9684 plans/s with glibc,
/// 15,200 and 14,309 with mimalloc. Set in the binaries, not in the library, so that the core
/// imposes no allocator on another team's program.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "dmp-planner",
    version,
    about,
    args_conflicts_with_subcommands = true
)]
struct Top {
    #[command(subcommand)]
    command: Option<TopCommand>,
    /// `serve`'s options, so that a bare `dmp-planner` serves.
    #[command(flatten)]
    serve: ServeArgs,
}

#[derive(Subcommand)]
enum TopCommand {
    /// Serve the HTTP API (the default when no command is given).
    Serve(ServeArgs),
    /// Copy clinics from a SQLite data directory into PostgreSQL, and verify the copy.
    Migrate(MigrateArgs),
    /// Apply the PostgreSQL schema migrations as the owning role, then exit.
    Schema(SchemaArgs),
    /// The audit logs: `audit verify` checks their hash chains.
    Audit(dmp_planner::server::audit::AuditArgs),
    /// Exit 0 if the local service is ready (for container health checks).
    Healthcheck(HealthcheckArgs),
    /// Simulate a KUKA KRC speaking FRI 1.x over UDP (for trying the bridge).
    KrcSim(dmp_planner::krc_sim::cli::KrcSimArgs),
    /// The robot bridge: FRI 1.x remote side, streaming the service's plans to the KRC.
    Bridge(dmp_planner::bridge::cli::BridgeArgs),
    /// Benchmark the bridge at 1 ms against the simulator with the service under HTTP load.
    BenchBridge(dmp_planner::bench_bridge::BenchArgs),
    #[command(flatten)]
    Core(cli::Command),
}

fn main() {
    let top = Top::parse();
    let serve_args = match top.command {
        Some(TopCommand::Core(command)) => {
            if let Err(e) = cli::run(command) {
                eprintln!("error: {e}");
                std::process::exit(e.exit_code());
            }
            return;
        }
        Some(TopCommand::KrcSim(args)) => {
            if let Err(e) = dmp_planner::krc_sim::cli::run(args) {
                eprintln!("error: {e:#}");
                std::process::exit(1);
            }
            return;
        }
        Some(TopCommand::Bridge(args)) => {
            if let Err(e) = dmp_planner::bridge::cli::run(args) {
                eprintln!("error: {e:#}");
                std::process::exit(1);
            }
            return;
        }
        Some(TopCommand::BenchBridge(args)) => {
            if let Err(e) = dmp_planner::bench_bridge::run(args) {
                eprintln!("error: {e:#}");
                std::process::exit(1);
            }
            return;
        }
        Some(TopCommand::Serve(args)) => args,
        Some(TopCommand::Migrate(args)) => {
            let runtime = tokio::runtime::Runtime::new().expect("tokio runtime");
            match runtime.block_on(migrate(args)) {
                Ok(r) => println!(
                    "copied {} clinics: {} keys, {} patients, {} demonstrations, {} primitives ({} parameter bytes), {} executions, {} robot jobs, {} audit rows, {} admin keys",
                    r.clinics, r.keys, r.patients, r.demonstrations, r.primitives, r.parameter_bytes, r.executions, r.robot_jobs, r.audit_rows, r.admin_keys
                ),
                Err(e) => {
                    eprintln!("error: {e:#}");
                    std::process::exit(1);
                }
            }
            return;
        }
        Some(TopCommand::Schema(args)) => {
            let runtime = tokio::runtime::Runtime::new().expect("tokio runtime");
            if let Err(e) = runtime.block_on(apply_schema(args)) {
                eprintln!("error: {e:#}");
                std::process::exit(1);
            }
            return;
        }
        Some(TopCommand::Audit(args)) => {
            let runtime = tokio::runtime::Runtime::new().expect("tokio runtime");
            match runtime.block_on(dmp_planner::server::audit::run(args)) {
                Ok(true) => {}
                Ok(false) => std::process::exit(1),
                Err(e) => {
                    eprintln!("error: {e:#}");
                    std::process::exit(2);
                }
            }
            return;
        }
        Some(TopCommand::Healthcheck(args)) => {
            let runtime = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .expect("tokio runtime");
            if let Err(e) = runtime.block_on(check(&args)) {
                eprintln!("unhealthy: {e}");
                std::process::exit(1);
            }
            return;
        }
        None => top.serve,
    };
    let runtime = tokio::runtime::Runtime::new().expect("tokio runtime");
    if let Err(e) = runtime.block_on(serve(serve_args)) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
