//! The `log` backend of a flystand process: ROS 2 console format on stdout
//! (`[INFO] [1712345678.123456789] [fly_drive]: msg`) and forwarding to `/rosout`.
//!
//! Records from rustdds and ros2-client are shown at warn and above only (error and above with
//! `--log-level error`), and are never
//! forwarded to `/rosout` (rustdds logs while it writes: forwarding could recurse); two kinds
//! known to be harmless here are dropped (`is_known_noise`).

use std::{
    cell::Cell,
    io::Write as _,
    sync::{Mutex, OnceLock},
};

use log::{LevelFilter, Log, Metadata, Record};
use ros2_client::{
    log::LogLevel,
    rosout::{NodeLoggingHandle, RosoutRaw},
};

struct Logger {
    level: Mutex<LevelFilter>,
    node: Mutex<String>,
    rosout: Mutex<Option<NodeLoggingHandle>>,
}

static LOGGER: OnceLock<Logger> = OnceLock::new();

thread_local! {
    static IN_ROSOUT: Cell<bool> = const { Cell::new(false) };
}

/// Whether a record comes from the DDS stack rather than flystand code.
fn is_middleware(target: &str) -> bool {
    target.starts_with("rustdds") || target.starts_with("ros2_client")
}

/// Middleware records known to be harmless here, dropped: rustdds reports every entity it cannot
/// remove once its event loop has stopped (each node's shutdown: an ERROR per topic), and every
/// reader proxy that has only loopback locators (a loopback-only namespace; it falls back to them).
fn is_known_noise(msg: &str) -> bool {
    (msg.starts_with("Cannot remove ") && msg.contains("Disconnected"))
        || msg.starts_with("send_message_to_readers: No locators for RtpsReaderProxy")
}

/// Install the logger (idempotent): `name` tags every line until a node attaches its own name.
/// Default level `info`; `RUST_LOG=debug|info|warn|error` or `--log-level` change it.
pub fn init(name: &str, level: Option<LevelFilter>) {
    let env_level = std::env::var("RUST_LOG")
        .ok()
        .and_then(|s| s.parse::<LevelFilter>().ok());
    let level = level.or(env_level).unwrap_or(LevelFilter::Info);
    let logger = LOGGER.get_or_init(|| Logger {
        level: Mutex::new(level),
        node: Mutex::new(name.to_string()),
        rosout: Mutex::new(None),
    });
    if let Ok(mut l) = logger.level.lock() {
        *l = level;
    }
    // Fails only if another logger is installed; then that one stays in charge.
    let _ = log::set_logger(logger);
    // Middleware warnings pass whatever the node's level: the global ceiling is at least warn.
    log::set_max_level(level.max(LevelFilter::Warn));
}

/// Tag lines with `node` and forward flystand records to `/rosout` through `handle`.
pub(crate) fn attach(node: &str, handle: NodeLoggingHandle) {
    if let Some(l) = LOGGER.get() {
        if let Ok(mut n) = l.node.lock() {
            *n = node.to_string();
        }
        if let Ok(mut r) = l.rosout.lock() {
            *r = Some(handle);
        }
    }
}

/// One console line, ROS 2 style.
pub fn format_line(level: log::Level, unix_ns: i128, node: &str, msg: &str) -> String {
    let tag = match level {
        log::Level::Error => "ERROR",
        log::Level::Warn => "WARN",
        log::Level::Info => "INFO",
        log::Level::Debug => "DEBUG",
        log::Level::Trace => "TRACE",
    };
    let secs = unix_ns.div_euclid(1_000_000_000);
    let nanos = unix_ns.rem_euclid(1_000_000_000);
    format!("[{tag}] [{secs}.{nanos:09}] [{node}]: {msg}")
}

impl Log for Logger {
    fn enabled(&self, m: &Metadata) -> bool {
        let level = self.level.lock().map(|l| *l).unwrap_or(LevelFilter::Info);
        if is_middleware(m.target()) {
            // Middleware: warn and above, or less if the node asked for less.
            m.level() <= level.min(LevelFilter::Warn)
        } else {
            m.level() <= level
        }
    }

    fn log(&self, record: &Record) {
        if !self.enabled(record.metadata()) {
            return;
        }
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as i128)
            .unwrap_or(0);
        let node = self
            .node
            .lock()
            .map(|n| n.clone())
            .unwrap_or_else(|_| "?".into());
        let msg = record.args().to_string();
        if is_middleware(record.target()) && is_known_noise(&msg) {
            return;
        }
        let shown = if is_middleware(record.target()) {
            format!("({}) {msg}", record.target())
        } else {
            msg.clone()
        };
        let line = format_line(record.level(), now, &node, &shown);
        let _ = writeln!(std::io::stdout().lock(), "{line}");
        if is_middleware(record.target()) || IN_ROSOUT.with(Cell::get) {
            return;
        }
        let Ok(guard) = self.rosout.lock() else {
            return;
        };
        if let Some(handle) = guard.as_ref() {
            IN_ROSOUT.with(|f| f.set(true));
            let level = match record.level() {
                log::Level::Error => LogLevel::Error,
                log::Level::Warn => LogLevel::Warn,
                log::Level::Info => LogLevel::Info,
                log::Level::Debug | log::Level::Trace => LogLevel::Debug,
            };
            handle.rosout_raw(
                ros2_client::builtin_interfaces::Time::from_nanos(now as i64),
                level,
                &node,
                &msg,
                record.file().unwrap_or(""),
                record.module_path().unwrap_or(""),
                record.line().unwrap_or(0),
            );
            IN_ROSOUT.with(|f| f.set(false));
        }
    }

    fn flush(&self) {
        let _ = std::io::stdout().flush();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros2_console_format() {
        assert_eq!(
            format_line(
                log::Level::Warn,
                1_712_345_678_000_000_042,
                "fly_drive",
                "watchdog"
            ),
            "[WARN] [1712345678.000000042] [fly_drive]: watchdog"
        );
    }

    #[test]
    fn middleware_records_are_recognised() {
        assert!(is_middleware("rustdds::rtps::writer"));
        assert!(is_known_noise(
            "Cannot remove Writer GUID {01} : TrySendError::Disconnected(..)"
        ));
        assert!(is_known_noise(
            "send_message_to_readers: No locators for RtpsReaderProxy { remote_reader_guid: x }"
        ));
        assert!(!is_known_noise("Cannot remove Writer GUID {01} : other"));
        assert!(!is_known_noise(
            "No multicast joins succeeded for group 239.255.0.1"
        ));
        assert!(is_middleware("ros2_client::node"));
        assert!(!is_middleware("fly_drive::shell"));
    }
}
