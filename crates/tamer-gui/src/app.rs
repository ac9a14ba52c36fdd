//! The egui side: one [`GuiApp::ui`] call per frame draws whichever screen the worker's
//! latest [`Published`] state calls for and turns clicks and key presses into [`Command`]s.
//! It holds no study logic: what comes next, what a key is worth and when the agent steps
//! are the engine's decisions.

use crate::scene::{OrbitCamera, SceneCallback, SceneTarget, scene_for};
use crate::view::{FeedbackNote, ScreenView, SessionView};
use crate::worker::{Command, Heard, MicState, Published, SpeechState, StartRequest, Worker};
use egui::{Align, Color32, Layout, RichText, Ui};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tamer_learner::Condition;
use tamer_models::ModelsDir;
use tamer_questionnaires::{Answers, Instrument, Item, Response, ResponseScale};
use tamer_study::{
    Block, ExperimenterCommand, FeedbackSource, Input, MicrophoneMode, NO_WORDS, Outcome, Protocol,
    Status, log_path, participant_id, participant_number,
};

/// How long a feedback flash stays on screen, seconds of session clock.
pub const FLASH_SECONDS: f64 = 1.5;

/// How long the HUD shows why the engine ignored an input (e.g. a key in a spoken round).
const NOTICE_SECONDS: f64 = 4.0;

/// The key held for push-to-talk in push-to-talk protocols.
pub const TALK_KEY: egui::Key = egui::Key::Space;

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

/// The form being filled in, for one questionnaire stage.
#[derive(Default)]
struct Form {
    /// (instrument id, stage index) the answers belong to.
    key: Option<(String, usize)>,
    answers: Answers,
    /// Typed text of number fields and free-text choices, by item id.
    text: std::collections::BTreeMap<String, String>,
}

/// The whole window's state between frames.
pub struct GuiApp {
    worker: Worker,
    target: SceneTarget,
    protocols: Vec<ProtocolEntry>,
    selected: usize,
    participant: String,
    data_dir: PathBuf,
    models: ModelsDir,
    missing_models: Vec<PathBuf>,
    test_recording: Option<PathBuf>,
    form: Form,
    camera: OrbitCamera,
    confirm_close: bool,
    close_confirmed: bool,
    confirm_abort: bool,
    talk_held: bool,
    /// Presses consent and continue by itself (demos and screenshots; never in a study).
    pub auto_advance: bool,
    /// The stage auto-advance last answered, so it answers each stage once.
    auto_sent: Option<usize>,
    last: Arc<Published>,
}

/// What [`GuiApp::new`] needs.
pub struct AppConfig {
    /// The protocols folder listed on the start screen.
    pub protocol_dir: PathBuf,
    /// The protocol selected first (a file in `protocol_dir`).
    pub protocol: Option<PathBuf>,
    /// Where session logs go.
    pub data_dir: PathBuf,
    /// The models folder (for the status line).
    pub models: ModelsDir,
    /// A WAV file the device check can play into the speech path without a microphone.
    pub test_recording: Option<PathBuf>,
    /// The render pass the scene is painted into.
    pub target: SceneTarget,
}

impl GuiApp {
    /// The app on its start screen.
    pub fn new(config: AppConfig, worker: Worker) -> Self {
        let protocols = find_protocols(&config.protocol_dir);
        let wanted = config
            .protocol
            .as_ref()
            .and_then(|p| std::fs::canonicalize(p).ok());
        let selected = protocols
            .iter()
            .position(|e| std::fs::canonicalize(&e.path).ok() == wanted)
            .unwrap_or(0);
        let last = worker.latest();
        let mut app = Self {
            worker,
            target: config.target,
            protocols,
            selected,
            participant: String::new(),
            data_dir: config.data_dir,
            missing_models: missing_models(&config.models),
            models: config.models,
            test_recording: config.test_recording,
            form: Form::default(),
            camera: OrbitCamera::default(),
            confirm_close: false,
            close_confirmed: false,
            confirm_abort: false,
            talk_held: false,
            auto_advance: false,
            auto_sent: None,
            last,
        };
        app.participant = app.next_free_participant();
        app
    }

