//! The replay viewer (`tamer-lab replay LOG`): a recorded session's scene as the
//! participant saw it, with a timeline to scrub and play at 1x, 4x or 16x, marking feedback,
//! utterances with their transcripts, halts and stage changes, and the experimenter's
//! dashboard as of the time shown. It only reads the log.
//!
//! Keys: Space plays and pauses, 1 / 4 / 6 pick 1x / 4x / 16x, Left and Right step 5 s,
//! Home and End jump to the ends, Ctrl+D shows the dashboard.
//!
//! Playing at 1x, each utterance whose audio the session saved is heard through the
//! speaker as the playhead passes its onset, so the experimenter hears what was said when it
//! was said; faster speeds and scrubbing stay silent.

use super::dashboard::{self, DashboardData};
use super::experimenter::DASHBOARD_SHORTCUT;
use super::training::{SceneOverlay, flash_at, progress, scene_view};
use super::{condition_name, feedback_color, minutes_seconds};
use crate::recording::{Recording, SceneAt, SceneCursor, UtteranceClip};
use crate::scene::{OrbitCamera, SceneTarget};
use crate::stats::SessionStats;
use egui::{Color32, RichText, Ui};
use tamer_study::{Block, Event, PracticeUnit, Stage, Status};
use tamer_training::HaltReason;

/// The play speeds offered.
pub const SPEEDS: [f64; 3] = [1.0, 4.0, 16.0];

/// How far Left and Right move, seconds.
const STEP_SECONDS: f64 = 5.0;

/// What the timeline marks.
#[derive(Clone, Debug, PartialEq)]
enum MarkKind {
    /// Feedback given, with its value and transcript.
    Feedback(f64, Option<String>),
    /// An utterance scored, with its transcript.
    Utterance(String),
    /// An utterance heard but not scored, with why.
    Discarded(String),
    /// A halt, until when.
    Halt(HaltReason, f64),
    /// A stage began.
    Stage(String),
}

#[derive(Clone, Debug, PartialEq)]
struct Mark {
    time: f64,
    kind: MarkKind,
}

/// The viewer's state between frames.
pub struct ReplayApp {
    recording: Recording,
    marks: Vec<Mark>,
    time: f64,
    playing: bool,
    speed: f64,
    camera: OrbitCamera,
    target: SceneTarget,
    cursor: Option<SceneCursor>,
    scene: Option<SceneAt>,
    scene_time: Option<f64>,
    stats: SessionStats,
    stats_records: usize,
    /// Whether the dashboard panel is showing.
    pub dashboard_open: bool,
    clips: Vec<UtteranceClip>,
    sound: Sound,
}

/// Where saved utterances are heard.
enum Sound {
    /// Not asked for (benchmarks, tests, `--no-sound`), or the session saved no audio.
    Off,
    /// A speaker, and the clip last started on it.
    On(tamer_audio::Speaker, Option<String>),
    /// Asked for, but no speaker opened (why).
    Failed(String),
}

impl ReplayApp {
    /// The viewer at the start of `recording`, drawing its scene into `target`.
    pub fn new(recording: Recording, target: SceneTarget) -> Self {
        let marks = marks(&recording);
        let time = recording.time_range().0;
        let mut app = Self {
            recording,
            marks,
            time,
            playing: false,
            speed: 1.0,
            camera: OrbitCamera::default(),
            target,
            cursor: None,
            scene: None,
            scene_time: None,
            stats: SessionStats::default(),
            stats_records: 0,
            dashboard_open: true,
            clips: Vec::new(),
            sound: Sound::Off,
        };
        app.refresh();
        app
    }

    /// The viewer with a scene target nothing draws into, for benchmarks and tests.
    pub fn headless(recording: Recording) -> Self {
        Self::new(
            recording,
            SceneTarget::egui_default(wgpu::TextureFormat::Rgba8Unorm),
        )
    }

    /// Plays the saved utterances at 1x on `device` (an output device id; `None`: the
    /// default). Without a speaker the replay goes on silently and the bar says why.
    pub fn with_sound(mut self, device: Option<&str>) -> Self {
        self.clips = self.recording.utterance_clips();
        if self.clips.is_empty() {
            return self;
        }
        self.sound = match tamer_audio::Speaker::open(device) {
            Ok(speaker) => {
                tracing::info!(device = speaker.device_name(), "replay: speaker opened");
                Sound::On(speaker, None)
            }
            Err(e) => Sound::Failed(crate::error_text(&e)),
        };
        self
    }

