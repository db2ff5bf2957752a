//! The Foxglove WebSocket's old subprotocol name at the handshake.
//!
//! The `foxglove` crate (0.30.3, the newest) negotiates only
//! `foxglove.sdk.v1` and `foxglove.sdk.v1.1`, and answers a client that
//! offers only `foxglove.websocket.v1` (the name in foxglove/ws-protocol's
//! spec, which Lichtblick and older Foxglove Studio builds offer) with HTTP
//! 400. Foxglove says the two v1 names carry the same messages
//! (foxglove/discussions #1131, quoted in Lichtblick PR #819), and the SDK's
//! handshake is private, with no hook to add a name. So this front, on the
//! port users connect to, renames the offer to `foxglove.sdk.v1` on its way
//! to the SDK's server (on a loopback port of its own) and the answer back
//! to `foxglove.websocket.v1`; after the handshake it copies bytes both
//! ways. A client that offers an SDK name passes through untouched and gets
//! what the SDK picks; one that offers neither still gets the SDK's 400.
//! Written by hand (with `httparse` for the heads): it is a header rename,
//! and no crate proxies a WebSocket upgrade with one.

use anyhow::{Context as _, Result};
use std::net::SocketAddr;
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt as _, AsyncWriteExt as _};
use tokio::net::{TcpListener, TcpStream};

/// What ws-protocol's spec and Lichtblick call protocol v1.
pub const LEGACY_V1: &str = "foxglove.websocket.v1";
/// The SDK's names for the same (and for v1.1, inline schemas by table).
pub const SDK_V1: &str = "foxglove.sdk.v1";
const SDK_NAMES: [&str; 2] = [SDK_V1, "foxglove.sdk.v1.1"];
/// A handshake head larger than this is refused (browsers send about 1 KB).
const MAX_HEAD: usize = 16 * 1024;
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(10);

/// The dialect a client is spoken to in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialect {
    /// It offered an SDK name: the SDK's own handshake decides.
    Sdk,
    /// It offered only `foxglove.websocket.v1`: renamed both ways.
    LegacyWebsocketV1,
}

/// The subprotocols a request head offers, in its order.
fn offered(head: &httparse::Request) -> Vec<String> {
    head.headers
        .iter()
        .filter(|h| h.name.eq_ignore_ascii_case("sec-websocket-protocol"))
        .flat_map(|h| String::from_utf8_lossy(h.value).split(',').map(|p| p.trim().to_string()).collect::<Vec<_>>())
        .filter(|p| !p.is_empty())
        .collect()
}

/// Which dialect an offer asks for.
pub fn dialect_of(offered: &[String]) -> Dialect {
    let sdk = offered.iter().any(|p| SDK_NAMES.contains(&p.as_str()));
    if !sdk && offered.iter().any(|p| p == LEGACY_V1) { Dialect::LegacyWebsocketV1 } else { Dialect::Sdk }
}

/// Reads until the end of an HTTP head (`\r\n\r\n`); returns the bytes read,
/// which may run past the head.
async fn read_head(stream: &mut (impl AsyncRead + Unpin)) -> Result<(Vec<u8>, usize)> {
    let mut buf = Vec::with_capacity(2048);
    let mut chunk = [0u8; 2048];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            return Ok((buf, end + 4));
        }
        anyhow::ensure!(buf.len() <= MAX_HEAD, "handshake head over {MAX_HEAD} bytes");
        let n = stream.read(&mut chunk).await?;
        anyhow::ensure!(n > 0, "connection closed during the handshake");
        buf.extend_from_slice(&chunk[..n]);
    }
}

/// The head again, with `sec-websocket-protocol` set to `protocol`.
fn rewritten<'h>(first_line: String, headers: impl Iterator<Item = &'h httparse::Header<'h>>, protocol: &str) -> Vec<u8> {
    let mut out = first_line.into_bytes();
    out.extend_from_slice(b"\r\n");
    for h in headers {
        out.extend_from_slice(h.name.as_bytes());
        out.extend_from_slice(b": ");
        if h.name.eq_ignore_ascii_case("sec-websocket-protocol") {
            out.extend_from_slice(protocol.as_bytes());
        } else {
            out.extend_from_slice(h.value);
        }
        out.extend_from_slice(b"\r\n");
    }
    out.extend_from_slice(b"\r\n");
    out
}

