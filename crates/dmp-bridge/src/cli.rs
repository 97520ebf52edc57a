//! `dmp-planner bridge`: the bridge as a process (the benchmark with the service under load is `dmp-planner bench-bridge`).

use super::client::ServiceLink;
use super::config::{ControlStrategy, RemoteConfig};
use super::latency::LatencySummary;
use super::messages::Snapshot;
use super::session::PeerAddress;
use super::Bridge;
use anyhow::{bail, Context};
use clap::Args;
use dmp_fri::Quality;
use serde::Deserialize;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// A bridge configuration file: the real-time side and, optionally, the service link.
#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BridgeFile {
    pub remote: RemoteConfig,
    pub service: Option<ServiceLink>,
}

#[derive(Debug, Args)]
pub struct BridgeArgs {
    /// JSON file with `remote` (RemoteConfig) and `service` (ServiceLink); flags override.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// UDP address the KRC sends to (`FRISOCK`) [default: 0.0.0.0:49938, or the config
    /// file's].
    #[arg(long)]
    pub bind: Option<SocketAddr>,
    /// UDP address a tracker sends a live execution's object updates to (the signed
    /// datagram of `dmp_wire::object_update`) [default: none, or the config file's: updates
    /// then come only through the service].
    #[arg(long)]
    pub updates_bind: Option<SocketAddr>,
    /// The KRC's address, IP or IP:port: only it is answered [default: the first sender of
    /// each session, until the session ends].
    #[arg(long)]
    pub krc: Option<PeerAddress>,
    /// The service, e.g. http://127.0.0.1:8080. Without it the bridge only mirrors and
    /// holds (commissioning the FRI link).
    #[arg(long)]
    pub service: Option<String>,
    /// The bridge key.
    #[arg(long, env = "DMP_BRIDGE_KEY", hide_env_values = true)]
    pub key: Option<String>,
    /// A file holding the bridge key.
    #[arg(long)]
    pub key_file: Option<PathBuf>,
    /// This robot's name in the clinic.
    #[arg(long)]
    pub robot: Option<String>,
    /// joint-position or cartesian-impedance.
    #[arg(long)]
    pub strategy: Option<String>,
    /// Lowest quality streamed at: bad, ok or perfect [default: ok].
    #[arg(long)]
    pub min_quality: Option<String>,
    /// Interval between two polls of the service for this robot's work, ms [default: 200].
    #[arg(long)]
    pub poll_ms: Option<u64>,
}

pub fn load(args: &BridgeArgs) -> anyhow::Result<BridgeFile> {
    let mut file: BridgeFile = match &args.config {
        Some(p) => serde_json::from_str(
            &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
        )
        .with_context(|| format!("parsing {}", p.display()))?,
        None => BridgeFile::default(),
    };
    if let Some(b) = args.bind {
        file.remote.bind = b;
    }
    if let Some(u) = args.updates_bind {
        file.remote.updates_bind = Some(u);
    }
    if let Some(k) = args.krc {
        file.remote.session.krc = Some(k);
    }
    if let Some(s) = &args.strategy {
        file.remote.strategy = match s.as_str() {
            "joint-position" => ControlStrategy::JointPosition,
            "cartesian-impedance" => ControlStrategy::CartesianImpedance,
            other => bail!("unknown strategy {other:?}: use joint-position or cartesian-impedance"),
        };
    }
    if let Some(q) = &args.min_quality {
        file.remote.stream.min_quality =
            Quality::parse(q).with_context(|| format!("unknown quality {q:?}"))?;
    }
    if let Some(url) = &args.service {
        let mut link = file.service.take().unwrap_or_default();
        link.base_url = url.clone();
        file.service = Some(link);
    }
    if let Some(link) = &mut file.service {
        if let Some(r) = &args.robot {
            link.robot = r.clone();
        }
        if let Some(p) = args.poll_ms {
            link.poll_ms = p;
        }
        if let Some(k) = &args.key {
            link.key = k.clone();
        } else if let Some(f) = &args.key_file {
            link.key = std::fs::read_to_string(f)
                .with_context(|| format!("reading {}", f.display()))?
                .trim()
                .to_string();
        }
        if link.key.is_empty() {
            bail!("a bridge key is needed to talk to the service (--key, --key-file or DMP_BRIDGE_KEY)");
        }
        if !dmp_wire::valid_robot_name(&link.robot) {
            bail!("robot names are 1-64 of a-z, 0-9, '-' and '_'");
        }
    }
    Ok(file)
}

