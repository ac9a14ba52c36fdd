//! The start screen, for the experimenter: protocol, participant, condition order, the
//! device check (the microphone picker and meter, speech, models) and the start and resume
//! buttons.

use super::{keys_grid, mic_line};
use crate::settings::MachineSettings;
use crate::worker::{Command, Published, SpeechState, StartRequest};
use egui::{Color32, Ui};
use std::path::{Path, PathBuf};
use tamer_models::ModelsDir;
use tamer_study::{NO_WORDS, Protocol, log_path, participant_id, participant_number};

/// A protocol file found in the protocols folder, loaded or with the reason it would not load.
pub struct ProtocolEntry {
    /// The file.
    pub path: PathBuf,
    /// The protocol, or the loader's message (naming the file and field).
    pub protocol: Result<Protocol, String>,
}

/// Lists `dir`'s `*.json` protocols, each loaded on its own so one bad file does not hide
/// the others.
pub fn find_protocols(dir: &Path) -> Vec<ProtocolEntry> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e == "json"))
        .collect();
    paths.sort();
    paths
        .into_iter()
        .map(|path| ProtocolEntry {
            protocol: Protocol::load(&path).map_err(|e| crate::error_text(&e)),
            path,
        })
        .collect()
}

/// Which model files are missing, checked once at start (presence only; `tamer-lab models
/// status` verifies the checksums).
pub fn missing_models(models: &ModelsDir) -> Vec<PathBuf> {
    let encoder = models.encoder_dir();
    [
        models.manifest(),
        models.whisper_ggml(),
        encoder.join("config.json"),
        encoder.join("model.safetensors"),
        encoder.join("tokenizer.json"),
    ]
    .into_iter()
    .filter(|p| !p.is_file())
    .collect()
}

/// The start screen's choices between frames.
pub struct StartScreen {
    protocols: Vec<ProtocolEntry>,
    selected: usize,
    /// The participant id being typed.
    pub participant: String,
    data_dir: PathBuf,
    models: ModelsDir,
    missing_models: Vec<PathBuf>,
    test_recording: Option<PathBuf>,
    /// Where a microphone pick is remembered (`None`: not remembered).
    settings: Option<PathBuf>,
    /// Why the settings could not be read or saved, shown under the device check.
    settings_error: Option<String>,
}

impl StartScreen {
    /// The screen on `protocol_dir`'s protocols, `protocol` selected, the first free id typed;
    /// microphone picks are saved to `settings` (see [`crate::settings`]), and
    /// `settings_error` says why the saved ones could not be read.
    pub fn new(
        protocol_dir: &Path,
        protocol: Option<&Path>,
        data_dir: PathBuf,
        models: ModelsDir,
        test_recording: Option<PathBuf>,
        settings: Option<PathBuf>,
        settings_error: Option<String>,
    ) -> Self {
        let protocols = find_protocols(protocol_dir);
        let wanted = protocol.and_then(|p| std::fs::canonicalize(p).ok());
        let selected = protocols
            .iter()
            .position(|e| std::fs::canonicalize(&e.path).ok() == wanted)
            .unwrap_or(0);
        let mut screen = Self {
            protocols,
            selected,
            participant: String::new(),
            data_dir,
            missing_models: missing_models(&models),
            models,
            test_recording,
            settings,
            settings_error,
        };
        screen.participant = screen.next_free_participant();
        screen
    }

    fn protocol(&self) -> Option<&Protocol> {
        self.protocols
            .get(self.selected)
            .and_then(|e| e.protocol.as_ref().ok())
    }

    /// The first `P##` without a log for the selected protocol.
    pub fn next_free_participant(&self) -> String {
        let Some(p) = self.protocol() else {
            return participant_id(1);
        };
        (1..)
            .map(participant_id)
            .find(|id| !log_path(&self.data_dir, &p.id, id).exists())
            .expect("some id is free")
    }

    /// The request that starts (or resumes) the typed participant on the selected protocol.
    pub fn start_request(&self, resume: bool) -> Option<Command> {
        let entry = self.protocols.get(self.selected)?;
        Some(Command::Start(StartRequest {
            protocol: entry.path.clone(),
            participant: self.participant.trim().to_owned(),
            data_dir: self.data_dir.clone(),
            resume,
        }))
    }

