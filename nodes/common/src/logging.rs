//! The `log` backend of a flystand process: ROS 2 console format on stderr, as rcl writes it
//! (`[INFO] [1712345678.123456789] [fly_drive]: msg`), and forwarding to `/rosout`.
//!
//! Loggers as rcl names them: the node's own (its name) and the DDS stack's (`rustdds`,
//! `ros2_client`). `--log-level LEVEL` sets the default, `--log-level NAME:=LEVEL` one logger
//! (`fly_drive:=debug`, `rustdds:=warn`). The DDS stack's records are shown at error and above
//! unless its logger is set: its warnings here are not actionable (every datagram over 1500
//! bytes, multicast joins in a loopback-only namespace, `ROS_DISTRO` unset), so they are only
//! counted ([`middleware_suppressed`], in each node's `/diagnostics`). Middleware records are
//! never forwarded to `/rosout` (rustdds logs while it writes: forwarding could recurse); a few
//! known to be harmless here are dropped even at error (`is_known_noise`).
//!
//! The DDS stack's security events (a remote identity or permissions rejected, a handshake that
//! failed, an endpoint denied by access control; rustdds logs most at info) are always shown,
//! as warnings `SECURITY: ...`, each distinct message once, and counted ([`security_events`],
//! in each node's `/diagnostics`) once [`watch_security`] is on (a secured participant).

use std::{
    cell::{Cell, RefCell},
    io::Write as _,
    sync::{
        atomic::{AtomicU64, Ordering},
        Arc, Mutex, OnceLock,
    },
};

use log::{LevelFilter, Log, Metadata, Record};
use ros2_client::{
    log::LogLevel,
    rosout::{NodeLoggingHandle, RosoutRaw},
};

/// The levels of a process's loggers.
#[derive(Debug, Clone, PartialEq)]
struct Levels {
    /// `--log-level LEVEL` (default info).
    default: LevelFilter,
    /// `--log-level NAME:=LEVEL`, the last one for a name winning.
    per_logger: Vec<(String, LevelFilter)>,
}

impl Levels {
    /// The level of logger `name` (a node's name, `rustdds`, `ros2_client`).
    fn of(&self, name: &str, middleware: bool) -> LevelFilter {
        match self.per_logger.iter().rev().find(|(n, _)| n == name) {
            Some((_, l)) => *l,
            None if middleware => self.default.min(LevelFilter::Error),
            None => self.default,
        }
    }

    /// The most verbose level any logger has (the `log` crate's global ceiling).
    fn max(&self) -> LevelFilter {
        self.per_logger
            .iter()
            .map(|(n, _)| self.of(n, false))
            .fold(self.default, |a, b| a.max(b))
    }
}

struct Logger {
    levels: Mutex<Levels>,
    node: Mutex<String>,
    rosout: Mutex<Option<NodeLoggingHandle>>,
}

static LOGGER: OnceLock<Logger> = OnceLock::new();

/// Middleware records below their logger's level, counted.
static SUPPRESSED: AtomicU64 = AtomicU64::new(0);

/// The DDS stack's security events so far: their count and the messages shown.
#[derive(Debug, Default)]
struct SecurityLog {
    count: u64,
    shown: Vec<String>,
}

static SECURITY: Mutex<SecurityLog> = Mutex::new(SecurityLog {
    count: 0,
    shown: Vec::new(),
});

/// Distinct security messages shown at most (a rejected peer repeats its announcement).
const SECURITY_SHOWN_MAX: usize = 64;

thread_local! {
    static IN_ROSOUT: Cell<bool> = const { Cell::new(false) };
    /// The composed node whose thread this is ([`Component::enter`]).
    static COMPONENT: RefCell<Option<Arc<Component>>> = const { RefCell::new(None) };
}

tokio::task_local! {
    /// The composed node whose task this is ([`Component::scope`]; nodes sharing a runtime).
    static TASK_COMPONENT: Arc<Component>;
}

/// The logging of one node composed into a process with others (`fly_container`): its name,
/// levels, `/rosout` and output, for every record made in its tasks ([`Component::scope`]) or on
/// a thread of its ([`Component::enter`]). A node process of its
/// own has none and uses the process's.
pub struct Component {
    node: Mutex<String>,
    levels: Mutex<Levels>,
    rosout: Mutex<Option<NodeLoggingHandle>>,
    out: Mutex<Box<dyn std::io::Write + Send>>,
}

