//! Helpers shared by the fuzz tests: the case count and hang guard every property runs
//! under, and (in `mutate`) the edits of protocol and script files.

pub mod mutate;

use proptest::prelude::ProptestConfig;

/// Runs the `PROPTEST_*`-configured proptest with `cases` cases unless `PROPTEST_CASES`
/// is set; a failure prints its minimal case (kept as a regular test) and writes no file.
pub fn config(cases: u32) -> ProptestConfig {
    let mut config = ProptestConfig::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        config.cases = cases;
    }
    config.max_shrink_iters = 512;
    config.failure_persistence = None;
    config
}

/// Runs `f` on a thread of its own and fails (rather than hang the suite) if it takes
/// longer than 30 s; a panic in `f` is passed on.
pub fn bounded<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    let handle = std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(std::time::Duration::from_secs(30)) {
        Ok(value) => value,
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => match handle.join() {
            Err(panic) => std::panic::resume_unwind(panic),
            Ok(()) => unreachable!("the thread sends before it ends"),
        },
        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
            panic!("the reader or loader did not return within 30 s")
        }
    }
}
