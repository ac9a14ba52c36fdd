//! Shared set-up: the real app and worker on a virtual clock, inside an egui_kittest harness.

use egui_kittest::Harness;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use tamer_gui::scene::SceneTarget;
use tamer_gui::{AppConfig, Command, GuiApp, ManualClock, Published, Worker, WorkerConfig};
use tamer_models::ModelsDir;
use tamer_speech::TranscriberConfig;

/// The repository root (protocols and audio fixtures live there).
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The app on `protocol` with a virtual clock at 0, no microphone, speech if asked.
pub fn harness(
    protocol: &Path,
    data: &Path,
    speech: bool,
) -> (Harness<'static, GuiApp>, Arc<ManualClock>) {
    let clock = Arc::new(ManualClock::starting_at(0.0));
    let worker = Worker::spawn(WorkerConfig {
        clock: clock.clone(),
        models: ModelsDir::resolve(None),
        build: tamer_study::Build::library(),
        microphone: false,
        microphone_device: None,
        speech,
        transcriber: TranscriberConfig::default(),
        repaint: None,
        markers: None,
    });
    let app = GuiApp::new(
        AppConfig {
            protocol_dir: protocol.parent().unwrap().to_owned(),
            protocol: Some(protocol.to_owned()),
            data_dir: data.to_owned(),
            models: ModelsDir::resolve(None),
            test_recording: None,
            settings: None,
            settings_error: None,
            target: SceneTarget::egui_default(wgpu::TextureFormat::Rgba8Unorm),
        },
        worker,
    );
    let harness = Harness::builder()
        .with_size(egui::vec2(1280.0, 720.0))
        .build_ui_state(|ui, app: &mut GuiApp| app.ui(ui), app);
    (harness, clock)
}

/// Lets the worker handle everything sent so far, then draws two frames with its state.
pub fn sync(h: &mut Harness<'static, GuiApp>) -> Arc<Published> {
    let seq = h.state_mut().worker_mut().send(Command::Tick);
    let published = h
        .state()
        .worker()
        .wait_for(seq, Duration::from_secs(30))
        .expect("the worker answered within 30 s");
    h.run_steps(2);
    published
}

/// Moves the virtual clock and lets the engine catch up.
pub fn advance(h: &mut Harness<'static, GuiApp>, clock: &ManualClock, seconds: f64) {
    clock.advance(seconds);
    sync(h);
}

/// Clicks the widget labelled `label` (through egui's pointer input) and lets the worker
/// handle what the click sent.
pub fn click(h: &mut Harness<'static, GuiApp>, label: &str) -> Arc<Published> {
    use egui_kittest::kittest::Queryable;
    h.get_by_label(label).click();
    h.run_steps(2);
    sync(h)
}

/// Whether some widget's label contains `text`.
pub fn shows(h: &Harness<'static, GuiApp>, text: &str) -> bool {
    use egui_kittest::kittest::Queryable;
    h.query_all_by_label_contains(text).next().is_some()
}

/// Presses `key` (through egui's input) and lets the worker handle it.
pub fn press(h: &mut Harness<'static, GuiApp>, key: egui::Key) {
    h.key_press(key);
    h.run_steps(1);
    sync(h);
}

/// The demo session driven to the first condition's training with feedback on the way:
/// a few seconds on each text screen, keys at known times in practice (which ends after its one 20 s episode) and in the
/// deep-tamer block, whose first episode then completes. Returns the log.
pub fn scripted_demo_session(h: &mut Harness<'static, GuiApp>, clock: &ManualClock) -> PathBuf {
    use egui::Key::{ArrowDown, ArrowUp, PageDown, PageUp};
    // A few seconds on each text screen, as a reader takes.
    click(h, "Start session");
    advance(h, clock, 2.0);
    click(h, "I agree: continue");
    advance(h, clock, 2.0);
    click(h, "Continue");
    assert!(shows(h, "Practice (Teaching with keys)"));
    for (wait, key) in [
        (1.0, ArrowUp),
        (2.0, PageDown),
        (2.0, ArrowUp),
        (3.0, ArrowDown),
        (3.0, PageUp),
    ] {
        advance(h, clock, wait);
        press(h, key);
    }
    advance(h, clock, 12.0);
    assert!(shows(h, "Next: Teaching with keys"), "practice ended");
    advance(h, clock, 3.0);
    click(h, "Continue");
    for (wait, key) in [(1.0, ArrowUp), (1.5, ArrowUp), (2.0, ArrowDown)] {
        advance(h, clock, wait);
        press(h, key);
    }
    advance(h, clock, 20.0);
    h.state().published().session.clone().unwrap().log_path
}
