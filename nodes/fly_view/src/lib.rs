//! `flystand view`: watch the stand live without ROS 2.
//!
//! A Foxglove WebSocket server (the `foxglove` crate, protocol `foxglove.sdk.v1`, which is
//! `foxglove.websocket.v1` renamed) that joins the stand's DDS domain and offers every topic of
//! the topic table (`fly_msgs::topics`, resolved in the namespace) with its `ros2msg` schema and
//! CDR encoding, as `foxglove_bridge` does; `/clock` is the server's time, so the client's timeline
//! is stand time. Readers are created on demand ([`bridge`]): a topic nobody watches has no DDS
//! reader at all. Clients may publish only on the topics an operator may command
//! ([`fly_msgs::topics::Topic::operator_may_command`]) and only with `allow_publish`. Parameters of
//! the stand's nodes are readable (not writable) through the protocol's parameter capability.
//!
//! A second port serves the live page (`web/live.html`, [`page`]) for someone with a browser only.

pub mod bridge;
pub mod page;
mod params;

use std::{net::SocketAddr, sync::Arc, time::Duration};

use fly_node::{node::Discovery, NodeError, Shutdown};
use thiserror::Error;

/// Where and how `flystand view` serves.
#[derive(Debug, Clone)]
pub struct ViewConfig {
    /// Address to bind (default `127.0.0.1`: this machine only).
    pub host: String,
    /// WebSocket port (default 8765; 0 = any free port).
    pub port: u16,
    /// Live page port; `None` = the WebSocket port + 1 (any free port when the WebSocket port is 0).
    pub page_port: Option<u16>,
    /// The stand's namespace (`/fly`).
    pub namespace: String,
    /// Whether clients may publish on the operator's topics.
    pub allow_publish: bool,
}

impl Default for ViewConfig {
    fn default() -> ViewConfig {
        ViewConfig {
            host: "127.0.0.1".into(),
            port: 8765,
            page_port: None,
            namespace: fly_msgs::topics::DEFAULT_NAMESPACE.into(),
            allow_publish: false,
        }
    }
}

impl ViewConfig {
    /// The page's port for a WebSocket bound on `ws_port`.
    pub fn page_port_for(&self, ws_port: u16) -> u16 {
        match self.page_port {
            Some(p) => p,
            None if self.port == 0 => 0,
            None => ws_port.saturating_add(1),
        }
    }
}

