//! A lean HTTP/1.1 load client: one keep-alive connection per client, the request's bytes
//! built once, each response read by its `Content-Length`. The load generator shares the two
//! cores with the server it measures, so what it spends per request is taken from the server;
//! this one spends a fraction of what a general client (reqwest: pool, headers map, body
//! stream) does, and the benchmark reports both.

use std::net::SocketAddr;
use std::time::Instant;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

/// A GET request's bytes.
pub fn get(addr: SocketAddr, path_and_query: &str, headers: &[(&str, &str)]) -> Vec<u8> {
    let mut r = format!("GET {path_and_query} HTTP/1.1\r\nhost: {addr}\r\n");
    for (k, v) in headers {
        r.push_str(&format!("{k}: {v}\r\n"));
    }
    r.push_str("\r\n");
    r.into_bytes()
}

/// Sends `request` on `stream` and reads one response; returns its status and body length.
async fn exchange(stream: &mut TcpStream, request: &[u8], buf: &mut Vec<u8>) -> (u16, usize) {
    stream.write_all(request).await.expect("write request");
    buf.clear();
    let mut chunk = [0u8; 16 * 1024];
    let (head, length) = loop {
        let n = stream.read(&mut chunk).await.expect("read response");
        assert!(n > 0, "the server closed the connection");
        buf.extend_from_slice(&chunk[..n]);
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = std::str::from_utf8(&buf[..end]).expect("ASCII head");
            let length = head
                .lines()
                .filter_map(|l| l.split_once(':'))
                .find(|(k, _)| k.eq_ignore_ascii_case("content-length"))
                .map(|(_, v)| v.trim().parse::<usize>().expect("content-length"))
                .expect("responses carry a content-length");
            break (end + 4, length);
        }
    };
    let status = std::str::from_utf8(&buf[9..12])
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    while buf.len() < head + length {
        let n = stream.read(&mut chunk).await.expect("read body");
        assert!(n > 0, "the server closed the connection mid-body");
        buf.extend_from_slice(&chunk[..n]);
    }
    (status, length)
}

/// `clients` closed-loop connections sending `request` for `secs` (every answer must be 200).
pub async fn closed_loop(
    addr: SocketAddr,
    clients: usize,
    secs: f64,
    request: Vec<u8>,
) -> crate::Run {
    let request = std::sync::Arc::new(request);
    crate::run_clients(clients, secs, |_, until| {
        let request = request.clone();
        tokio::spawn(async move {
            let mut stream = TcpStream::connect(addr).await.expect("connect");
            stream.set_nodelay(true).expect("nodelay");
            let mut buf = Vec::with_capacity(64 * 1024);
            let mut lat = Vec::new();
            while Instant::now() < until {
                let t = Instant::now();
                let (status, _) = exchange(&mut stream, &request, &mut buf).await;
                assert_eq!(status, 200);
                lat.push(t.elapsed());
            }
            lat
        })
    })
    .await
}
