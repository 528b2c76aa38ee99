//! Stopping a run from outside: the command line asks on Ctrl-C, every driver checks after
//! each update.

use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

/// Asks every running training loop to stop after its current update, write a checkpoint and
/// return (the command line calls this on Ctrl-C).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Whether [`request_stop`] was called.
pub fn stop_requested() -> bool {
    STOP.load(Ordering::SeqCst)
}
