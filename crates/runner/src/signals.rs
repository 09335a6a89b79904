//! The process's one stop request: SIGTERM and SIGINT (a Slurm preemption
//! warning, Ctrl-C), and for a point of a local sweep the end of its
//! standard input (the sweep closes it to pass a signal on, and the kernel
//! closes it when the sweep dies, even by `kill -9`), so that no point
//! runs on as an orphan. A first request asks for a checkpoint and a clean
//! stop; a second signal ends the process at once.

use std::sync::atomic::AtomicBool;
use std::sync::{Arc, OnceLock};

// The environment variable that tells `ipp sweep point` that its standard
// input is its sweep's pipe (set by the pool that spawns it).
use ipp_experiment::sweep::pool::STOP_ON_EOF;

static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// The stop flag, its handlers registered on first use.
pub fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    if let Some(s) = STOP.get() {
        return Ok(s.clone());
    }
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register_conditional_shutdown(sig, 1, stop.clone())?;
        signal_hook::flag::register(sig, stop.clone())?;
    }
    if std::env::var_os(STOP_ON_EOF).is_some_and(|v| v == "1") {
        let s = stop.clone();
        std::thread::spawn(move || {
            // Whatever is read is discarded; only the end matters.
            let _ = std::io::copy(&mut std::io::stdin().lock(), &mut std::io::sink());
            s.store(true, std::sync::atomic::Ordering::Relaxed);
        });
    }
    Ok(STOP.get_or_init(|| stop).clone())
}
