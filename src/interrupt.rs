//! Ctrl-C as a request to stop cleanly: the binary installs the handler ([`install_handler`], for
//! the commands that honour it), and the commands hand [`stop_flag`] down to the code that stops
//! cleanly (the pipeline runner's `RunOptions::stop`, a stage's `StageContext::stop`, a training
//! job's `JobRun::stop`); nothing below the commands reads it by itself. The trainer then writes a
//! checkpoint and returns, per-item stages start no new item (finished ones are in their ledger),
//! and the pipeline runner stops after the stage in progress; a second Ctrl-C exits at once with
//! status 130.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

/// The exit status of a process stopped by Ctrl-C (128 + SIGINT), as shells report it.
pub const INTERRUPTED_EXIT: u8 = 130;

/// The process-wide stop flag that Ctrl-C sets.
pub fn stop_flag() -> &'static AtomicBool {
    static FLAG: AtomicBool = AtomicBool::new(false);
    &FLAG
}

/// Makes Ctrl-C set [`stop_flag`] and say so on stderr; a second Ctrl-C exits at once (130).
/// Idempotent; if another handler is installed already, it is kept.
pub fn install_handler() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        let r = ctrlc::set_handler(|| {
            if stop_flag().swap(true, Ordering::SeqCst) {
                std::process::exit(i32::from(INTERRUPTED_EXIT));
            }
            eprintln!("\ninterrupt: finishing the work in progress and saving it (Ctrl-C again to abort)");
        });
        if let Err(e) = r {
            tracing::debug!("Ctrl-C handler not installed: {e}");
        }
    });
}