    /// The worker (tests wait on it).
    pub fn worker(&self) -> &Worker {
        &self.worker
    }

    /// The worker, to send it commands.
    pub fn worker_mut(&mut self) -> &mut Worker {
        &mut self.worker
    }

    /// The state drawn last frame.
    pub fn published(&self) -> &Published {
        &self.last
    }

    /// Whether a session is under way (closing the window would abandon it).
    pub fn session_running(&self) -> bool {
        self.last
            .view
            .as_ref()
            .is_some_and(|v| !matches!(v.screen, ScreenView::Ended(_)))
    }

    /// The window's close button: closes at once unless a session is running, in which case
    /// the app asks first. Returns whether the window may close now.
    pub fn request_close(&mut self) -> bool {
        if self.close_confirmed || !self.session_running() {
            return true;
        }
        self.confirm_close = true;
        false
    }

    /// Whether the experimenter confirmed closing during a session.
    pub fn close_confirmed(&self) -> bool {
        self.close_confirmed
    }

    /// Starts, or resumes, a session for `participant` on the selected protocol at once
    /// (demos, screenshots, the benchmark, and `--resume` after a crash skip the start
    /// screen).
    pub fn start_now(&mut self, participant: &str, resume: bool) {
        self.participant = participant.to_owned();
        self.start(resume);
    }

    /// Whether the training screen is showing.
    pub fn on_training_screen(&self) -> bool {
        self.last
            .view
            .as_ref()
            .is_some_and(|v| matches!(v.screen, ScreenView::Training { .. }))
    }

    /// Turns the camera a little, as a benchmark frame's stand-in for the experimenter's drag.
    pub fn orbit_for_benchmark(&mut self) {
        self.camera.drag(glam::Vec2::new(2.0, 0.0));
    }

    fn protocol(&self) -> Option<&Protocol> {
        self.protocols
            .get(self.selected)
            .and_then(|e| e.protocol.as_ref().ok())
    }

    /// The first `P##` without a log for the selected protocol.
    fn next_free_participant(&self) -> String {
        let Some(p) = self.protocol() else {
            return participant_id(1);
        };
        (1..)
            .map(participant_id)
            .find(|id| !log_path(&self.data_dir, &p.id, id).exists())
            .expect("some id is free")
    }

    /// Draws one frame.
    pub fn ui(&mut self, ui: &mut Ui) {
        self.last = self.worker.latest();
        let last = self.last.clone();
        match &last.view {
            None => self.start_screen(ui, &last),
            Some(view) => self.session_screen(ui, &last, view),
        }
        self.close_dialog(ui);
        if last.view.is_some() {
            // The agent moves without input: keep frames coming while a session runs.
            ui.ctx().request_repaint();
        }
    }

    fn close_dialog(&mut self, ui: &mut Ui) {
        if !self.confirm_close {
            return;
        }
        let modal = egui::Modal::new(egui::Id::unique("confirm-close")).show(ui.ctx(), |ui| {
            ui.heading("Leave the running session?");
            ui.label(
                "The session log is saved up to now; the session can be resumed later \
                 from the start screen.",
            );
            ui.horizontal(|ui| {
                if ui.button("Leave").clicked() {
                    self.close_confirmed = true;
                    self.confirm_close = false;
                }
                if ui.button("Stay").clicked() {
                    self.confirm_close = false;
                }
            });
        });
        if modal.should_close() {
            self.confirm_close = false;
        }
    }