    /// Starts the clips whose onset the playhead passed going from `from` to `to` at 1x.
    fn play_clips_between(&mut self, from: f64, to: f64) {
        let Sound::On(speaker, heard) = &mut self.sound else {
            return;
        };
        let Some(clip) = self
            .clips
            .iter()
            .rev()
            .find(|c| c.onset > from && c.onset <= to)
        else {
            return;
        };
        match tamer_audio::load_wav(&clip.path) {
            Ok(audio) => {
                speaker.play(&audio);
                tracing::info!(clip = %clip.path.display(), "replay: playing an utterance");
                *heard = Some(clip.heard.clone());
            }
            // One damaged file silences that utterance, not the rest of the replay.
            Err(e) => *heard = Some(format!("nothing: {}", crate::error_text(&e))),
        }
    }

    fn stop_sound(&self) {
        if let Sound::On(speaker, _) = &self.sound {
            speaker.stop();
        }
    }

    /// The recording shown.
    pub fn recording(&self) -> &Recording {
        &self.recording
    }

    /// The session time shown.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Shows session time `t` (clamped to the recording).
    pub fn seek(&mut self, t: f64) {
        self.stop_sound();
        let (first, last) = self.recording.time_range();
        self.time = t.clamp(first, last);
        self.refresh();
    }

    /// The scene at the time shown, if a training block was running then.
    pub fn scene(&self) -> Option<&SceneAt> {
        self.scene.as_ref()
    }

    /// The dashboard's figures as of the time shown.
    pub fn stats(&self) -> &SessionStats {
        &self.stats
    }

    /// Starts playing at `speed` times real time.
    pub fn play(&mut self, speed: f64) {
        self.speed = speed;
        if !self.playing {
            self.toggle_play();
        }
    }

    /// Whether playback is running.
    pub fn playing(&self) -> bool {
        self.playing
    }

    /// Turns the camera a little, as a benchmark frame's stand-in for a drag.
    pub fn orbit_for_benchmark(&mut self) {
        self.camera.drag(glam::Vec2::new(2.0, 0.0));
    }

    /// Brings the scene and the figures to the time shown.
    fn refresh(&mut self) {
        if self.scene_time != Some(self.time) {
            self.scene = self.recording.scene_at(self.time, &mut self.cursor);
            self.scene_time = Some(self.time);
        }
        let n = self.recording.records_until(self.time);
        if n < self.stats_records {
            self.stats = SessionStats::default();
            self.stats_records = 0;
        }
        for r in &self.recording.records[self.stats_records..n] {
            self.stats.add(r);
        }
        self.stats_records = n;
    }

    /// Draws one frame.
    pub fn ui(&mut self, ui: &mut Ui) {
        self.keyboard(ui);
        if self.playing {
            let dt = f64::from(ui.input(|i| i.stable_dt).min(0.1));
            let end = self.recording.time_range().1;
            let from = self.time;
            self.time = (self.time + dt * self.speed).min(end);
            if self.speed == 1.0 {
                self.play_clips_between(from, self.time);
            }
            if self.time >= end {
                self.playing = false;
            }
            ui.ctx().request_repaint();
        }
        self.refresh();
        egui::Panel::top("replay-bar").show(ui, |ui| self.top_bar(ui));
        egui::Panel::bottom("replay-timeline").show(ui, |ui| self.controls(ui));
        if self.dashboard_open {
            let data = DashboardData {
                stats: &self.stats,
                now: self.time,
                time_left: self.time_left(),
                status: self.status(),
                live: None,
            };
            dashboard::ui(ui, &data);
        }
        match self.scene.as_ref() {
            Some(scene) => {
                let block = scene.block;
                egui::Panel::right("replay-hud")
                    .exact_size(300.0)
                    .show(ui, |ui| self.hud(ui, block));
                let marks = self.stats.latest().map_or(&[][..], |b| &b.feedback[..]);
                let overlay = SceneOverlay {
                    flash: flash_at(marks, self.time),
                    status: self.status(),
                    progress: progress(
                        Some((scene.episode, self.episode_budget(block))),
                        self.time_left(),
                    ),
                };
                scene_view(
                    ui,
                    &mut self.camera,
                    self.target,
                    Some(&scene.snapshot),
                    &overlay,
                );
            }
            None => self.stage_card(ui),
        }
    }