    /// Draws the screen; returns a start request or the device check's test recording.
    pub fn ui(&mut self, ui: &mut Ui, last: &Published) -> Option<Command> {
        let mut out = None;
        egui::CentralPanel::default().show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.heading("tamer-lab: start a session");
                ui.label(
                    "For the experimenter. Choose the protocol and the participant, check \
                     the devices, then start.",
                );
                ui.add_space(8.0);
                ui.columns(2, |cols| {
                    let setup = self.session_setup(&mut cols[0], last);
                    let check = self.device_check(&mut cols[1], last);
                    out = setup.or(check);
                });
            });
        });
        out
    }

    fn session_setup(&mut self, ui: &mut Ui, last: &Published) -> Option<Command> {
        ui.group(|ui| {
            let protocol_label = ui.strong("Protocol");
            let names: Vec<String> = self
                .protocols
                .iter()
                .map(|e| {
                    let file = e.path.file_name().unwrap_or_default().to_string_lossy();
                    match &e.protocol {
                        Ok(p) => format!("{file}: {}", p.title),
                        Err(_) => format!("{file} (does not load)"),
                    }
                })
                .collect();
            let before = self.selected;
            egui::ComboBox::from_id_salt("protocol")
                .width(ui.available_width())
                .selected_text(names.get(self.selected).cloned().unwrap_or_default())
                .show_ui(ui, |ui| {
                    for (i, name) in names.iter().enumerate() {
                        ui.selectable_value(&mut self.selected, i, name);
                    }
                })
                .response
                .labelled_by(protocol_label.id);
            if before != self.selected {
                self.participant = self.next_free_participant();
            }
            if self.protocols.is_empty() {
                ui.colored_label(
                    Color32::RED,
                    "No protocol files (*.json) in the protocols folder.",
                );
            }
            if let Some(Err(e)) = self.protocols.get(self.selected).map(|e| &e.protocol) {
                ui.colored_label(Color32::RED, e);
            }
            ui.add_space(6.0);
            ui.strong("Participant");
            ui.horizontal(|ui| {
                let id_label = ui.label("Participant ID:");
                ui.add(egui::TextEdit::singleline(&mut self.participant).desired_width(120.0))
                    .labelled_by(id_label.id);
                if ui.button("Generate").clicked() {
                    self.participant = self.next_free_participant();
                }
            });
            let number = participant_number(&self.participant);
            let protocol = self.protocol().cloned()?;
            match &number {
                Ok(n) => {
                    let order: Vec<&str> = protocol.order_for(*n).iter().map(|c| c.id()).collect();
                    ui.label(format!(
                        "Condition order for {}: {}",
                        self.participant,
                        order.join(" -> ")
                    ));
                }
                Err(e) => {
                    ui.colored_label(Color32::RED, e.to_string());
                }
            }
            let exists = log_path(&self.data_dir, &protocol.id, &self.participant).exists();
            ui.add_space(6.0);
            let mut out = None;
            ui.horizontal(|ui| {
                let start = ui.add_enabled(
                    number.is_ok() && !exists,
                    egui::Button::new("Start session"),
                );
                if start.clicked() {
                    out = self.start_request(false);
                }
                let resume = ui.add_enabled(
                    number.is_ok() && exists,
                    egui::Button::new("Resume session"),
                );
                if resume.clicked() {
                    out = self.start_request(true);
                }
            });
            if exists {
                ui.label(format!(
                    "{} already has a log: resume it, or generate a new ID.",
                    self.participant
                ));
            }
            ui.label(format!("Logs: {}", self.data_dir.display()));
            if let Some(e) = &last.error {
                ui.colored_label(Color32::RED, e);
            }
            ui.add_space(6.0);
            ui.collapsing("Planned orders (first 8 participants)", |ui| {
                egui::Grid::new("plan").striped(true).show(ui, |ui| {
                    for row in protocol.plan(8) {
                        ui.label(&row.participant);
                        let order: Vec<&str> = row.order.iter().map(|c| c.id()).collect();
                        ui.label(order.join(" -> "));
                        ui.end_row();
                    }
                });
            });
            ui.add_space(6.0);
            ui.strong("Keyboard");
            keys_grid(ui, "start-keys", &protocol.keys, protocol.microphone);
            out
        })
        .inner
    }

    /// The input devices the worker listed, the picked one selected; a new pick is saved to
    /// the machine's settings and returned for the worker to reopen the microphone.
    fn microphone_picker(
        &mut self,
        ui: &mut Ui,
        last: &Published,
        label: egui::Id,
    ) -> Option<Command> {
        if last.input_devices.is_empty() {
            return None;
        }
        let name_of = |id: &Option<String>| match id {
            None => "System default".to_owned(),
            Some(id) => last
                .input_devices
                .iter()
                .find(|d| &d.id == id)
                .map_or_else(|| format!("{id} (not connected)"), |d| d.name.clone()),
        };
        let mut picked = last.microphone_device.clone();
        egui::ComboBox::from_id_salt("microphone")
            .width(ui.available_width())
            .selected_text(name_of(&picked))
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut picked, None, name_of(&None));
                for device in &last.input_devices {
                    ui.selectable_value(&mut picked, Some(device.id.clone()), &device.name)
                        .on_hover_text(&device.id);
                }
            })
            .response
            .labelled_by(label);
        if picked == last.microphone_device {
            return None;
        }
        if let Some(path) = &self.settings {
            let settings = MachineSettings {
                microphone: picked.clone(),
            };
            self.settings_error = settings.save(path).err();
        }
        Some(Command::ChooseMicrophone(picked))
    }

    fn device_check(&mut self, ui: &mut Ui, last: &Published) -> Option<Command> {
        ui.group(|ui| {
            let mut out = None;
            let mic_label = ui.strong("Microphone");
            out = out.or(self.microphone_picker(ui, last, mic_label.id));
            mic_line(ui, last);
            ui.add_space(6.0);
            ui.strong("Speech");
            match &last.speech {
                SpeechState::Off => ui.label("Speech recognition is off."),
                SpeechState::Loading => ui.label("Loading the speech models..."),
                SpeechState::Ready => ui.label("Ready: say something to test it."),
                SpeechState::Unavailable(why) => ui.colored_label(Color32::RED, why),
            };
            if let Some(path) = &self.test_recording {
                let label = format!(
                    "Play test recording ({})",
                    path.file_name().unwrap_or_default().to_string_lossy()
                );
                if ui.button(label).clicked() {
                    out = Some(Command::PlayRecording(path.clone()));
                }
            }
            heard_line(ui, last);
            if let Some(e) = &self.settings_error {
                ui.colored_label(Color32::from_rgb(200, 120, 0), e);
            }
            ui.add_space(6.0);
            ui.strong("Models");
            ui.label(format!("Folder: {}", self.models.root().display()));
            if self.missing_models.is_empty() {
                ui.label("Installed.");
            } else {
                ui.colored_label(
                    Color32::RED,
                    format!(
                        "Missing: {}",
                        self.missing_models
                            .iter()
                            .map(|p| p.display().to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                );
                ui.label("Install them with:");
                ui.code("tamer-lab models install");
            }
            out
        })
        .inner
    }
}

/// What the device check last heard: transcript, score and the time it took.
fn heard_line(ui: &mut Ui, last: &Published) {
    if last.scoring > 0 {
        ui.label("Scoring...");
    }
    let Some(heard) = &last.heard else { return };
    if let Some(f) = &heard.feedback {
        ui.label(format!("Heard: \"{}\"", f.transcript));
        ui.label(format!(
            "Score: {:+.2} ({:.2} s to score)",
            f.score, f.latency
        ));
    }
    match heard.discarded() {
        Some(NO_WORDS) => {
            ui.label("Heard a sound without words.");
        }
        Some(reason) => {
            ui.colored_label(Color32::RED, reason);
        }
        None => {}
    }
}