    fn start_screen(&mut self, ui: &mut Ui, last: &Published) {
        egui::CentralPanel::default().show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.heading("tamer-lab: start a session");
                ui.label("For the experimenter. Choose the protocol and the participant, check the devices, then start.");
                ui.add_space(8.0);
                ui.columns(2, |cols| {
                    self.session_setup(&mut cols[0], last);
                    self.device_check(&mut cols[1], last);
                });
            });
        });
    }

    fn session_setup(&mut self, ui: &mut Ui, last: &Published) {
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
            let Some(protocol) = self.protocol().cloned() else {
                return;
            };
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
            ui.horizontal(|ui| {
                let start = ui.add_enabled(
                    number.is_ok() && !exists,
                    egui::Button::new("Start session"),
                );
                if start.clicked() {
                    self.start(false);
                }
                let resume = ui.add_enabled(
                    number.is_ok() && exists,
                    egui::Button::new("Resume session"),
                );
                if resume.clicked() {
                    self.start(true);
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
        });
    }

    fn device_check(&mut self, ui: &mut Ui, last: &Published) {
        ui.group(|ui| {
            ui.strong("Microphone");
            mic_line(ui, last);
            ui.add_space(6.0);
            ui.strong("Speech");
            match &last.speech {
                SpeechState::Off => ui.label("Speech recognition is off."),
                SpeechState::Loading => ui.label("Loading the speech models..."),
                SpeechState::Ready => ui.label("Ready: say something to test it."),
                SpeechState::Unavailable(why) => ui.colored_label(Color32::RED, why),
            };
            if let Some(path) = self.test_recording.clone() {
                let label = format!(
                    "Play test recording ({})",
                    path.file_name().unwrap_or_default().to_string_lossy()
                );
                if ui.button(label).clicked() {
                    self.worker.send(Command::PlayRecording(path));
                }
            }
            heard_line(ui, last);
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
        });
    }

    fn start(&mut self, resume: bool) {
        let Some(entry) = self.protocols.get(self.selected) else {
            return;
        };
        self.worker.send(Command::Start(StartRequest {
            protocol: entry.path.clone(),
            participant: self.participant.trim().to_owned(),
            data_dir: self.data_dir.clone(),
            resume,
        }));
    }

    fn session_screen(&mut self, ui: &mut Ui, last: &Published, view: &SessionView) {
        egui::Panel::top("experimenter").show(ui, |ui| self.experimenter_bar(ui, last, view));
        match &view.screen {
            ScreenView::Welcome { text } => {
                if self.auto_step(view.stage.0) {
                    self.worker.send(Command::Input(Input::Consent(true)));
                }
                text_screen(ui, "Welcome", text, |ui| {
                    let mut input = None;
                    ui.horizontal(|ui| {
                        if ui
                            .button(RichText::new("I agree: continue").size(18.0))
                            .clicked()
                        {
                            input = Some(Input::Consent(true));
                        }
                        if ui
                            .button(RichText::new("I do not agree").size(18.0))
                            .clicked()
                        {
                            input = Some(Input::Consent(false));
                        }
                    });
                    input
                })
                .map(|i| self.worker.send(Command::Input(i)));
            }
            ScreenView::Instructions { block, text } => {
                if self.auto_step(view.stage.0) {
                    self.worker.send(Command::Input(Input::Continue));
                }
                let title = match block {
                    Block::Practice(_) => "Practice".to_owned(),
                    Block::Condition(c) => format!("Next: {}", condition_name(*c)),
                };
                let keys = last
                    .session
                    .as_ref()
                    .map(|s| (s.keys.clone(), s.microphone));
                let spoken = block.condition().spoken();
                text_screen(ui, &title, text, |ui| {
                    if let Some((keys, mic)) = &keys {
                        if spoken {
                            if *mic == MicrophoneMode::PushToTalk {
                                ui.label("Hold the space bar while you speak.");
                            } else {
                                ui.label("Just speak; the microphone hears you.");
                            }
                        } else {
                            keys_grid(ui, "instruction-keys", keys, MicrophoneMode::VoiceActivity);
                        }
                    }
                    let pressed = ui.input(|i| i.key_pressed(egui::Key::Enter));
                    (ui.button(RichText::new("Continue").size(18.0)).clicked() || pressed)
                        .then_some(Input::Continue)
                })
                .map(|i| self.worker.send(Command::Input(i)));
            }
            ScreenView::Questionnaire {
                instrument,
                item_order,
                condition,
                problems,
            } => self.questionnaire(
                ui,
                view.stage.0,
                instrument,
                item_order,
                *condition,
                problems.as_deref(),
            ),
            ScreenView::Training { block } => self.training(ui, last, view, *block),
            ScreenView::Debrief { text } => {
                text_screen(ui, "Thank you", text, |ui| {
                    ui.button(RichText::new("Finish").size(18.0))
                        .clicked()
                        .then_some(Input::Continue)
                })
                .map(|i| self.worker.send(Command::Input(i)));
            }
            ScreenView::Ended(outcome) => {
                let text = match outcome {
                    Outcome::Finished => "The session is complete. Thank you for taking part.",
                    Outcome::ConsentDeclined => "Consent was declined; nothing more is recorded.",
                    Outcome::Aborted => "The experimenter ended the session (recorded as aborted).",
                };
                let mut back = false;
                text_screen(ui, "Session ended", text, |ui| {
                    back = ui.button("Back to the start screen").clicked();
                    None::<Input>
                });
                if back {
                    self.worker.send(Command::CloseSession);
                    self.participant.clear();
                    self.participant = self.next_free_participant();
                }
            }
        }
    }

    /// Whether auto-advance should answer stage `stage` now (once per stage).
    fn auto_step(&mut self, stage: usize) -> bool {
        if !self.auto_advance || self.auto_sent == Some(stage) {
            return false;
        }
        self.auto_sent = Some(stage);
        true
    }

    fn experimenter_bar(&mut self, ui: &mut Ui, last: &Published, view: &SessionView) {
        ui.horizontal(|ui| {
            if let Some(s) = &last.session {
                ui.label(format!("{} | {}", s.protocol_title, s.participant));
            }
            ui.label(format!(
                "Stage {} of {}",
                (view.stage.0 + 1).min(view.stage.1),
                view.stage.1
            ));
            if let Some(delay) = view.reaction_delay {
                ui.label(format!("Reaction delay (practice): {delay:.2} s"))
                    .on_hover_text(
                        "Feedback is credited to what was on screen around this long before it.",
                    );
            }
            ui.with_layout(Layout::right_to_left(Align::Center), |ui| {
                if matches!(view.screen, ScreenView::Ended(_)) {
                    return;
                }
                if ui.button("Abort").clicked() {
                    self.confirm_abort = true;
                }
                let training = matches!(view.screen, ScreenView::Training { .. });
                if ui
                    .add_enabled(training, egui::Button::new("Skip to questionnaire"))
                    .clicked()
                {
                    self.worker.send(Command::Input(Input::Experimenter(
                        ExperimenterCommand::SkipToQuestionnaire,
                    )));
                }
                let paused = view.status == Status::PausedByExperimenter;
                if paused {
                    if ui.button("Resume").clicked() {
                        self.worker.send(Command::Input(Input::Experimenter(
                            ExperimenterCommand::Resume,
                        )));
                    }
                } else if ui
                    .add_enabled(training, egui::Button::new("Pause"))
                    .clicked()
                {
                    self.worker.send(Command::Input(Input::Experimenter(
                        ExperimenterCommand::Pause,
                    )));
                }
                ui.label("Experimenter:");
            });
        });
        if self.confirm_abort {
            let modal = egui::Modal::new(egui::Id::unique("confirm-abort")).show(ui.ctx(), |ui| {
                ui.heading("Abort the session?");
                ui.label("The session ends now and is recorded as aborted.");
                ui.horizontal(|ui| {
                    if ui.button("Abort session").clicked() {
                        self.worker.send(Command::Input(Input::Experimenter(
                            ExperimenterCommand::Abort,
                        )));
                        self.confirm_abort = false;
                    }
                    if ui.button("Cancel").clicked() {
                        self.confirm_abort = false;
                    }
                });
            });
            if modal.should_close() {
                self.confirm_abort = false;
            }
        }
    }

    fn questionnaire(
        &mut self,
        ui: &mut Ui,
        stage: usize,
        instrument: &Instrument,
        item_order: &[usize],
        condition: Option<Condition>,
        problems: Option<&str>,
    ) {
        let key = (instrument.id.clone(), stage);
        if self.form.key.as_ref() != Some(&key) {
            self.form = Form {
                key: Some(key),
                ..Form::default()
            };
        }
        let answered = instrument
            .items
            .iter()
            .filter(|item| self.form.answers.get(&item.id).is_some())
            .count();
        let complete = instrument.answer_problems(&self.form.answers).is_empty();
        let mut submit = false;
        egui::Panel::bottom("form-submit").show(ui, |ui| {
            ui.horizontal(|ui| {
                ui.label(format!("Answered {answered} of {}", instrument.items.len()));
                let button = ui.add_enabled(
                    complete,
                    egui::Button::new(RichText::new("Submit").size(18.0)),
                );
                submit = button.clicked();
                if !complete {
                    ui.label("Answer every item to submit.");
                }
            });
            if let Some(p) = problems {
                ui.colored_label(Color32::RED, p);
            }
        });
        egui::CentralPanel::default().show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                ui.heading(&instrument.title);
                if let Some(c) = condition {
                    ui.label(format!(
                        "About the round you just finished ({}).",
                        condition_name(c)
                    ));
                }
                ui.label(&instrument.instructions);
                ui.add_space(8.0);
                for (n, &i) in item_order.iter().enumerate() {
                    ui.separator();
                    item_widget(ui, n + 1, &instrument.items[i], &mut self.form);
                }
            });
        });
        if submit && complete {
            self.worker
                .send(Command::Input(Input::Answers(self.form.answers.clone())));
        }
    }

    fn training(&mut self, ui: &mut Ui, last: &Published, view: &SessionView, block: Block) {
        let condition = block.condition();
        let keys = last
            .session
            .as_ref()
            .map(|s| s.keys.clone())
            .unwrap_or_default();
        let push_to_talk = last
            .session
            .as_ref()
            .is_some_and(|s| s.microphone == MicrophoneMode::PushToTalk);
        // Keyboard: feedback keys go to the engine as they are (it decides what they mean);
        // the space bar is push-to-talk in push-to-talk protocols.
        let events = ui.input(|i| i.events.clone());
        for event in events {
            if let egui::Event::Key {
                key,
                pressed,
                repeat: false,
                ..
            } = event
            {
                let name = format!("{key:?}");
                if pressed && keys.contains_key(&name) {
                    self.worker.send(Command::Input(Input::Key(name)));
                } else if key == TALK_KEY && push_to_talk && condition.spoken() {
                    if pressed && !self.talk_held {
                        self.talk_held = true;
                        self.worker.send(Command::TalkPress);
                    } else if !pressed && self.talk_held {
                        self.talk_held = false;
                        self.worker.send(Command::TalkRelease);
                    }
                }
            }
        }
        let flash = last
            .feedback
            .last()
            .filter(|f| last.now - f.time < FLASH_SECONDS && last.now >= f.time);
        egui::Panel::right("hud").exact_size(330.0).show(ui, |ui| {
            hud(ui, last, view, block, &keys, push_to_talk, flash)
        });
        // No panel fill: the scene covers the whole central area, and under a software
        // rasteriser every pixel filled twice costs.
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| {
                let rect = ui.available_rect_before_wrap();
                let response = ui.allocate_rect(rect, egui::Sense::drag());
                if response.dragged() {
                    let d = response.drag_delta();
                    self.camera.drag(glam::Vec2::new(d.x, d.y));
                }
                if response.hovered() {
                    let scroll = ui.input(|i| i.smooth_scroll_delta.y);
                    if scroll != 0.0 {
                        self.camera.zoom(scroll);
                    }
                }
                if let Some(snapshot) = &view.snapshot {
                    let ppp = ui.ctx().pixels_per_point();
                    let size_px = [
                        (rect.width() * ppp).round().max(1.0) as u32,
                        (rect.height() * ppp).round().max(1.0) as u32,
                    ];
                    let frame = scene_for(
                        snapshot,
                        &self.camera,
                        rect.width() / rect.height().max(1.0),
                    );
                    ui.painter().add(egui_wgpu::Callback::new_paint_callback(
                        rect,
                        SceneCallback {
                            frame,
                            target: self.target,
                            size_px,
                        },
                    ));
                }
                if let Some(f) = flash {
                    let color = feedback_color(f.value);
                    ui.painter().rect_stroke(
                        rect.shrink(4.0),
                        0.0,
                        egui::Stroke::new(8.0, color),
                        egui::StrokeKind::Inside,
                    );
                }
                let banner = match view.status {
                    Status::PausedWhileSpeaking { .. } => Some("Listening - paused"),
                    Status::PausedAfterKey { .. } => Some("Paused for your feedback"),
                    Status::PausedByExperimenter => Some("Paused by the experimenter"),
                    _ => None,
                };
                if let Some(text) = banner {
                    ui.put(
                        egui::Rect::from_center_size(
                            rect.center_top() + egui::vec2(0.0, 40.0),
                            egui::vec2(420.0, 48.0),
                        ),
                        egui::Label::new(
                            RichText::new(text)
                                .size(28.0)
                                .strong()
                                .color(Color32::from_rgb(20, 40, 120))
                                .background_color(Color32::from_white_alpha(220)),
                        ),
                    );
                }
            });
    }
}