    fn keyboard(&mut self, ui: &Ui) {
        use egui::Key;
        let (toggle, speed, step, home, end, dashboard) = ui.input_mut(|i| {
            (
                i.key_pressed(Key::Space),
                [Key::Num1, Key::Num4, Key::Num6]
                    .iter()
                    .position(|k| i.key_pressed(*k)),
                f64::from(i8::from(i.key_pressed(Key::ArrowRight)))
                    - f64::from(i8::from(i.key_pressed(Key::ArrowLeft))),
                i.key_pressed(Key::Home),
                i.key_pressed(Key::End),
                i.consume_shortcut(&DASHBOARD_SHORTCUT),
            )
        });
        if toggle {
            self.toggle_play();
        }
        if let Some(s) = speed {
            self.speed = SPEEDS[s];
        }
        if step != 0.0 {
            self.seek(self.time + step * STEP_SECONDS);
        }
        let (first, last) = self.recording.time_range();
        if home {
            self.seek(first);
        }
        if end {
            self.seek(last);
        }
        if dashboard {
            self.dashboard_open = !self.dashboard_open;
        }
    }

    fn toggle_play(&mut self) {
        self.stop_sound();
        let (first, last) = self.recording.time_range();
        if !self.playing && self.time >= last {
            self.time = first;
        }
        self.playing = !self.playing;
    }

    fn top_bar(&mut self, ui: &mut Ui) {
        ui.horizontal(|ui| {
            let r = &self.recording;
            ui.label(format!(
                "Replay (read-only): {} | {} | {}",
                r.protocol().title,
                r.participant,
                r.path.display()
            ));
            ui.toggle_value(&mut self.dashboard_open, "Dashboard")
                .on_hover_text("The experimenter's figures as of this time (Ctrl+D)");
            if let Sound::On(speaker, heard) = &self.sound {
                ui.label(format!("Sound: {} (at 1x)", speaker.device_name()));
                if let Some(heard) = heard.as_ref().filter(|_| speaker.is_playing()) {
                    ui.label(format!("Playing: {heard}"));
                }
            }
        });
        // On a line of its own, where the whole reason wraps.
        if let Sound::Failed(why) = &self.sound {
            ui.colored_label(Color32::from_rgb(200, 120, 0), format!("No sound: {why}"));
        }
        if let Some(bytes) = self.recording.torn_bytes {
            ui.colored_label(
                Color32::from_rgb(200, 120, 0),
                format!("The log ends in a torn line of {bytes} bytes, left out."),
            );
        }
        if let Some(m) = self.scene.as_ref().map(|s| s.mismatched).filter(|m| *m > 0) {
            ui.colored_label(
                Color32::RED,
                format!("{m} replayed steps differ from the logged observation."),
            );
        }
    }

    fn controls(&mut self, ui: &mut Ui) {
        let (first, last) = self.recording.time_range();
        ui.horizontal(|ui| {
            let label = if self.playing { "Pause" } else { "Play" };
            if ui.button(label).clicked() {
                self.toggle_play();
            }
            for s in SPEEDS {
                if ui
                    .selectable_label(self.speed == s, format!("{s}x"))
                    .clicked()
                {
                    self.speed = s;
                }
            }
            ui.label(format!(
                "{} / {}",
                minutes_seconds(self.time - first),
                minutes_seconds(last - first)
            ));
            if let Some(span) = self.recording.span_at(self.time) {
                ui.label(format!("Stage {}: {}", span.index + 1, span.name));
            }
        });
        if let Some(t) = self.timeline(ui, first, last) {
            self.seek(t);
        }
    }

