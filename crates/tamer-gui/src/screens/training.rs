//! The training screen: the scene with the feedback flash and the halt banner over it, and
//! the HUD beside it (the feedback channel, the last utterance, the microphone, progress).
//! Feedback keys go to the engine as they are (it decides what they mean); the space bar is
//! push-to-talk in push-to-talk protocols. The replay viewer draws its scene with
//! [`scene_view`] too, so it shows what the participant saw.

use super::{feedback_color, keys_grid, mic_line, minutes_seconds};
use crate::scene::{OrbitCamera, SceneCallback, SceneTarget, scene_for};
use crate::stats::FeedbackMark;
use crate::view::SessionView;
use crate::worker::{Command, Heard, Published};
use egui::{Color32, RichText, Ui};
use std::collections::BTreeMap;
use tamer_env::Snapshot;
use tamer_study::{Block, FeedbackSource, Input, MicrophoneMode, NO_WORDS, Status};

/// How long a feedback flash stays on screen, seconds of session clock.
pub const FLASH_SECONDS: f64 = 1.5;

/// How long the HUD shows why the engine ignored an input (e.g. a key in a spoken round).
const NOTICE_SECONDS: f64 = 4.0;

/// The key held for push-to-talk in push-to-talk protocols.
pub const TALK_KEY: egui::Key = egui::Key::Space;

/// The width of the HUD panel, points.
const HUD_WIDTH: f32 = 330.0;

/// The training screen's state between frames.
pub struct TrainingScreen {
    /// The scene's render pass.
    pub target: SceneTarget,
    /// The experimenter's view of the scene (drag to turn, scroll to zoom).
    pub camera: OrbitCamera,
    talk_held: bool,
}

/// What the scene shows besides the environment.
pub struct SceneOverlay<'a> {
    /// The feedback being flashed.
    pub flash: Option<&'a FeedbackMark>,
    /// Whether and why the agent is halted.
    pub status: Status,
    /// Progress: "Episode n of N", "Time left m:ss".
    pub progress: Vec<String>,
}

impl TrainingScreen {
    /// The screen drawing into `target`.
    pub fn new(target: SceneTarget) -> Self {
        Self {
            target,
            camera: OrbitCamera::default(),
            talk_held: false,
        }
    }

    /// Draws the screen for `block`; returns the key presses and push-to-talk changes.
    pub fn ui(
        &mut self,
        ui: &mut Ui,
        last: &Published,
        view: &SessionView,
        block: Block,
    ) -> Vec<Command> {
        let empty = BTreeMap::new();
        let keys = last.session.as_ref().map_or(&empty, |s| &s.keys);
        let push_to_talk = last
            .session
            .as_ref()
            .is_some_and(|s| s.microphone == MicrophoneMode::PushToTalk);
        let commands = self.keyboard(ui, keys, push_to_talk && block.condition().spoken());
        let marks = last.stats.latest().map_or(&[][..], |b| &b.feedback[..]);
        let flash = flash_at(marks, last.now);
        egui::Panel::right("hud")
            .exact_size(HUD_WIDTH)
            .show(ui, |ui| {
                hud(ui, last, view, block, keys, push_to_talk, flash)
            });
        let overlay = SceneOverlay {
            flash,
            status: view.status,
            progress: progress(view.episodes, view.time_left),
        };
        scene_view(
            ui,
            &mut self.camera,
            self.target,
            view.snapshot.as_ref(),
            &overlay,
        );
        commands
    }

    fn keyboard(
        &mut self,
        ui: &Ui,
        keys: &BTreeMap<String, f64>,
        push_to_talk: bool,
    ) -> Vec<Command> {
        let mut out = Vec::new();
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
                    out.push(Command::Input(Input::Key(name)));
                } else if key == TALK_KEY && push_to_talk {
                    if pressed && !self.talk_held {
                        self.talk_held = true;
                        out.push(Command::TalkPress);
                    } else if !pressed && self.talk_held {
                        self.talk_held = false;
                        out.push(Command::TalkRelease);
                    }
                }
            }
        }
        out
    }
}

/// The feedback to flash at session time `now`: the last one, for [`FLASH_SECONDS`].
pub fn flash_at(feedback: &[FeedbackMark], now: f64) -> Option<&FeedbackMark> {
    feedback
        .iter()
        .rev()
        .find(|f| f.time <= now)
        .filter(|f| now - f.time < FLASH_SECONDS)
}

/// "Episode n of N" and "Time left m:ss", whichever the block has.
pub fn progress(episodes: Option<(u32, Option<u32>)>, time_left: Option<f64>) -> Vec<String> {
    let mut out = Vec::new();
    if let Some((done, budget)) = episodes {
        out.push(match budget {
            Some(b) => format!("Episode {} of {b}", (done + 1).min(b)),
            None => format!("Episodes done: {done}"),
        });
    }
    if let Some(left) = time_left {
        out.push(format!("Time left: {}", minutes_seconds(left)));
    }
    out
}