/// The HUD beside the scene.
fn hud(
    ui: &mut Ui,
    last: &Published,
    view: &SessionView,
    block: Block,
    keys: &std::collections::BTreeMap<String, f64>,
    push_to_talk: bool,
    flash: Option<&FeedbackNote>,
) {
    let condition = block.condition();
    let block_name = match block {
        Block::Practice(_) => format!("Practice ({})", condition_name(condition)),
        Block::Condition(c) => condition_name(c),
    };
    ui.heading(block_name);
    ui.add_space(4.0);
    if condition.spoken() {
        ui.label(if push_to_talk {
            "Give feedback by speaking: hold the space bar while you talk."
        } else {
            "Give feedback by speaking."
        });
    } else {
        ui.label("Give feedback with the keys:");
        keys_grid(ui, "hud-keys", keys, MicrophoneMode::VoiceActivity);
    }
    ui.add_space(8.0);
    match flash {
        Some(f) => {
            let source = match f.source {
                FeedbackSource::Key => "key",
                FeedbackSource::Speech => "speech",
            };
            egui::Frame::new()
                .fill(feedback_color(f.value))
                .inner_margin(egui::Margin::same(8))
                .show(ui, |ui| {
                    ui.label(
                        RichText::new(format!("Feedback {:+.1} ({source})", f.value))
                            .size(22.0)
                            .strong()
                            .color(Color32::WHITE),
                    );
                });
        }
        None => {
            ui.label(RichText::new("Feedback: -").size(22.0));
        }
    }
    ui.add_space(8.0);
    if matches!(view.status, Status::PausedWhileSpeaking { .. }) {
        ui.label(RichText::new("Listening - paused").size(18.0).strong());
    }
    if last.scoring > 0 {
        ui.label("Scoring what you said...");
    }
    match &view.last_utterance {
        Some((text, score)) => {
            ui.label(format!("Last heard: \"{text}\""));
            ui.label(format!("Score: {score:+.2}"));
        }
        None if condition.spoken() => {
            ui.label("Last heard: nothing yet");
        }
        None => {}
    }
    if let Some(NO_WORDS) = last.heard.as_ref().and_then(Heard::discarded)
        && condition.spoken()
    {
        ui.label("(the last sound had no words)");
    }
    ui.add_space(8.0);
    mic_line(ui, last);
    ui.add_space(8.0);
    if let Some((done, budget)) = view.episodes {
        ui.label(match budget {
            Some(b) => format!("Episode {} of {b}", (done + 1).min(b)),
            None => format!("Episodes done: {done}"),
        });
    }
    if let Some(left) = view.time_left {
        let s = left.max(0.0).round() as u64;
        ui.label(format!("Time left: {}:{:02}", s / 60, s % 60));
    }
    if let Some((time, notice)) = &last.notice
        && last.now - time < NOTICE_SECONDS
    {
        ui.add_space(8.0);
        ui.small(notice);
    }
    if let Some(e) = &last.error {
        ui.colored_label(Color32::RED, e);
    }
}