    /// The session's timeline: stage bands, halts, feedback ticks and utterance dots, and
    /// the time shown; returns the time clicked or dragged to.
    fn timeline(&self, ui: &mut Ui, first: f64, last: f64) -> Option<f64> {
        let (rect, response) = ui.allocate_exact_size(
            egui::vec2(ui.available_width(), 64.0),
            egui::Sense::click_and_drag(),
        );
        let span = (last - first).max(1e-9);
        let x_of = |t: f64| rect.left() + ((t - first) / span) as f32 * rect.width();
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 2.0, Color32::from_gray(235));
        for (i, s) in self.recording.spans.iter().enumerate() {
            let band = egui::Rect::from_x_y_ranges(
                x_of(s.start)..=x_of(s.end),
                rect.bottom() - 16.0..=rect.bottom(),
            );
            let fill = if matches!(s.stage, Some(Stage::Training(_))) {
                Color32::from_rgb(150, 185, 225)
            } else if i % 2 == 0 {
                Color32::from_gray(200)
            } else {
                Color32::from_gray(180)
            };
            painter.rect_filled(band, 0.0, fill);
        }
        let mut hovered: Option<(f32, &Mark)> = None;
        let pointer = response.hover_pos();
        for m in &self.marks {
            let x = x_of(m.time);
            match &m.kind {
                MarkKind::Feedback(v, _) => {
                    painter.line_segment(
                        [
                            egui::pos2(x, rect.top() + 22.0),
                            egui::pos2(x, rect.bottom() - 18.0),
                        ],
                        egui::Stroke::new(2.0, feedback_color(*v)),
                    );
                }
                MarkKind::Utterance(_) | MarkKind::Discarded(_) => {
                    let color = if matches!(m.kind, MarkKind::Utterance(_)) {
                        Color32::from_rgb(90, 60, 160)
                    } else {
                        Color32::from_gray(120)
                    };
                    painter.circle_filled(egui::pos2(x, rect.top() + 14.0), 3.0, color);
                }
                MarkKind::Halt(_, until) => {
                    painter.rect_filled(
                        egui::Rect::from_x_y_ranges(
                            x..=x_of(*until).max(x + 1.0),
                            rect.top() + 2.0..=rect.top() + 7.0,
                        ),
                        0.0,
                        Color32::from_rgb(230, 150, 30),
                    );
                }
                MarkKind::Stage(_) => {
                    painter.line_segment(
                        [egui::pos2(x, rect.top()), egui::pos2(x, rect.bottom())],
                        egui::Stroke::new(1.0, Color32::from_gray(90)),
                    );
                }
            }
            if let Some(p) = pointer {
                let d = (p.x - x).abs();
                if d < 4.0 && hovered.is_none_or(|(best, _)| d < best) {
                    hovered = Some((d, m));
                }
            }
        }
        let now = x_of(self.time);
        painter.line_segment(
            [egui::pos2(now, rect.top()), egui::pos2(now, rect.bottom())],
            egui::Stroke::new(2.5, Color32::BLACK),
        );
        if let Some((_, m)) = hovered {
            let text = mark_text(m, first);
            response.clone().on_hover_text_at_pointer(text);
        }
        let pressed = response.clicked() || response.dragged();
        pressed
            .then(|| response.interact_pointer_pos())
            .flatten()
            .map(|p| first + f64::from((p.x - rect.left()) / rect.width()).clamp(0.0, 1.0) * span)
    }

    fn hud(&self, ui: &mut Ui, block: Block) {
        let condition = block.condition();
        ui.heading(match block {
            Block::Practice(_) => format!("Practice ({})", condition_name(condition)),
            Block::Condition(c) => condition_name(c),
        });
        if let Some(scene) = &self.scene {
            ui.label(format!("Steps in this episode: {}", scene.steps));
        }
        if let Some(b) = self.stats.latest() {
            ui.label(format!("Feedback so far: {}", b.feedback.len()));
            if let Some(f) = b.feedback.last() {
                ui.label(format!(
                    "Last feedback {:+.1} at {}",
                    f.value,
                    minutes_seconds(f.time - b.started)
                ));
            }
        }
        if let Some(u) = &self.stats.last_utterance {
            ui.label(format!("Last heard: \"{}\"", u.transcript));
        }
    }

    fn stage_card(&self, ui: &mut Ui) {
        egui::CentralPanel::default().show(ui, |ui| {
            ui.vertical_centered(|ui| {
                ui.add_space(60.0);
                let (title, what) = match self.recording.span_at(self.time) {
                    None => ("Before the session".to_owned(), String::new()),
                    Some(span) => (span.name.clone(), stage_description(span.stage.as_ref())),
                };
                ui.heading(RichText::new(title).size(28.0));
                ui.label(RichText::new(what).size(18.0));
                ui.add_space(12.0);
                ui.label("Play, or click the timeline, to move to a training block.");
            });
        });
    }

    /// The episode budget of `block`, as the participant's progress line showed it.
    fn episode_budget(&self, block: Block) -> Option<u32> {
        let p = self.recording.protocol();
        match block {
            Block::Practice(_) => {
                (p.practice.unit == PracticeUnit::Episodes).then_some(p.practice.iterations)
            }
            Block::Condition(_) => p.training.episodes,
        }
    }

    /// Seconds of the block's time budget left at the time shown (experimenter pauses do
    /// not count, as in the session).
    fn time_left(&self) -> Option<f64> {
        let scene = self.scene.as_ref()?;
        let budget = match scene.block {
            Block::Practice(_) => None,
            Block::Condition(_) => self.recording.protocol().training.minutes,
        }? * 60.0;
        let b = self.stats.latest()?;
        let paused_now = match self.stats.halted {
            Some((HaltReason::Experimenter, since)) => self.time - since,
            _ => 0.0,
        };
        let used = self.time - b.started - b.halts.experimenter_seconds - paused_now;
        Some((budget - used).max(0.0))
    }

    /// The halt in force at the time shown, as the session's status.
    fn status(&self) -> Status {
        match self.stats.halted {
            Some((HaltReason::KeyPause, _)) => Status::PausedAfterKey { until: self.time },
            Some((HaltReason::Speaking, since)) => Status::PausedWhileSpeaking { since },
            Some((HaltReason::Experimenter, _)) => Status::PausedByExperimenter,
            None if self.scene.is_some() => Status::Running,
            None => Status::NotTraining,
        }
    }
}

