//! `dmp-planner healthcheck`: exit 0 when the local service answers `GET /readyz` with 200.
//! The container image has no shell and no curl (distroless), so its HEALTHCHECK runs this.

use std::net::SocketAddr;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

#[derive(Debug, Clone, clap::Args)]
pub struct HealthcheckArgs {
    /// The address the service listens on (an unspecified address is checked on loopback).
    #[arg(long, env = "DMP_BIND", default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,
    /// Seconds to wait for the answer.
    #[arg(long, default_value_t = 3.0)]
    pub timeout: f64,
}

/// `Ok` when `/readyz` answers 200; the error says what was seen instead.
pub async fn check(args: &HealthcheckArgs) -> Result<(), String> {
    let mut addr = args.bind;
    if addr.ip().is_unspecified() {
        addr.set_ip(match addr {
            SocketAddr::V4(_) => std::net::Ipv4Addr::LOCALHOST.into(),
            SocketAddr::V6(_) => std::net::Ipv6Addr::LOCALHOST.into(),
        });
    }
    let ask = async {
        let mut stream = tokio::net::TcpStream::connect(addr).await?;
        stream
            .write_all(format!("GET /readyz HTTP/1.0\r\nHost: {addr}\r\n\r\n").as_bytes())
            .await?;
        let mut head = vec![0u8; 64];
        let n = stream.read(&mut head).await?;
        head.truncate(n);
        Ok::<_, std::io::Error>(String::from_utf8_lossy(&head).into_owned())
    };
    let head = tokio::time::timeout(Duration::from_secs_f64(args.timeout), ask)
        .await
        .map_err(|_| format!("{addr}: no answer within {} s", args.timeout))?
        .map_err(|e| format!("{addr}: {e}"))?;
    let status = head.lines().next().unwrap_or_default();
    if status.split_whitespace().nth(1) == Some("200") {
        Ok(())
    } else {
        Err(format!("{addr}/readyz answered {status:?}"))
    }
}
