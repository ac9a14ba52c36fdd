//! The participant's text screens: consent, the instructions before a block, the debrief,
//! and the end. Each works from the keyboard alone: Enter continues (and, on the welcome
//! screen, agrees), Tab moves between the buttons.

use super::{condition_name, keys_grid, text_screen};
use crate::worker::SessionInfo;
use egui::{RichText, Ui};
use tamer_learner::Condition;
use tamer_study::{Block, Input, MicrophoneMode, Outcome};

/// What the end screen's button asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BackToStart;

fn enter_pressed(ui: &Ui) -> bool {
    ui.input(|i| i.key_pressed(egui::Key::Enter))
}

/// Welcome and consent.
pub fn welcome(ui: &mut Ui, text: &str) -> Option<Input> {
    text_screen(ui, "Welcome", text, |ui| {
        let mut input = None;
        ui.horizontal(|ui| {
            let agree = ui.button(RichText::new("I agree: continue").size(18.0));
            if agree.clicked() || (enter_pressed(ui) && !ui.ctx().memory(|m| m.focused().is_some()))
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
        ui.label("Press Enter to agree, or Tab to the buttons.");
        input
    })
}

/// The text before a block, with its feedback channel.
pub fn instructions(
    ui: &mut Ui,
    block: Block,
    text: &str,
    session: Option<&SessionInfo>,
) -> Option<Input> {
    let title = match block {
        Block::Practice(_) => "Practice".to_owned(),
        Block::Condition(c) => format!("Next: {}", condition_name(c)),
    };
    let spoken = block.condition().spoken();
    text_screen(ui, &title, text, |ui| {
        if let Some(s) = session {
            if spoken {
                if s.microphone == MicrophoneMode::PushToTalk {
                    ui.label("Hold the space bar while you speak.");
                } else {
                    ui.label("Just speak; the microphone hears you.");
                }
            } else {
                keys_grid(
                    ui,
                    "instruction-keys",
                    &s.keys,
                    MicrophoneMode::VoiceActivity,
                );
            }
        }
        let clicked = ui.button(RichText::new("Continue").size(18.0)).clicked();
        ui.label("Press Enter to continue.");
        (clicked || enter_pressed(ui)).then_some(Input::Continue)
    })
}

/// The debrief.
pub fn debrief(ui: &mut Ui, text: &str) -> Option<Input> {
    text_screen(ui, "Thank you", text, |ui| {
        let clicked = ui.button(RichText::new("Finish").size(18.0)).clicked();
        ui.label("Press Enter to finish.");
        (clicked || enter_pressed(ui)).then_some(Input::Continue)
    })
}

/// The end of the session, however it ended. `silent` lists the spoken conditions whose
/// learner heard nothing ([`crate::Published::silent_conditions`]): a finished
/// session with one is not a clean finish, and the experimenter is told before the next
/// participant sits down. `heard` is the utterances heard in the whole session.
pub fn ended(
    ui: &mut Ui,
    outcome: Outcome,
    silent: &[Condition],
    heard: usize,
) -> Option<BackToStart> {
    let text = match outcome {
        Outcome::Finished => "The session is complete. Thank you for taking part.",
        Outcome::ConsentDeclined => "Consent was declined; nothing more is recorded.",
        Outcome::Aborted => "The experimenter ended the session (recorded as aborted).",
    };
    text_screen(ui, "Session ended", text, |ui| {
        if !silent.is_empty() {
            let names: Vec<&str> = silent.iter().map(|c| c.id()).collect();
            ui.colored_label(
                ui.visuals().error_fg_color,
                format!(
                    "For the experimenter: not a clean finish. The spoken condition(s) {} \
                     trained without one utterance reaching the learner ({heard} heard in \
                     the session). Check the microphone and `tamer-lab models status` \
                     before the next participant; the log keeps everything.",
                    names.join(", ")
                ),
            );
        }
        ui.button("Back to the start screen")
            .clicked()
            .then_some(BackToStart)
    })
}