/// What a non-training stage was, for the card shown in its place.
fn stage_description(stage: Option<&Stage>) -> String {
    match stage {
        Some(Stage::Welcome) => "Welcome and consent".into(),
        Some(Stage::Questionnaire {
            instrument,
            condition: Some(c),
        }) => format!("The {instrument} form, after {}", condition_name(*c)),
        Some(Stage::Questionnaire { instrument, .. }) => format!("The {instrument} form"),
        Some(Stage::Instructions(Block::Practice(_))) => "Instructions before practice".into(),
        Some(Stage::Instructions(Block::Condition(c))) => {
            format!("Instructions before {}", condition_name(*c))
        }
        Some(Stage::Training(_)) => "Training".into(),
        Some(Stage::Debrief) => "The debrief".into(),
        None => "A stage this protocol does not list".into(),
    }
}

/// A mark's hover text.
fn mark_text(m: &Mark, first: f64) -> String {
    let at = minutes_seconds(m.time - first);
    match &m.kind {
        MarkKind::Feedback(v, Some(t)) => format!("{at}: feedback {v:+.2}, \"{t}\""),
        MarkKind::Feedback(v, None) => format!("{at}: key feedback {v:+.0}"),
        MarkKind::Utterance(t) => format!("{at}: heard \"{t}\""),
        MarkKind::Discarded(why) => format!("{at}: utterance not scored ({why})"),
        MarkKind::Halt(reason, until) => {
            format!("{at}: halted ({}) for {:.1} s", reason.id(), until - m.time)
        }
        MarkKind::Stage(name) => format!("{at}: {name} begins"),
    }
}

/// The timeline's marks, from the whole log.
fn marks(recording: &Recording) -> Vec<Mark> {
    let mut out: Vec<Mark> = Vec::new();
    let mut open_halt: Option<usize> = None;
    for r in &recording.records {
        let kind = match &r.event {
            Event::Feedback {
                value, transcript, ..
            } => MarkKind::Feedback(*value, transcript.clone()),
            Event::UtteranceScored { transcript, .. } => MarkKind::Utterance(transcript.clone()),
            Event::UtteranceDiscarded { reason, .. } => MarkKind::Discarded(reason.clone()),
            Event::StageStarted { name, .. } => MarkKind::Stage(name.clone()),
            Event::Halted { reason, .. } => {
                open_halt = Some(out.len());
                MarkKind::Halt(*reason, r.time)
            }
            Event::Continued { .. } | Event::TrainingEnded { .. } => {
                if let Some(i) = open_halt.take()
                    && let MarkKind::Halt(_, until) = &mut out[i].kind
                {
                    *until = r.time;
                }
                continue;
            }
            _ => continue,
        };
        out.push(Mark { time: r.time, kind });
    }
    out
}
