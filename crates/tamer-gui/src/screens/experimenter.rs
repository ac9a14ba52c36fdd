//! The experimenter's bar above every session screen: who and where, the dashboard toggle,
//! and pause, resume, skip and abort (abort asks first). It returns the command chosen;
//! [`crate::app::GuiApp`] sends it through its one helper for experimenter commands.

use crate::view::{ScreenView, SessionView};
use crate::worker::Published;
use egui::{Align, Layout, Ui};
use tamer_study::{ExperimenterCommand, Status};

/// Ctrl+D (Cmd+D on macOS) shows or hides the dashboard: no feedback key uses a modifier.
pub const DASHBOARD_SHORTCUT: egui::KeyboardShortcut =
    egui::KeyboardShortcut::new(egui::Modifiers::COMMAND, egui::Key::D);

/// The bar's state between frames.
#[derive(Default)]
pub struct ExperimenterBar {
    /// Whether the dashboard panel is showing.
    pub dashboard_open: bool,
    confirm_abort: bool,
}

impl ExperimenterBar {
    /// Draws the bar; returns the command the experimenter gave.
    pub fn ui(
        &mut self,
        ui: &mut Ui,
        last: &Published,
        view: &SessionView,
    ) -> Option<ExperimenterCommand> {
        if ui.input_mut(|i| i.consume_shortcut(&DASHBOARD_SHORTCUT)) {
            self.dashboard_open = !self.dashboard_open;
        }
        let mut out = None;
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
            ui.toggle_value(&mut self.dashboard_open, "Dashboard")
                .on_hover_text("The experimenter's figures (Ctrl+D)");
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
                    out = Some(ExperimenterCommand::SkipToQuestionnaire);
                }
                if view.status == Status::PausedByExperimenter {
                    if ui.button("Resume").clicked() {
                        out = Some(ExperimenterCommand::Resume);
                    }
                } else if ui
                    .add_enabled(training, egui::Button::new("Pause"))
                    .clicked()
                {
                    out = Some(ExperimenterCommand::Pause);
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
                        out = Some(ExperimenterCommand::Abort);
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
        out
    }
}
