//! The screens, one file each after egui_demo_lib's one-file-per-demo: each has a `ui`
//! function over the published state that draws it and returns what the person asked
//! for (an engine [`Input`](tamer_study::Input), an experimenter command, a start
//! request); [`crate::app::GuiApp`] sends those on. Nothing here decides what comes next.
//!
//! This file holds the widgets more than one screen draws.

pub mod dashboard;
pub mod experimenter;
pub mod questionnaire;
pub mod replay;

pub mod start;
pub mod text;
pub mod training;

use crate::worker::{MicState, Published};
use egui::{Color32, RichText, Ui};
use std::collections::BTreeMap;
use tamer_learner::Condition;
use tamer_study::MicrophoneMode;

/// A centred text screen with the buttons `buttons` draws; returns what they chose.
pub fn text_screen<T>(
    ui: &mut Ui,
    title: &str,
    text: &str,
    buttons: impl FnOnce(&mut Ui) -> Option<T>,
) -> Option<T> {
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

/// The feedback keys, most positive first, with what each means.
pub fn keys_grid(ui: &mut Ui, id: &str, keys: &BTreeMap<String, f64>, mic: MicrophoneMode) {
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

/// A key's name as people write it.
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

/// Green for praise, red for criticism, grey for neutral: the flash and the timeline marks.
pub fn feedback_color(value: f64) -> Color32 {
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

/// `text` with its first letter in upper case, to start a sentence with an error message.
fn capitalised(text: &str) -> String {
    let mut chars = text.chars();
    chars
        .next()
        .map(|first| first.to_uppercase().chain(chars).collect())
        .unwrap_or_default()
}

/// The microphone's state and its level meter.
pub fn mic_line(ui: &mut Ui, last: &Published) {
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

/// Seconds as `m:ss`.
pub fn minutes_seconds(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    format!("{}:{:02}", s / 60, s % 60)
}
