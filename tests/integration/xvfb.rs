//! The `tamer-lab` window under Xvfb, one window at a time. `xvfb-run -a` picks a display
//! by looking for a free lock file, so two started together can pick the same one; and the
//! window tests time lavapipe's frames, which another window on the same two cores skews.

use std::process::{Command, Output};
use std::sync::{Mutex, MutexGuard};

static ONE_WINDOW: Mutex<()> = Mutex::new(());

/// Waits until no other test's window is open; the window may open while this is held.
pub fn one_window_at_a_time() -> MutexGuard<'static, ()> {
    // A test that failed while holding it has already reported; the display is free again.
    ONE_WINDOW
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// `tamer-lab` (its arguments still to add) in a fresh Xvfb screen of `size`, `WIDTHxHEIGHT`.
pub fn tamer_lab(size: &str) -> Command {
    let mut command = Command::new("xvfb-run");
    command
        .args(["-a", "-s", &format!("-screen 0 {size}x24")])
        .arg(env!("CARGO_BIN_EXE_tamer-lab"));
    command
}

/// Runs the window to its end; fails the test, with what it printed, unless it exits
/// cleanly. Call it while holding [`one_window_at_a_time`].
pub fn run_ok(command: &mut Command) -> Output {
    let output = command
        .output()
        .expect("xvfb-run runs (install the xvfb package: scripts/setup.sh)");
    assert!(
        output.status.success(),
        "tamer-lab failed: {}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    output
}