/// A centred text screen with the buttons `buttons` draws; returns the input they chose.
fn text_screen(
    ui: &mut Ui,
    title: &str,
    text: &str,
    buttons: impl FnOnce(&mut Ui) -> Option<Input>,
) -> Option<Input> {
    let mut out = None;
    egui::CentralPanel::default().show(ui, |ui| {
        ui.vertical_centered(|ui| {
            ui.set_max_width(760.0);
            ui.add_space(40.0);
            ui.heading(RichText::new(title).size(30.0));
            ui.add_space(16.0);
            ui.label(RichText::new(text).size(18.0));
            ui.add_space(24.0);
            out = buttons(ui);
        });
    });
    out
}

/// `text` with its first letter in upper case, to start a sentence with an error message.
fn capitalised(text: &str) -> String {
    let mut chars = text.chars();
    chars
        .next()
        .map(|first| first.to_uppercase().chain(chars).collect())
        .unwrap_or_default()
}

fn mic_line(ui: &mut Ui, last: &Published) {
    match &last.mic {
        MicState::Off => {
            ui.label("Microphone: off");
        }
        MicState::Live { device } => {
            ui.label(format!("Microphone: {device}"));
        }
        MicState::Failed(e) => {
            ui.colored_label(
                Color32::from_rgb(200, 120, 0),
                // The audio error already begins "no microphone: ...".
                format!("{}. Keys still work.", capitalised(e)),
            );
        }
        MicState::Lost(e) => {
            ui.colored_label(
                Color32::RED,
                format!("Microphone lost: {e}. Keyboard feedback still works."),
            );
        }
    }
    ui.horizontal(|ui| {
        ui.label("Level:");
        ui.add(egui::ProgressBar::new(last.level).desired_width(180.0));
        if last.talking {
            ui.label("talking");
        }
    });
}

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