/// The scene filling the central area, the flash, the halt banner and the progress line.
/// Sizes follow the area, so the flash reads as well at 4K as at 1280x720.
pub fn scene_view(
    ui: &mut Ui,
    camera: &mut OrbitCamera,
    target: SceneTarget,
    snapshot: Option<&Snapshot>,
    overlay: &SceneOverlay<'_>,
) {
    // No panel fill: the scene covers the whole central area, and under a software
    // rasteriser every pixel filled twice costs.
    egui::CentralPanel::default()
        .frame(egui::Frame::NONE)
        .show(ui, |ui| {
            let rect = ui.available_rect_before_wrap();
            let response = ui.allocate_rect(rect, egui::Sense::drag());
            if response.dragged() {
                let d = response.drag_delta();
                camera.drag(glam::Vec2::new(d.x, d.y));
            }
            if response.hovered() {
                let scroll = ui.input(|i| i.smooth_scroll_delta.y);
                if scroll != 0.0 {
                    camera.zoom(scroll);
                }
            }
            if let Some(snapshot) = snapshot {
                let ppp = ui.ctx().pixels_per_point();
                let size_px = [
                    (rect.width() * ppp).round().max(1.0) as u32,
                    (rect.height() * ppp).round().max(1.0) as u32,
                ];
                let frame = scene_for(snapshot, camera, rect.width() / rect.height().max(1.0));
                ui.painter().add(egui_wgpu::Callback::new_paint_callback(
                    rect,
                    SceneCallback {
                        frame,
                        target,
                        size_px,
                    },
                ));
            }
            // One unit of the overlay: 1/60 of the scene's height, at least a point.
            let unit = (rect.height() / 60.0).max(1.0);
            if let Some(f) = overlay.flash {
                flash(ui, rect, unit, f);
            }
            let banner = match overlay.status {
                Status::PausedWhileSpeaking { .. } => Some("Listening - paused"),
                Status::PausedAfterKey { .. } => Some("Paused for your feedback"),
                Status::PausedByExperimenter => Some("Paused by the experimenter"),
                _ => None,
            };
            if let Some(text) = banner {
                ui.put(
                    egui::Rect::from_center_size(
                        rect.center_bottom() - egui::vec2(0.0, 6.0 * unit),
                        egui::vec2(rect.width(), 5.0 * unit),
                    ),
                    egui::Label::new(
                        RichText::new(text)
                            .size(2.8 * unit)
                            .strong()
                            .color(Color32::from_rgb(20, 40, 120))
                            .background_color(Color32::from_white_alpha(220)),
                    ),
                );
            }
            if !overlay.progress.is_empty() {
                let galley = ui.painter().layout_no_wrap(
                    overlay.progress.join("   "),
                    egui::FontId::proportional(2.0 * unit),
                    Color32::from_gray(20),
                );
                let at = rect.left_top() + egui::vec2(unit, unit);
                let back = egui::Rect::from_min_size(at, galley.size())
                    .expand2(egui::vec2(unit / 2.0, unit / 4.0));
                ui.painter()
                    .rect_filled(back, unit / 4.0, Color32::from_white_alpha(200));
                ui.painter().galley(at, galley, Color32::from_gray(20));
            }
        });
}

/// The flash: a border in the feedback's colour and a badge with its value, top centre.
fn flash(ui: &Ui, rect: egui::Rect, unit: f32, f: &FeedbackMark) {
    let color = feedback_color(f.value);
    ui.painter().rect_stroke(
        rect.shrink(unit / 2.0),
        0.0,
        egui::Stroke::new(unit, color),
        egui::StrokeKind::Inside,
    );
    let source = match f.source {
        FeedbackSource::Key => "key",
        FeedbackSource::Speech => "speech",
    };
    let text = format!("{:+.1} {}", f.value, verdict(f.value));
    let galley =
        ui.painter()
            .layout_no_wrap(text, egui::FontId::proportional(5.0 * unit), Color32::WHITE);
    let badge = egui::Rect::from_center_size(
        rect.center_top() + egui::vec2(0.0, 6.0 * unit),
        galley.size() + egui::vec2(4.0 * unit, 1.5 * unit),
    );
    ui.painter().rect_filled(badge, unit, color);
    ui.painter()
        .galley(badge.center() - galley.size() / 2.0, galley, Color32::WHITE);
    ui.painter().text(
        badge.center_bottom() + egui::vec2(0.0, 0.5 * unit),
        egui::Align2::CENTER_TOP,
        format!("({source})"),
        egui::FontId::proportional(2.0 * unit),
        Color32::from_gray(30),
    );
}

/// A word for a verdict's sign, so the flash reads without its colour.
fn verdict(value: f64) -> &'static str {
    if value > 0.0 {
        "good"
    } else if value < 0.0 {
        "bad"
    } else {
        "neutral"
    }
}

/// The HUD beside the scene.
fn hud(
    ui: &mut Ui,
    last: &Published,
    view: &SessionView,
    block: Block,
    keys: &BTreeMap<String, f64>,
    push_to_talk: bool,
    flash: Option<&FeedbackMark>,
) {
    let condition = block.condition();
    let block_name = match block {
        Block::Practice(_) => format!("Practice ({})", super::condition_name(condition)),
        Block::Condition(c) => super::condition_name(c),
    };
    ui.heading(block_name);
    for line in progress(view.episodes, view.time_left) {
        ui.label(RichText::new(line).size(18.0).strong());
    }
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
    match (&view.last_utterance, &view.last_advice) {
        (Some((text, score)), Some((action, judged))) => {
            let action = action.replace('_', " ");
            ui.label(RichText::new(format!("Heard: \"{text}\" -> {action}")).size(20.0));
            if *judged {
                ui.label(format!("Score: {score:+.2}"));
            }
        }
        (Some((text, score)), None) => {
            ui.label(format!("Last heard: \"{text}\""));
            ui.label(format!("Score: {score:+.2}"));
        }
        (None, _) if condition.spoken() => {
            ui.label("Last heard: nothing yet");
        }
        (None, _) => {}
    }
    if let Some(NO_WORDS) = last.heard.as_ref().and_then(Heard::discarded)
        && condition.spoken()
    {
        ui.label("(the last sound had no words)");
    }
    ui.add_space(8.0);
    mic_line(ui, last);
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