impl Component {
    /// Node `name`'s logging: its records go to `out` (its log file) in its name.
    pub fn new(name: &str, out: Box<dyn std::io::Write + Send>) -> Arc<Component> {
        Arc::new(Component {
            node: Mutex::new(name.to_string()),
            levels: Mutex::new(Levels {
                default: LevelFilter::Info,
                per_logger: Vec::new(),
            }),
            rosout: Mutex::new(None),
            out: Mutex::new(out),
        })
    }

    /// The composed node whose task or thread this is, if any.
    pub fn current() -> Option<Arc<Component>> {
        component()
    }

    /// `fut`, logging as this node wherever it runs (a task on a shared runtime,
    /// [`crate::exec`]).
    pub fn scope<F: std::future::Future>(
        self: &Arc<Self>,
        fut: F,
    ) -> impl std::future::Future<Output = F::Output> {
        TASK_COMPONENT.scope(Arc::clone(self), fut)
    }

    /// Makes this thread the node's (the container's thread that waits for it).
    pub fn enter(self: &Arc<Self>) {
        let c = Arc::clone(self);
        COMPONENT.with(|x| *x.borrow_mut() = Some(c));
    }
}

fn component() -> Option<Arc<Component>> {
    if let Ok(c) = TASK_COMPONENT.try_with(Arc::clone) {
        return Some(c);
    }
    // A record made while the thread ends (its locals going) is the process's.
    COMPONENT.try_with(|x| x.borrow().clone()).ok().flatten()
}

/// Writes `line` to the thread's node's output (composed) or stderr.
fn write_line(line: &str) {
    match component() {
        Some(c) => {
            if let Ok(mut o) = c.out.lock() {
                let _ = writeln!(o, "{line}");
                let _ = o.flush();
            }
        }
        None => {
            let _ = writeln!(std::io::stderr().lock(), "{line}");
        }
    }
}

/// The DDS stack's logger of a record's target (`rustdds`, `ros2_client`); `None` for flystand
/// code.
fn middleware_logger(target: &str) -> Option<&'static str> {
    ["rustdds", "ros2_client"].into_iter().find(|m| {
        target
            .strip_prefix(m)
            .is_some_and(|rest| rest.is_empty() || rest.starts_with("::"))
    })
}

/// Span lifecycle records of `tracing` (its `log` feature, which the foxglove crate enables for
/// the whole workspace, logs every span's creation, entry and exit under these targets): not
/// messages of anyone's, dropped (ros2-client's rosout span printed `rosout_raw;` twice for each
/// line a node logged).
fn is_tracing_span(target: &str) -> bool {
    target == "tracing::span" || target.starts_with("tracing::span::")
}

/// Middleware records known to be harmless here, dropped: rustdds reports every entity it cannot
/// remove once its event loop has stopped (each node's shutdown: an ERROR per topic), every
/// reader proxy that has only loopback locators (a loopback-only namespace; it falls back to
/// them), and the multicast groups it cannot leave on an interface that has none; ros2-client
/// that its spinner had already stopped when the node stopped it.
fn is_known_noise(msg: &str) -> bool {
    (msg.starts_with("Cannot remove ") && msg.contains("Disconnected"))
        || msg.starts_with("send_message_to_readers: No locators for RtpsReaderProxy")
        || (msg.starts_with("leave_multicast_group") && msg.contains("No such device"))
        || msg.starts_with("Cannot notify spin task to stop")
}

/// A secured writer's or reader's first send to an endpoint matched a moment before the
/// discovery thread registered its keys: that send fails and the reliable protocol resends it
/// once they are (rustdds logs it as an error). Counted, not shown.
fn is_startup_key_race(msg: &str) -> bool {
    let m = "Could not find a remote EndpointCryptoHandle";
    msg.starts_with(m) || (msg.starts_with("Failed to send message to") && msg.contains(m))
}

/// Middleware warnings and errors not shown so far (their logger's level is above them).
pub fn middleware_suppressed() -> u64 {
    SUPPRESSED.load(Ordering::Relaxed)
}