/// Why `flystand view` could not serve.
#[derive(Debug, Error)]
pub enum ViewError {
    /// The namespace is not a valid ROS 2 namespace.
    #[error("--namespace {given}: {reason}")]
    Namespace { given: String, reason: String },
    /// The WebSocket server did not start (port taken, bad address).
    #[error("Foxglove WebSocket server on {host}:{port}: {reason}")]
    Server {
        host: String,
        port: u16,
        reason: String,
    },
    /// The live page's HTTP listener did not start.
    #[error("live page on {host}:{port}: {source}")]
    Page {
        host: String,
        port: u16,
        source: std::io::Error,
    },
    /// DDS or the environment (`ROS_DOMAIN_ID`).
    #[error(transparent)]
    Node(#[from] NodeError),
    /// The runtime.
    #[error("runtime: {0}")]
    Io(#[from] std::io::Error),
}

/// What a started view serves (printed by `flystand view`; tests read it).
#[derive(Debug, Clone, PartialEq)]
pub struct Serving {
    /// `ws://HOST:PORT`.
    pub ws_url: String,
    /// `http://HOST:PORT/`.
    pub page_url: String,
}

/// Start of the announcement line that carries the WebSocket URL.
const WS_LINE: &str = "flystand view: Foxglove WebSocket on ";
/// Start of the line that carries the live page's URL (the announcement's last URL).
const PAGE_LINE: &str = "flystand view: live page on ";

impl Serving {
    /// The lines `flystand view` prints once it serves, in one piece (written at once, a reader
    /// of the log never sees a line without its URL).
    pub fn announcement(&self, allow_publish: bool) -> String {
        format!(
            "{WS_LINE}{} (Foxglove or Lichtblick: open connection, Foxglove WebSocket)\n\
             {PAGE_LINE}{}\nflystand view: {}; Ctrl-C stops\n",
            self.ws_url,
            self.page_url,
            if allow_publish {
                "clients may publish on the operator's topics"
            } else {
                "read-only (--allow-publish lets clients command)"
            }
        )
    }

    /// The URLs of an announcement found in `log` (lines may carry a prefix, as `flystand
    /// launch` adds one), or `None` before it is there.
    pub fn parse(log: &str) -> Option<Serving> {
        let after = |needle: &str| {
            log.lines().find_map(|l| {
                let (_, rest) = l.split_once(needle)?;
                rest.split_whitespace().next().map(str::to_string)
            })
        };
        Some(Serving {
            ws_url: after(WS_LINE)?,
            page_url: after(PAGE_LINE)?,
        })
    }
}

/// Serve until SIGINT/SIGTERM; `ready` is told the URLs once both listeners are up.
pub fn run(mut cfg: ViewConfig, ready: impl FnOnce(&Serving)) -> Result<(), ViewError> {
    cfg.namespace =
        fly_node::names::validate_namespace(&cfg.namespace).map_err(|e| ViewError::Namespace {
            given: cfg.namespace.clone(),
            reason: e.to_string(),
        })?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let enclave = view_enclave(cfg.allow_publish);
    let participant = Discovery::tool_participant(enclave)?;
    let result = rt.block_on(serve(cfg, participant, ready));
    rt.shutdown_timeout(Duration::from_secs(2));
    result
}

/// Secured, a read-only view is the enclave `/fly/view` (the policy lets it command nothing);
/// one that forwards clients' commands acts as the operator.
fn view_enclave(allow_publish: bool) -> &'static str {
    if allow_publish {
        fly_node::security::OPERATOR_ENCLAVE
    } else {
        fly_node::security::VIEW_ENCLAVE
    }
}

async fn serve(
    cfg: ViewConfig,
    participant: rustdds::DomainParticipant,
    ready: impl FnOnce(&Serving),
) -> Result<(), ViewError> {
    let shutdown = Shutdown::on_signals()?;
    let ctx = foxglove::Context::new();
    let (time_tx, mut time_rx) = tokio::sync::watch::channel(0u64);
    let bridge = Arc::new(bridge::Bridge::new(
        participant,
        &cfg.namespace,
        &ctx,
        cfg.allow_publish,
        tokio::runtime::Handle::current(),
        time_tx,
    )?);
    let mut caps = vec![
        foxglove::websocket::Capability::Time,
        foxglove::websocket::Capability::Parameters,
    ];
    if cfg.allow_publish {
        caps.push(foxglove::websocket::Capability::ClientPublish);
    }
    let server = foxglove::WebSocketServer::new()
        .name(format!("flystand view ({})", cfg.namespace))
        .bind(cfg.host.clone(), cfg.port)
        .context(&ctx)
        .capabilities(caps)
        .supported_encodings(["cdr"])
        .listener(bridge.clone())
        .parameter_handler(Arc::new(params::Params::new(
            &cfg.namespace,
            view_enclave(cfg.allow_publish),
        )))
        .tokio_runtime(&tokio::runtime::Handle::current())
        .start()
        .await
        .map_err(|e| ViewError::Server {
            host: cfg.host.clone(),
            port: cfg.port,
            reason: e.to_string(),
        })?;
    let ws_port = server.port();
    let page_port = cfg.page_port_for(ws_port);
    let ws_url = format!("ws://{}:{ws_port}", url_host(&cfg.host));
    let listener = tokio::net::TcpListener::bind((cfg.host.as_str(), page_port))
        .await
        .map_err(|source| ViewError::Page {
            host: cfg.host.clone(),
            port: page_port,
            source,
        })?;
    let page_addr: SocketAddr = listener.local_addr()?;
    let page_task = tokio::spawn(page::serve(listener, ws_url.clone()));
    let clock_task = tokio::spawn(bridge.clone().follow_clock());
    ready(&Serving {
        ws_url,
        page_url: format!("http://{}:{}/", url_host(&cfg.host), page_addr.port()),
    });
    loop {
        tokio::select! {
            _ = shutdown.wait() => break,
            changed = time_rx.changed() => {
                if changed.is_err() {
                    break;
                }
                let ns = *time_rx.borrow_and_update();
                server.broadcast_time(ns);
            }
        }
    }
    page_task.abort();
    clock_task.abort();
    bridge.close();
    server.stop().wait().await;
    Ok(())
}

/// `host` as it goes in a URL (IPv6 in brackets).
fn url_host(host: &str) -> String {
    if host.contains(':') && !host.starts_with('[') {
        format!("[{host}]")
    } else {
        host.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_port_follows_the_websocket_port() {
        let c = ViewConfig::default();
        assert_eq!(c.page_port_for(8765), 8766);
        let any = ViewConfig {
            port: 0,
            ..ViewConfig::default()
        };
        assert_eq!(
            any.page_port_for(40000),
            0,
            "port 0: any free port for both"
        );
        let given = ViewConfig {
            page_port: Some(9000),
            ..ViewConfig::default()
        };
        assert_eq!(given.page_port_for(8765), 9000);
    }

    #[test]
    fn the_announcement_parses_back_with_or_without_a_prefix() {
        let s = Serving {
            ws_url: "ws://127.0.0.1:8765".into(),
            page_url: "http://127.0.0.1:8766/".into(),
        };
        let text = s.announcement(false);
        assert_eq!(Serving::parse(&text), Some(s.clone()));
        let prefixed: String = text.lines().map(|l| format!("[view   ] {l}\n")).collect();
        assert_eq!(Serving::parse(&prefixed), Some(s.clone()));
        let first_line = text.lines().next().unwrap_or_default();
        assert_eq!(
            Serving::parse(first_line),
            None,
            "not before both URLs are there"
        );
        assert!(s.announcement(true).contains("may publish"));
    }

    #[test]
    fn ipv6_hosts_go_in_brackets() {
        assert_eq!(url_host("::1"), "[::1]");
        assert_eq!(url_host("127.0.0.1"), "127.0.0.1");
    }
}
