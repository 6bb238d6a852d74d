//! SIGINT, SIGTERM and SIGHUP: the first asks the running command to stop
//! (renders stop starting frames and remove their partial folder, sweeps
//! keep their complete points), a second exits at once. One handler per
//! process, whichever command installs it.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

/// Exit status after an interrupt (128 + SIGINT, as shells report it).
pub const EXIT_INTERRUPTED: u8 = 130;

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// The flag the handler sets, installing the handler on the first call;
/// `what` is printed when the first signal arrives (what the command does
/// about it).
pub fn flag(what: &'static str) -> Arc<AtomicBool> {
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        let _ = ctrlc::set_handler(move || {
            if f.swap(true, Ordering::SeqCst) {
                std::process::exit(EXIT_INTERRUPTED.into());
            }
            eprintln!("\ninterrupted: {what} (again to quit at once)");
        });
        flag
    })
    .clone()
}