/// Whether a record of the DDS stack reports a security event: from its security modules, a
/// rejection (identity, permissions, handshake), an access control denial, or protected traffic
/// from an unsecured peer ignored. Transient start-up races it recovers from (keys that arrive
/// before their endpoint, "trying again later") are not events.
fn is_security_event(target: &str, msg: &str) -> bool {
    let security_module = ["rustdds::security", "rustdds::discovery::secure_discovery"]
        .iter()
        .any(|m| target.starts_with(m));
    if !security_module {
        return false;
    }
    let m = msg.to_ascii_lowercase();
    [
        "reject",
        "certificate",
        "did not pass",
        "not allowed",
        "failed to validate",
        "incompatible security",
        "ignoring message",
    ]
    .iter()
    .any(|k| m.contains(k))
        || (m.contains("validating") && m.contains("failed"))
        || (m.contains("handshake") && m.contains("failed"))
}

/// The DDS stack's security events so far: how many, and the last one's message.
pub fn security_events() -> (u64, Option<String>) {
    SECURITY
        .lock()
        .map(|s| (s.count, s.shown.last().cloned()))
        .unwrap_or((0, None))
}

/// Let the DDS stack's info records through to the logger, so its security events (most logged
/// at info) are seen. Called when a secured participant is built.
pub fn watch_security() {
    if log::max_level() < LevelFilter::Info {
        log::set_max_level(LevelFilter::Info);
    }
    WATCH_SECURITY.store(true, Ordering::Relaxed);
}

static WATCH_SECURITY: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Records a security event; returns the message to show if it is new.
fn note_security_event(msg: &str) -> Option<String> {
    let mut s = SECURITY.lock().ok()?;
    s.count += 1;
    if s.shown.iter().any(|m| m == msg) {
        return None;
    }
    if s.shown.len() >= SECURITY_SHOWN_MAX {
        s.shown.remove(0);
    }
    s.shown.push(msg.to_string());
    Some(msg.to_string())
}

/// Install the logger (idempotent): `name` tags every line until a node attaches its own name.
/// Default level `info`; `RUST_LOG=debug|info|warn|error` or `--log-level` change it.
pub fn init(name: &str, level: Option<LevelFilter>) {
    let env_level = std::env::var("RUST_LOG")
        .ok()
        .and_then(|s| s.parse::<LevelFilter>().ok());
    let level = level.or(env_level).unwrap_or(LevelFilter::Info);
    let logger = LOGGER.get_or_init(|| Logger {
        levels: Mutex::new(Levels {
            default: level,
            per_logger: Vec::new(),
        }),
        node: Mutex::new(name.to_string()),
        rosout: Mutex::new(None),
    });
    if let Some(c) = component() {
        if let (Ok(mut n), Ok(mut l)) = (c.node.lock(), c.levels.lock()) {
            *n = name.to_string();
            l.default = level;
        }
        let _ = log::set_logger(logger);
        log::set_max_level(log::max_level().max(level).max(min_level()));
        return;
    }
    let max = match logger.levels.lock() {
        Ok(mut l) => {
            l.default = level;
            l.max()
        }
        Err(_) => level,
    };
    // Fails only if another logger is installed; then that one stays in charge.
    let _ = log::set_logger(logger);
    // Middleware records below their level are counted, so they must reach the logger.
    log::set_max_level(max.max(min_level()));
}

/// The least verbose global level: middleware warnings are counted; with security watched its
/// info records are read for security events.
fn min_level() -> LevelFilter {
    if WATCH_SECURITY.load(Ordering::Relaxed) {
        LevelFilter::Info
    } else {
        LevelFilter::Warn
    }
}

/// Sets loggers' own levels (`--log-level NAME:=LEVEL`), after [`init`].
pub fn set_logger_levels(levels: &[(String, LevelFilter)]) {
    if let Some(c) = component() {
        if let Ok(mut l) = c.levels.lock() {
            l.per_logger = levels.to_vec();
            log::set_max_level(log::max_level().max(l.max()));
        }
        return;
    }
    let Some(logger) = LOGGER.get() else {
        return;
    };
    if let Ok(mut l) = logger.levels.lock() {
        l.per_logger = levels.to_vec();
        log::set_max_level(l.max().max(min_level()));
    }
}

/// Tag lines with `node` and forward flystand records to `/rosout` through `handle`.
pub(crate) fn attach(node: &str, handle: NodeLoggingHandle) {
    if let Some(c) = component() {
        if let (Ok(mut n), Ok(mut r)) = (c.node.lock(), c.rosout.lock()) {
            *n = node.to_string();
            *r = Some(handle);
        }
        return;
    }
    if let Some(l) = LOGGER.get() {
        if let Ok(mut n) = l.node.lock() {
            *n = node.to_string();
        }
        if let Ok(mut r) = l.rosout.lock() {
            *r = Some(handle);
        }
    }
}