async fn relay(mut client: TcpStream, upstream: SocketAddr) -> Result<Dialect> {
    let (bytes, head_len) = tokio::time::timeout(HANDSHAKE_TIMEOUT, read_head(&mut client)).await.context("no handshake within 10 s")??;
    let mut headers = [httparse::EMPTY_HEADER; 64];
    let mut request = httparse::Request::new(&mut headers);
    request.parse(&bytes[..head_len]).context("not an HTTP request")?;
    let dialect = dialect_of(&offered(&request));
    let mut server = TcpStream::connect(upstream).await.context("the SDK's server")?;
    server.set_nodelay(true)?;
    client.set_nodelay(true)?;
    match dialect {
        Dialect::Sdk => server.write_all(&bytes).await?,
        Dialect::LegacyWebsocketV1 => {
            let first = format!("{} {} HTTP/1.{}", request.method.unwrap_or("GET"), request.path.unwrap_or("/"), request.version.unwrap_or(1));
            server.write_all(&rewritten(first, request.headers.iter(), SDK_V1)).await?;
            server.write_all(&bytes[head_len..]).await?;
            let (answer, answer_len) = tokio::time::timeout(HANDSHAKE_TIMEOUT, read_head(&mut server)).await.context("the SDK's server did not answer")??;
            let mut headers = [httparse::EMPTY_HEADER; 64];
            let mut response = httparse::Response::new(&mut headers);
            response.parse(&answer[..answer_len]).context("the SDK's answer")?;
            let first = format!("HTTP/1.{} {} {}", response.version.unwrap_or(1), response.code.unwrap_or(500), response.reason.unwrap_or(""));
            client.write_all(&rewritten(first, response.headers.iter(), LEGACY_V1)).await?;
            client.write_all(&answer[answer_len..]).await?;
        }
    }
    tokio::io::copy_bidirectional(&mut client, &mut server).await.ok();
    Ok(dialect)
}

/// Listens on `host:port` (0: a free one) in front of the SDK's server at
/// `upstream`; returns the port it took. Runs until the runtime ends.
pub async fn serve_front(host: &str, port: u16, upstream: SocketAddr) -> Result<u16> {
    let listener = TcpListener::bind((host, port)).await.with_context(|| format!("binding {host}:{port}"))?;
    let port = listener.local_addr()?.port();
    tokio::spawn(async move {
        loop {
            let (client, from) = match listener.accept().await {
                Ok(accepted) => accepted,
                Err(e) => {
                    // Out of descriptors, say: wait instead of spinning on the error.
                    tracing::warn!("accepting a viewer connection: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            };
            tokio::spawn(async move {
                match relay(client, upstream).await {
                    Ok(Dialect::LegacyWebsocketV1) => tracing::info!("{from}: connected with {LEGACY_V1} (ws-protocol's name, as Lichtblick offers it)"),
                    Ok(Dialect::Sdk) => tracing::debug!("{from}: connection closed"),
                    Err(e) => tracing::warn!("{from}: {e:#}"),
                }
            });
        }
    });
    Ok(port)
}

/// One HTTP head, as text (the tests send nothing behind it until answered).
#[cfg(test)]
async fn head_of(stream: &mut (impl AsyncRead + Unpin)) -> String {
    let (bytes, len) = read_head(stream).await.unwrap();
    String::from_utf8(bytes[..len].to_vec()).unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn offer(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn only_an_offer_without_an_sdk_name_is_renamed() {
        assert_eq!(dialect_of(&offer(&[LEGACY_V1])), Dialect::LegacyWebsocketV1);
        assert_eq!(dialect_of(&offer(&[LEGACY_V1, SDK_V1])), Dialect::Sdk);
        assert_eq!(dialect_of(&offer(&["foxglove.sdk.v1.1"])), Dialect::Sdk);
        assert_eq!(dialect_of(&offer(&["foxglove.websocket.v10"])), Dialect::Sdk);
        assert_eq!(dialect_of(&offer(&[])), Dialect::Sdk);
    }

    /// A legacy offer reaches the server as the SDK's name, and the
    /// server's answer reaches the client as the legacy name.
    #[tokio::test]
    async fn the_legacy_name_is_renamed_both_ways() {
        let server = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let upstream = server.local_addr().unwrap();
        let port = serve_front("127.0.0.1", 0, upstream).await.unwrap();
        let mut client = TcpStream::connect(("127.0.0.1", port)).await.unwrap();
        client.write_all(b"GET / HTTP/1.1\r\nHost: x\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n").await.unwrap();
        let (mut accepted, _) = server.accept().await.unwrap();
        let request = head_of(&mut accepted).await;
        assert!(request.contains("Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n"), "{request}");
        accepted.write_all(b"HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n").await.unwrap();
        let answer = head_of(&mut client).await;
        assert!(answer.starts_with("HTTP/1.1 101 Switching Protocols\r\n"), "{answer}");
        assert!(answer.contains("sec-websocket-protocol: foxglove.websocket.v1\r\n"), "{answer}");
        // Then bytes flow both ways untouched.
        let mut rest = [0u8; 5];
        client.write_all(b"after").await.unwrap();
        accepted.read_exact(&mut rest).await.unwrap();
        assert_eq!(&rest, b"after");
        accepted.write_all(b"12345").await.unwrap();
        client.read_exact(&mut rest).await.unwrap();
        assert_eq!(&rest, b"12345");
    }
}