pub fn run(args: BridgeArgs) -> anyhow::Result<()> {
    let file = load(&args)?;
    let bridge = Bridge::spawn(file.remote.clone(), file.service.clone())
        .with_context(|| format!("binding {}", file.remote.bind))?;
    eprintln!(
        "bridge listening on {} ({:?}){}",
        bridge.local_addr(),
        file.remote.strategy,
        file.service
            .as_ref()
            .map(|s| format!(", robot {} at {}", s.robot, s.base_url))
            .unwrap_or_else(|| ", no service: mirror and hold only".into())
    );
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    {
        let stop = stop.clone();
        let _ = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .expect("runtime");
            rt.block_on(async {
                let _ = tokio::signal::ctrl_c().await;
            });
            stop.store(true, std::sync::atomic::Ordering::SeqCst);
        });
    }
    let mut foreign_logged = 0;
    while !stop.load(std::sync::atomic::Ordering::SeqCst) {
        std::thread::sleep(Duration::from_secs(1));
        let s = bridge.rt_loop.snapshot();
        let stats = bridge.rt_loop.shared.stats.lock().map(|s| s.clone());
        if let Ok(stats) = stats {
            eprintln!("{}", status_line(&s, &stats.latency_summary()));
        }
        // At most one line a second, however many datagrams others send.
        if s.counters.foreign > foreign_logged {
            tracing::warn!(
                dropped = s.counters.foreign - foreign_logged,
                last_sender = %s.last_foreign.map_or("-".into(), |a| a.to_string()),
                krc = %s.peer.map_or("-".into(), |a| a.to_string()),
                "datagrams from a sender other than the KRC were dropped"
            );
            foreign_logged = s.counters.foreign;
        }
    }
    bridge.stop();
    Ok(())
}

/// The bridge's status line: the link as it is now (no session: `link=no_measurements
/// quality=none`), its counters since start and the answer latency.
pub fn status_line(s: &Snapshot, l: &LatencySummary) -> String {
    let c = &s.counters;
    format!(
        "link={} quality={} krc={} sessions={} measurements={} missed={} stale={} off_stream={} implausible={} foreign={} rejected={} answer p50={:.0}us p99={:.0}us max={:.0}us",
        s.link.as_str(),
        s.quality.map_or("none", |q| q.as_str()),
        s.peer.map_or("none".into(), |a| a.to_string()),
        c.sessions,
        c.measurements,
        c.missed,
        c.stale,
        c.off_stream,
        c.implausible,
        c.foreign,
        c.rejected,
        l.p50_us,
        l.p99_us,
        l.max_us
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::LinkState;
    use clap::{CommandFactory, Parser};
    use dmp_fri::Quality;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        bridge: BridgeArgs,
    }

    #[test]
    fn the_status_line_says_when_there_is_no_session() {
        let l = LatencySummary::default();
        let mut s = Snapshot {
            link: LinkState::Command,
            quality: Some(Quality::Perfect),
            peer: Some("127.0.0.1:49939".parse().unwrap()),
            ..Snapshot::default()
        };
        s.counters.foreign = 3;
        let line = status_line(&s, &l);
        assert!(
            line.starts_with("link=command quality=perfect krc=127.0.0.1:49939 "),
            "{line}"
        );
        assert!(line.contains(" foreign=3 "), "{line}");
        let line = status_line(&Snapshot::default(), &l);
        assert!(
            line.starts_with("link=no_measurements quality=none krc=none "),
            "{line}"
        );
    }

    #[test]
    fn help_names_every_default() {
        let help = Cli::command().render_long_help().to_string();
        for needle in ["0.0.0.0:49938", "[default: 200]", "[default: ok]", "--krc"] {
            assert!(help.contains(needle), "{needle} missing from:\n{help}");
        }
        let cli = Cli::try_parse_from(["bridge", "--krc", "10.0.0.5"]).unwrap();
        let file = load(&cli.bridge).unwrap();
        assert_eq!(file.remote.session.krc, Some("10.0.0.5".parse().unwrap()));
        assert!(Cli::try_parse_from(["bridge", "--krc", "not-an-ip"]).is_err());
        assert_eq!(
            file.remote.updates_bind, None,
            "no update socket unless asked"
        );
        let cli = Cli::try_parse_from(["bridge", "--updates-bind", "127.0.0.1:49940"]).unwrap();
        let file = load(&cli.bridge).unwrap();
        assert_eq!(
            file.remote.updates_bind,
            Some("127.0.0.1:49940".parse().unwrap())
        );
    }
}