fn keys_grid(
    ui: &mut Ui,
    id: &str,
    keys: &std::collections::BTreeMap<String, f64>,
    mic: MicrophoneMode,
) {
    let mut rows: Vec<(&String, &f64)> = keys.iter().collect();
    rows.sort_by(|a, b| b.1.total_cmp(a.1));
    egui::Grid::new(id).striped(true).show(ui, |ui| {
        for (key, value) in rows {
            ui.monospace(key_label(key));
            ui.label(format!("{value:+.0}: {}", value_meaning(*value)));
            ui.end_row();
        }
        if mic == MicrophoneMode::PushToTalk {
            ui.monospace("Space");
            ui.label("hold to talk (spoken rounds)");
            ui.end_row();
        }
    });
}

fn key_label(name: &str) -> &str {
    match name {
        "ArrowUp" => "Up arrow",
        "ArrowDown" => "Down arrow",
        "ArrowLeft" => "Left arrow",
        "ArrowRight" => "Right arrow",
        "PageUp" => "Page Up",
        "PageDown" => "Page Down",
        other => other,
    }
}

fn value_meaning(value: f64) -> &'static str {
    match value {
        v if v >= 1.5 => "very good",
        v if v > 0.0 => "good",
        v if v <= -1.5 => "very bad",
        v if v < 0.0 => "bad",
        _ => "neutral",
    }
}

