//! Where a node's tasks run. A node process has its own tokio runtime; nodes composed into one
//! process (`fly_container`, docs/composition.md) share the process's runtime, as
//! rclcpp_components' container runs its components on one executor: a message handed from one
//! node to another then wakes a task on the same worker threads, not a thread of another
//! runtime.
//!
//! The runtime is shared only once [`share`] was called (the container does, at start). Tasks a
//! node spawns through [`spawn`] log as the node ([`crate::logging::Component`]).

use std::{future::Future, sync::OnceLock};

use tokio::{runtime::Handle, task::JoinHandle};

static SHARED: OnceLock<Handle> = OnceLock::new();

/// Runs every node of this process (and whatever else asks [`shared`]) on `rt`'s workers.
pub fn share(rt: Handle) {
    let _ = SHARED.set(rt);
}

/// The process's shared runtime, if it has one.
pub fn shared() -> Option<Handle> {
    SHARED.get().cloned()
}

/// Spawns `fut` on the current runtime; in a composed node it logs as that node.
pub fn spawn<F>(fut: F) -> JoinHandle<F::Output>
where
    F: Future + Send + 'static,
    F::Output: Send + 'static,
{
    match crate::logging::Component::current() {
        Some(c) => tokio::spawn(c.scope(fut)),
        None => tokio::spawn(fut),
    }
}

/// Runs `fut` to its end on the shared runtime (logging as this thread's node, if any) and
/// waits for it on this thread; `Err(fut)` back when the process has no shared runtime. A panic
/// in `fut` is resumed here.
pub fn run_shared<F>(fut: F) -> Result<F::Output, F>
where
    F: Future + Send + 'static,
    F::Output: Send + 'static,
{
    let Some(rt) = shared() else {
        return Err(fut);
    };
    let task = {
        let _in = rt.enter();
        spawn(fut)
    };
    Ok(match rt.block_on(task) {
        Ok(v) => v,
        Err(e) if e.is_panic() => std::panic::resume_unwind(e.into_panic()),
        // Cancelled: only when the runtime shuts down, i.e. the process ends.
        Err(e) => std::panic::panic_any(e.to_string()),
    })
}

/// Runs the blocking `f` (waiting for a thread, acknowledgements, ...) from wherever it is
/// called: on a worker of a multi-threaded runtime it first hands the worker's other tasks to
/// another thread (`block_in_place`), so a task `f` waits for (a composed node asked to stop)
/// cannot be stuck behind it on this worker; elsewhere it simply blocks.
pub fn blocking<R>(f: impl FnOnce() -> R) -> R {
    match Handle::try_current().map(|h| h.runtime_flavor()) {
        Ok(tokio::runtime::RuntimeFlavor::MultiThread) => tokio::task::block_in_place(f),
        _ => f(),
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    #[test]
    fn a_task_that_waits_for_another_through_blocking_does_not_hold_it_on_its_worker() {
        // One worker: a task that blocks it while waiting for a task it woke (the experiment
        // unloading a composed node) would wait forever without `blocking`.
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(1)
                .enable_all()
                .build()
                .unwrap();
            let r = rt.block_on(async {
                tokio::spawn(async {
                    let (tx, rx) = std::sync::mpsc::channel();
                    let (go_tx, go_rx) = tokio::sync::oneshot::channel::<()>();
                    // The woken task lands on this worker (tokio runs it next here).
                    tokio::spawn(async move {
                        let _ = go_rx.await;
                        let _ = tx.send(7);
                    });
                    tokio::task::yield_now().await;
                    let _ = go_tx.send(());
                    super::blocking(|| rx.recv_timeout(Duration::from_secs(20)))
                })
                .await
            });
            let _ = done_tx.send(r.ok().and_then(|r| r.ok()));
        });
        let got = done_rx.recv_timeout(Duration::from_secs(30));
        assert_eq!(got, Ok(Some(7)));
    }

    #[test]
    fn without_a_shared_runtime_run_shared_leaves_it_to_the_caller() {
        assert!(super::shared().is_none());
        assert!(super::run_shared(async { 1 }).is_err());
    }
}
