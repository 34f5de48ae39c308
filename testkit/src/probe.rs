//! A topic probe: a ros2-client subscription in a background thread that stores every message,
//! so a test can wait on a condition over what has arrived.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use futures::StreamExt;
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, QosProfile,
};

/// A ros2-client node (no rosout) named `<prefix>_<pid>` in DDS domain `domain_id`, for test peers.
pub fn test_node(domain_id: u16, prefix: &str) -> (Context, ros2_client::Node) {
    let ctx =
        Context::with_options(ContextOptions::new().domain_id(domain_id)).expect("DDS context");
    let node = ctx
        .new_node(
            NodeName::new("/", &format!("{prefix}_{}", std::process::id())).expect("node name"),
            NodeOptions::new().enable_rosout(false),
        )
        .expect("node");
    (ctx, node)
}

/// An absolute ROS topic name split into namespace and base name (`/fly/x` -> `/fly`, `x`).
pub fn split_topic(topic: &str) -> (String, String) {
    match topic.rsplit_once('/') {
        Some(("", b)) => ("/".to_string(), b.to_string()),
        Some((n, b)) => (n.to_string(), b.to_string()),
        None => ("/".to_string(), topic.to_string()),
    }
}

/// Messages received on one topic, with their receive instants.
pub struct Probe<T> {
    pub topic: String,
    msgs: Arc<Mutex<Vec<(Instant, T)>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl<T: serde::de::DeserializeOwned + Send + 'static> Probe<T> {
    /// Subscribes (reliable, volatile, keep-last 1000: matches every flystand writer) to `topic`
    /// (absolute ROS name, e.g. `/fly/wing_angle`) of type `pkg/msg/type_name`.
    pub fn new(domain_id: u16, topic: &str, pkg: &str, type_name: &str) -> Probe<T> {
        let msgs = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let (m, s) = (msgs.clone(), stop.clone());
        let (topic_s, pkg_s, ty_s) = (topic.to_string(), pkg.to_string(), type_name.to_string());
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .expect("tokio runtime");
            rt.block_on(async move {
                let (_ctx, mut node) = test_node(domain_id, "probe");
                let (ns, base) = split_topic(&topic_s);
                let qos = QosProfile::subscription_default()
                    .reliability_reliable(ros2_client::qos::WhenFull::DEFAULT)
                    .history(ros2_client::qos::History::KeepLast { depth: 1000 });
                let t = node
                    .create_topic(
                        &Name::new(&ns, &base).expect("topic name"),
                        MessageTypeName::new(&pkg_s, &ty_s),
                        &qos,
                    )
                    .expect("topic");
                let sub = node
                    .create_subscription::<T>(&t, Some(qos))
                    .expect("subscription");
                let spinner = node.spinner().expect("spinner");
                tokio::spawn(spinner.spin());
                let _ = ready_tx.send(());
                let mut stream = std::pin::pin!(sub.async_stream());
                while !s.load(Ordering::Relaxed) {
                    let next = tokio::time::timeout(Duration::from_millis(50), stream.next()).await;
                    if let Ok(Some(Ok((msg, _info)))) = next {
                        m.lock().expect("probe lock").push((Instant::now(), msg));
                    }
                }
            });
        });
        ready_rx
            .recv_timeout(Duration::from_secs(10))
            .expect("probe did not start");
        Probe {
            topic: topic.to_string(),
            msgs,
            stop,
            thread: Some(thread),
        }
    }

    /// Number of messages received so far.
    pub fn count(&self) -> usize {
        self.msgs.lock().expect("probe lock").len()
    }

    /// Runs `f` over the messages received so far.
    pub fn with<R>(&self, f: impl FnOnce(&[(Instant, T)]) -> R) -> R {
        f(&self.msgs.lock().expect("probe lock"))
    }

    /// Waits until `pred` holds over the messages received so far.
    pub fn wait_for(
        &self,
        timeout: Duration,
        what: &str,
        mut pred: impl FnMut(&[(Instant, T)]) -> bool,
    ) -> Result<Duration, String> {
        let what = format!("{what} on {}", self.topic);
        crate::wait_until(timeout, &what, || self.with(&mut pred))
    }

    /// Forgets the messages received so far.
    pub fn clear(&self) {
        self.msgs.lock().expect("probe lock").clear();
    }
}

impl<T> Drop for Probe<T> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
