//! Clean shutdown: a flag set by SIGINT/SIGTERM (or by code) that node loops await.

use std::sync::Arc;

use tokio::sync::watch;

/// A shared shutdown flag; clones observe the same flag.
#[derive(Clone, Debug)]
pub struct Shutdown {
    tx: Arc<watch::Sender<bool>>,
}

impl Default for Shutdown {
    fn default() -> Self {
        Self::new()
    }
}

impl Shutdown {
    /// A flag that only [`Shutdown::trigger`] sets.
    pub fn new() -> Shutdown {
        Shutdown {
            tx: Arc::new(watch::channel(false).0),
        }
    }

    /// A flag also set by SIGINT or SIGTERM, and when the DDS stack stops
    /// ([`crate::dds_health`]). Needs a running tokio runtime.
    pub fn on_signals() -> std::io::Result<Shutdown> {
        use tokio::signal::unix::{signal, SignalKind};
        let s = Shutdown::new();
        crate::dds_health::on_fault(s.clone());
        let mut int = signal(SignalKind::interrupt())?;
        let mut term = signal(SignalKind::terminate())?;
        let flag = s.clone();
        crate::exec::spawn(async move {
            let name = tokio::select! {
                _ = int.recv() => "SIGINT",
                _ = term.recv() => "SIGTERM",
            };
            log::info!("{name} received: shutting down");
            flag.trigger();
        });
        Ok(s)
    }

    /// Request shutdown.
    pub fn trigger(&self) {
        self.tx.send_replace(true);
    }

    /// Whether shutdown was requested.
    pub fn is_triggered(&self) -> bool {
        *self.tx.borrow()
    }

    /// Resolves once shutdown is requested (at once if it already was).
    pub async fn wait(&self) {
        let mut rx = self.tx.subscribe();
        // The sender lives in `self`, so `wait_for` cannot fail while we hold it.
        let _ = rx.wait_for(|t| *t).await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn wait_resolves_after_trigger_from_another_task() {
        let s = Shutdown::new();
        assert!(!s.is_triggered());
        let c = s.clone();
        let h = crate::exec::spawn(async move { c.wait().await });
        s.trigger();
        tokio::time::timeout(std::time::Duration::from_secs(5), h)
            .await
            .expect("wait() did not resolve")
            .expect("task failed");
        assert!(s.is_triggered());
        // Already triggered: resolves at once.
        tokio::time::timeout(std::time::Duration::from_secs(1), s.wait())
            .await
            .expect("second wait() did not resolve");
    }
}
