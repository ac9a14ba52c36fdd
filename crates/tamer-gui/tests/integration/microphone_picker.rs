//! The start screen's microphone picker, driven through egui's input: it lists the input
//! devices the audio system reports, a pick reopens the microphone on that device and is
//! saved to the machine's settings, and the next window starts on the saved device.
//!
//! Uses ALSA's `null` capture device, which every ALSA configuration defines (it delivers
//! silence), so the test needs no sound card; tests/integration/live_microphone.rs picks a real sound
//! server's device.

use crate::common;

use common::sync;
use egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use std::path::Path;
use std::sync::Arc;
use tamer_gui::scene::SceneTarget;
use tamer_gui::worker::MicState;
use tamer_gui::{AppConfig, GuiApp, MachineSettings, ManualClock, Worker, WorkerConfig};
use tamer_models::ModelsDir;
use tamer_speech::TranscriberConfig;

const NULL_DEVICE: &str = "alsa:null";

/// The app with the microphone on (`device` opened first), remembering picks in `settings`.
fn harness(data: &Path, settings: &Path, device: Option<String>) -> Harness<'static, GuiApp> {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let worker = Worker::spawn(WorkerConfig {
        clock: Arc::new(ManualClock::starting_at(0.0)),
        models: ModelsDir::resolve(None),
        build: tamer_study::Build::library(),
        microphone: true,
        microphone_device: device,
        speech: false,
        transcriber: TranscriberConfig::default(),
        repaint: None,
        markers: None,
    });
    let app = GuiApp::new(
        AppConfig {
            protocol_dir: repo.join("study_protocols"),
            protocol: Some(repo.join("study_protocols/demo.json")),
            data_dir: data.to_owned(),
            models: ModelsDir::resolve(None),
            test_recording: None,
            settings: Some(settings.to_owned()),
            settings_error: None,
            target: SceneTarget::egui_default(wgpu::TextureFormat::Rgba8Unorm),
        },
        worker,
    );
    Harness::builder()
        .with_size(egui::vec2(1280.0, 720.0))
        .build_ui_state(|ui, app: &mut GuiApp| app.ui(ui), app)
}

/// The device name the microphone picker shows.
fn picker_shows(h: &Harness<'static, GuiApp>) -> String {
    let picker = h.get_by_role_and_label(Role::ComboBox, "Microphone");
    picker
        .accesskit_node()
        .value()
        .unwrap_or_default()
        .to_owned()
}

#[test]
fn a_picked_microphone_is_opened_saved_and_reopened_next_time() {
    let dir = tempfile::tempdir().unwrap();
    let settings = dir.path().join("config/gui.json");
    let mut h = harness(&dir.path().join("data"), &settings, None);
    let before = sync(&mut h);
    let null = before
        .input_devices
        .iter()
        .find(|d| d.id == NULL_DEVICE)
        .unwrap_or_else(|| panic!("ALSA lists its null device: {:?}", before.input_devices))
        .clone();
    assert_eq!(before.microphone_device, None, "the default until picked");
    assert!(!settings.exists(), "nothing saved before a pick");

    // Open the picker (labelled "Microphone") and choose the null device by its name.
    assert_eq!(picker_shows(&h), "System default");
    h.get_by_role_and_label(Role::ComboBox, "Microphone")
        .click();
    h.run_steps(2);
    h.get_by_label(&null.name).click();
    h.run_steps(2);
    let after = sync(&mut h);
    assert_eq!(after.microphone_device.as_deref(), Some(NULL_DEVICE));
    assert_eq!(
        after.mic,
        MicState::Live {
            device: null.name.clone()
        },
        "the microphone reopened on the picked device"
    );
    assert_eq!(
        MachineSettings::load(&settings)
            .unwrap()
            .microphone
            .as_deref(),
        Some(NULL_DEVICE),
        "the pick is saved in {}",
        settings.display()
    );

    // The next window, started on the saved pick, opens that device and shows it picked.
    drop(h);
    let saved = MachineSettings::load(&settings).unwrap().microphone;
    let mut next = harness(&dir.path().join("data"), &settings, saved);
    let published = sync(&mut next);
    assert_eq!(
        published.mic,
        MicState::Live {
            device: null.name.clone()
        }
    );
    assert_eq!(
        picker_shows(&next),
        null.name,
        "the picker shows the saved device"
    );
}