fn unix_now_ns() -> i128 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i128)
        .unwrap_or(0)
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

impl Logger {
    /// The name records of this thread are logged under.
    fn node_name(&self, c: Option<&Component>) -> String {
        let n = match c {
            Some(c) => &c.node,
            None => &self.node,
        };
        n.lock().map(|n| n.clone()).unwrap_or_else(|_| "?".into())
    }
}

impl Log for Logger {
    fn enabled(&self, m: &Metadata) -> bool {
        if is_tracing_span(m.target()) {
            return false;
        }
        let middleware = middleware_logger(m.target());
        let c = component();
        let node;
        let name = match middleware {
            Some(n) => n,
            None => {
                node = self.node_name(c.as_deref());
                node.as_str()
            }
        };
        let levels = match &c {
            Some(c) => &c.levels,
            None => &self.levels,
        };
        let level = levels
            .lock()
            .map(|l| l.of(name, middleware.is_some()))
            .unwrap_or(LevelFilter::Info);
        m.level() <= level
    }

    fn log(&self, record: &Record) {
        if is_tracing_span(record.target()) {
            return;
        }
        let middleware = middleware_logger(record.target()).is_some();
        if middleware && WATCH_SECURITY.load(Ordering::Relaxed) {
            let msg = record.args().to_string();
            if is_security_event(record.target(), &msg) {
                if let Some(shown) = note_security_event(&msg) {
                    let node = self.node_name(component().as_deref());
                    let line = format_line(
                        log::Level::Warn,
                        unix_now_ns(),
                        &node,
                        &format!("SECURITY: ({}) {shown}", record.target()),
                    );
                    write_line(&line);
                }
                return;
            }
            // Only a secured participant has the race; the message is formatted once.
            if is_startup_key_race(&msg) {
                SUPPRESSED.fetch_add(1, Ordering::Relaxed);
                return;
            }
        }
        if !self.enabled(record.metadata()) {
            if middleware && record.level() <= log::Level::Warn {
                SUPPRESSED.fetch_add(1, Ordering::Relaxed);
            }
            return;
        }
        let now = unix_now_ns();
        let c = component();
        let node = self.node_name(c.as_deref());
        let msg = record.args().to_string();
        if middleware && is_known_noise(&msg) {
            return;
        }
        let shown = if middleware {
            format!("({}) {msg}", record.target())
        } else {
            msg.clone()
        };
        let line = format_line(record.level(), now, &node, &shown);
        write_line(&line);
        if middleware || IN_ROSOUT.with(Cell::get) {
            return;
        }
        let rosout = match &c {
            Some(c) => &c.rosout,
            None => &self.rosout,
        };
        let Ok(guard) = rosout.lock() else {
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
        let _ = std::io::stderr().flush();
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
        assert_eq!(middleware_logger("rustdds::rtps::writer"), Some("rustdds"));
        assert_eq!(middleware_logger("ros2_client::node"), Some("ros2_client"));
        assert_eq!(middleware_logger("rustdds_like::x"), None);
        assert_eq!(middleware_logger("fly_drive::shell"), None);
        assert!(is_tracing_span("tracing::span"));
        assert!(is_tracing_span("tracing::span::active"));
        assert!(!is_tracing_span("tracing_like::span"));
        assert!(!is_tracing_span("ros2_client::rosout"));
        assert!(is_known_noise(
            "Cannot remove Writer GUID {01} : TrySendError::Disconnected(..)"
        ));
        assert!(is_known_noise(
            "send_message_to_readers: No locators for RtpsReaderProxy { remote_reader_guid: x }"
        ));
        assert!(is_known_noise(
            "leave_multicast_group: Os { code: 19, kind: Uncategorized, message: \"No such device\" }"
        ));
        assert!(!is_known_noise("Cannot remove Writer GUID {01} : other"));
        assert!(!is_known_noise(
            "No multicast joins succeeded for group 239.255.0.1"
        ));
    }

    #[test]
    fn security_events_are_the_security_modules_rejections_and_denials() {
        let sd = "rustdds::discovery::secure_discovery";
        assert!(is_security_event(
            sd,
            "Failed to validate the identity of the remote participant GuidPrefix(01). Info: x"
        ));
        assert!(is_security_event(
            sd,
            "Access control check did not pass for authenticated participant G to publish to topic rt/fly/drive/command. Rejecting."
        ));
        assert!(is_security_event(
            sd,
            "Validating handshake reply message failed. Error: e. Remote guid prefix: G"
        ));
        assert!(is_security_event(
            sd,
            "Replying to a handshake request failed: Security exception: Certificate signature verification failure"
        ));
        assert!(!is_security_event(
            sd,
            "Validated identity of remote participant GuidPrefix(01)"
        ));
        assert!(!is_security_event(
            sd,
            "Failed to set remote writer GUID G crypto tokens. Storing them & trying again later."
        ));
        assert!(!is_security_event(
            "rustdds::rtps::writer",
            "Access control check did not pass. Rejecting."
        ));
        assert!(is_startup_key_race(
            "Could not find a remote EndpointCryptoHandle for the (local_endpoint_guid, proxy_guid) pair (a, b)"
        ));
        assert!(is_startup_key_race(
            "Failed to send message to readers. Encoding failed: SecurityError { msg: \"Could not find a remote EndpointCryptoHandle for x\" }"
        ));
        assert!(!is_startup_key_race(
            "Failed to send message to readers: Os error"
        ));
        assert_eq!(
            note_security_event("one rejection").as_deref(),
            Some("one rejection")
        );
        assert_eq!(note_security_event("one rejection"), None);
        let (n, last) = security_events();
        assert!(n >= 2);
        assert_eq!(last.as_deref(), Some("one rejection"));
    }

    #[test]
    fn each_logger_has_its_level_and_the_dds_stack_shows_errors_only_by_default() {
        let mut l = Levels {
            default: LevelFilter::Info,
            per_logger: vec![],
        };
        assert_eq!(l.of("fly_drive", false), LevelFilter::Info);
        assert_eq!(l.of("rustdds", true), LevelFilter::Error);
        l.default = LevelFilter::Debug;
        assert_eq!(l.of("rustdds", true), LevelFilter::Error);
        l.default = LevelFilter::Error;
        l.per_logger = vec![
            ("fly_drive".into(), LevelFilter::Debug),
            ("rustdds".into(), LevelFilter::Warn),
            ("fly_drive".into(), LevelFilter::Warn),
        ];
        assert_eq!(l.of("fly_drive", false), LevelFilter::Warn);
        assert_eq!(l.of("fly_plant", false), LevelFilter::Error);
        assert_eq!(l.of("rustdds", true), LevelFilter::Warn);
        assert_eq!(l.of("ros2_client", true), LevelFilter::Error);
        assert_eq!(l.max(), LevelFilter::Warn);
    }

    /// A log file of a test: what was written, shared.
    #[derive(Clone, Default)]
    struct Kept(Arc<Mutex<Vec<u8>>>);

    impl std::io::Write for Kept {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0
                .lock()
                .map_err(|_| std::io::ErrorKind::Other)?
                .extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn nodes_sharing_one_worker_each_log_to_their_own_file_from_every_task() {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .enable_all()
            .build()
            .unwrap();
        let files = [Kept::default(), Kept::default()];
        let tasks: Vec<_> = ["fly_plant", "fly_drive"]
            .iter()
            .zip(&files)
            .map(|(name, f)| {
                let c = Component::new(name, Box::new(f.clone()));
                let name = name.to_string();
                let _in = rt.enter();
                tokio::spawn(c.scope(async move {
                    for i in 0..20 {
                        // Interleaved with the other node's task on the one worker.
                        tokio::task::yield_now().await;
                        write_line(&format!("{name} {i}"));
                    }
                    // A task the node spawns logs as the node too.
                    let n = name.clone();
                    crate::exec::spawn(async move { write_line(&format!("{n} spawned")) })
                        .await
                        .unwrap();
                }))
            })
            .collect();
        rt.block_on(async {
            for t in tasks {
                t.await.unwrap();
            }
        });
        for (f, name) in files.iter().zip(["fly_plant", "fly_drive"]) {
            let text = String::from_utf8(f.0.lock().unwrap().clone()).unwrap();
            let lines: Vec<&str> = text.lines().collect();
            assert_eq!(lines.len(), 21, "{name}: {text}");
            assert!(lines.iter().all(|l| l.starts_with(name)), "{name}: {text}");
            assert_eq!(lines[20], format!("{name} spawned"));
        }
        assert!(
            Component::current().is_none(),
            "the test thread is no node's"
        );
    }
}
