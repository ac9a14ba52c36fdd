//! The diagnostics file of a session: tamer-lab's own `tracing` messages and the `log`
//! crate's (wgpu and winit use it) reach it, start-up messages head it, the graphics stack's
//! chatter below warnings stays out, and nothing reaches it once its session is over.
//! One test, because the subscriber is installed once per process.

use std::path::Path;

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn a_session_file_gets_startup_session_and_library_messages_and_nothing_after() {
    tamer_logging::init().expect("the first subscriber installs");
    assert!(tamer_logging::init().is_err(), "a second one is refused");
    let dir = tempfile::tempdir().unwrap();

    tracing::info!("adapter chosen at start-up");
    log::warn!(target: "wgpu_core", "a start-up warning from wgpu");
    let guard = tamer_logging::attach_session_log(dir.path()).unwrap();
    assert_eq!(guard.path(), dir.path().join(tamer_logging::LOG_FILE));
    tracing::warn!(stage = 3, "speech thread restarted");
    log::warn!(target: "winit", "window lost focus");
    log::info!(target: "wgpu_core", "created a buffer");
    drop(guard);
    tracing::info!("between sessions");

    let text = read(&dir.path().join(tamer_logging::LOG_FILE));
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[0],
        "--- logged at program start, before this session ---"
    );
    let at = |needle: &str| lines.iter().position(|l| l.contains(needle));
    let session = at("--- session ---").expect("the session's own part");
    assert!(
        at("adapter chosen at start-up").unwrap() < session,
        "{text}"
    );
    assert!(
        at("a start-up warning from wgpu").unwrap() < session,
        "{text}"
    );
    let restarted = at("speech thread restarted").unwrap();
    assert!(
        restarted > session && lines[restarted].contains("stage=3"),
        "{text}"
    );
    assert!(lines[restarted].contains("WARN"), "{text}");
    assert!(at("window lost focus").unwrap() > session, "{text}");
    assert_eq!(
        at("created a buffer"),
        None,
        "wgpu's info level stays out: {text}"
    );
    assert_eq!(at("between sessions"), None, "{text}");
    assert_eq!(lines.len(), 6, "{text}");

    // A resumed session appends to the same file, headed by the start-up messages again.
    let again = tamer_logging::attach_session_log(dir.path()).unwrap();
    tracing::info!("resumed");
    drop(again);
    let text = read(&dir.path().join(tamer_logging::LOG_FILE));
    assert_eq!(
        text.matches("adapter chosen at start-up").count(),
        2,
        "{text}"
    );
    assert_eq!(
        text.lines().last().map(|l| l.contains("resumed")),
        Some(true),
        "{text}"
    );
    assert!(!text.contains("between sessions"), "{text}");
}
