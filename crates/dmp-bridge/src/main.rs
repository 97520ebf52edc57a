//! The `dmp-bridge` binary: the robot bridge alone, for the PC next to the KRC. It takes the
//! same options as `dmp-planner bridge` and links neither the web server, nor the database
//! drivers, nor the plotting library (a CI step checks that with `cargo tree`).

use clap::Parser;

/// The same allocator as the service's binary (why: `dmp-planner`'s `src/main.rs`); the loop
/// itself allocates nothing per cycle.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The robot bridge: FRI 1.x remote side, streaming the service's plans to the KRC.
#[derive(Parser)]
#[command(name = "dmp-bridge", version, about)]
struct Top {
    #[command(flatten)]
    args: dmp_bridge::cli::BridgeArgs,
}

fn main() {
    if let Err(e) = dmp_bridge::cli::run(Top::parse().args) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
