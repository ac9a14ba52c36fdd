//! The study window's egui side: one [`GuiApp::ui`] call per frame picks the screen the
//! worker's latest [`Published`] state calls for, lets that screen (in [`crate::screens`])
//! draw itself, and sends on what it returns. It holds no study logic: what comes next,
//! what a key is worth and when the agent steps are the engine's decisions.

use crate::scene::SceneTarget;
use crate::screens::dashboard::{self, DashboardData};
use crate::screens::experimenter::ExperimenterBar;
use crate::screens::questionnaire::{Form, FormScreen};
use crate::screens::start::StartScreen;
use crate::screens::text;
use crate::screens::training::TrainingScreen;
use crate::view::{ScreenView, SessionView};
use crate::worker::{Command, Published, Worker};
use egui::Ui;
use std::path::PathBuf;
use std::sync::Arc;
use tamer_models::ModelsDir;
use tamer_study::{ExperimenterCommand, Input};

/// The whole window's state between frames.
pub struct GuiApp {
    worker: Worker,
    start: StartScreen,
    form: Form,
    training: TrainingScreen,
    bar: ExperimenterBar,
    confirm_close: bool,
    close_confirmed: bool,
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
    /// Where the start screen remembers the picked microphone (`None`: not remembered).
    pub settings: Option<PathBuf>,
    /// Why the saved settings could not be read, for the start screen to say.
    pub settings_error: Option<String>,
    /// The render pass the scene is painted into.
    pub target: SceneTarget,
}

impl GuiApp {
    /// The app on its start screen.
    pub fn new(config: AppConfig, worker: Worker) -> Self {
        let last = worker.latest();
        Self {
            worker,
            start: StartScreen::new(
                &config.protocol_dir,
                config.protocol.as_deref(),
                config.data_dir,
                config.models,
                config.test_recording,
                config.settings,
                config.settings_error,
            ),
            form: Form::default(),
            training: TrainingScreen::new(config.target),
            bar: ExperimenterBar::default(),
            confirm_close: false,
            close_confirmed: false,
            auto_advance: false,
            auto_sent: None,
            last,
        }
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

    /// Shows or hides the experimenter's dashboard (`--dashboard` opens it at start).
    pub fn set_dashboard_open(&mut self, open: bool) {
        self.bar.dashboard_open = open;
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
        self.start.participant = participant.to_owned();
        if let Some(request) = self.start.start_request(resume) {
            self.worker.send(request);
        }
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
        self.training.camera.drag(glam::Vec2::new(2.0, 0.0));
    }

    /// Draws one frame.
    pub fn ui(&mut self, ui: &mut Ui) {
        self.last = self.worker.latest();
        let last = self.last.clone();
        match &last.view {
            None => {
                if let Some(command) = self.start.ui(ui, &last) {
                    self.worker.send(command);
                }
            }
            Some(view) => self.session_screen(ui, &last, view),
        }
        self.close_dialog(ui);
        if last.view.is_some() {
            // The agent moves without input: keep frames coming while a session runs.
            ui.ctx().request_repaint();
        }
    }

    /// The one way experimenter commands reach the engine.
    fn send_experimenter(&mut self, command: ExperimenterCommand) {
        self.worker
            .send(Command::Input(Input::Experimenter(command)));
    }

    fn send_input(&mut self, input: Option<Input>) {
        if let Some(input) = input {
            self.worker.send(Command::Input(input));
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

    fn session_screen(&mut self, ui: &mut Ui, last: &Published, view: &SessionView) {
        let command = egui::Panel::top("experimenter")
            .show(ui, |ui| self.bar.ui(ui, last, view))
            .inner;
        if let Some(command) = command {
            self.send_experimenter(command);
        }
        if self.bar.dashboard_open {
            dashboard::ui(
                ui,
                &DashboardData {
                    stats: &last.stats,
                    now: last.now,
                    time_left: view.time_left,
                    status: view.status,
                    live: Some(last),
                },
            );
        }
        match &view.screen {
            ScreenView::Welcome { text } => {
                let auto = self.auto_step(view.stage.0).then_some(Input::Consent(true));
                let input = text::welcome(ui, text);
                self.send_input(auto.or(input));
            }
            ScreenView::Instructions { block, text } => {
                let auto = self.auto_step(view.stage.0).then_some(Input::Continue);
                let input = text::instructions(ui, *block, text, last.session.as_ref());
                self.send_input(auto.or(input));
            }
            ScreenView::Questionnaire {
                instrument,
                item_order,
                condition,
                problems,
            } => {
                let screen = FormScreen {
                    stage: view.stage.0,
                    instrument,
                    item_order,
                    condition: *condition,
                    problems: problems.as_deref(),
                };
                let answers = self.form.ui(ui, &screen);
                self.send_input(answers.map(Input::Answers));
            }
            ScreenView::Training { block } => {
                for command in self.training.ui(ui, last, view, *block) {
                    self.worker.send(command);
                }
            }
            ScreenView::Debrief { text } => {
                let input = text::debrief(ui, text);
                self.send_input(input);
            }
            ScreenView::Ended(outcome) => {
                let silent = &last.silent_conditions;
                if text::ended(ui, *outcome, silent, last.stats.heard).is_some() {
                    self.worker.send(Command::CloseSession);
                    self.start.participant = self.start.next_free_participant();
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
}