fn feedback_color(value: f64) -> Color32 {
    if value > 0.0 {
        Color32::from_rgb(30, 150, 60)
    } else if value < 0.0 {
        Color32::from_rgb(190, 40, 40)
    } else {
        Color32::GRAY
    }
}

/// A participant-facing name for a condition.
pub fn condition_name(c: Condition) -> String {
    let channel = if c.spoken() { "speaking" } else { "keys" };
    let pauses = if c.pauses() { ", with pauses" } else { "" };
    format!("Teaching with {channel}{pauses}")
}

/// One questionnaire item and its answer widget.
fn item_widget(ui: &mut Ui, number: usize, item: &Item, form: &mut Form) {
    let answered = form.answers.get(&item.id).is_some();
    let mark = if answered { "" } else { "  (not answered)" };
    let question = ui.label(RichText::new(format!("{number}. {}{mark}", item.text)).size(16.0));
    if let Some(help) = &item.help {
        ui.small(help);
    }
    match &item.scale {
        ResponseScale::Likert { points } => {
            ui.horizontal_wrapped(|ui| {
                for p in points {
                    let label = match &p.label {
                        Some(l) => format!("{} {l}", p.value),
                        None => p.value.to_string(),
                    };
                    let v = p.value as f64;
                    let selected = form.answers.get(&item.id) == Some(&Response::Number(v));
                    if ui.radio(selected, label).clicked() {
                        form.answers.set(item.id.clone(), v);
                    }
                }
            });
        }
        ResponseScale::Slider {
            min,
            max,
            step,
            low_label,
            high_label,
        } => {
            let current = match form.answers.get(&item.id) {
                Some(Response::Number(v)) => *v,
                _ => (min + max) / 2.0,
            };
            let mut value = current;
            ui.horizontal(|ui| {
                ui.label(low_label);
                let slider = egui::Slider::new(&mut value, *min..=*max)
                    .step_by(*step)
                    .show_value(answered)
                    .text(item.id.clone());
                let r = ui.add_sized([420.0, 20.0], slider);
                ui.label(high_label);
                if r.changed() || r.clicked() || r.drag_stopped() {
                    let snapped = (min + ((value - min) / step).round() * step).clamp(*min, *max);
                    form.answers.set(item.id.clone(), snapped);
                }
            });
        }
        ResponseScale::Pairwise { options } => {
            ui.horizontal(|ui| {
                for o in options {
                    let selected =
                        form.answers.get(&item.id) == Some(&Response::Choice(o.id.clone()));
                    if ui.radio(selected, &o.label).clicked() {
                        form.answers.set(item.id.clone(), o.id.as_str());
                    }
                }
            });
        }
        ResponseScale::Choice { choices } => {
            ui.horizontal_wrapped(|ui| {
                for c in choices {
                    let chosen = match form.answers.get(&item.id) {
                        Some(Response::Choice(id)) => id == &c.id,
                        Some(Response::ChoiceWithText { choice, .. }) => choice == &c.id,
                        _ => false,
                    };
                    if ui.radio(chosen, &c.label).clicked() {
                        if c.free_text {
                            form.text.remove(&item.id);
                            form.answers.clear(&item.id);
                            form.text.insert(item.id.clone(), String::new());
                            form.text
                                .insert(format!("{}#choice", item.id), c.id.clone());
                        } else {
                            form.answers.set(item.id.clone(), c.id.as_str());
                        }
                    }
                }
            });
            let choice_key = format!("{}#choice", item.id);
            if let Some(choice) = form.text.get(&choice_key).cloned()
                && choices.iter().any(|c| c.id == choice && c.free_text)
            {
                let text = form.text.entry(item.id.clone()).or_default();
                ui.horizontal(|ui| {
                    let label = ui.label("In your own words:");
                    ui.text_edit_singleline(text).labelled_by(label.id);
                });
                if text.trim().is_empty() {
                    form.answers.clear(&item.id);
                } else {
                    form.answers.set(
                        item.id.clone(),
                        Response::ChoiceWithText {
                            choice,
                            text: text.trim().to_owned(),
                        },
                    );
                }
            }
        }
        ResponseScale::Number { unit, .. } => {
            let text = form.text.entry(item.id.clone()).or_default();
            ui.horizontal(|ui| {
                ui.add(egui::TextEdit::singleline(text).desired_width(80.0))
                    .labelled_by(question.id);
                if let Some(u) = unit {
                    ui.label(u);
                }
            });
            match text.trim().parse::<f64>() {
                Ok(v) if item.scale.check(&Response::Number(v)).is_ok() => {
                    form.answers.set(item.id.clone(), v);
                }
                _ => {
                    if !text.trim().is_empty() {
                        ui.colored_label(Color32::RED, "Not a number this question allows.");
                    }
                    form.answers.clear(&item.id);
                }
            }
        }
    }
}
