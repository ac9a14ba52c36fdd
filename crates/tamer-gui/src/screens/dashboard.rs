//! The experimenter's dashboard, a side panel toggled from the experimenter bar: is the
//! agent learning (episode returns and the greedy evaluation of every block), is the
//! feedback getting through (a timeline of the block's feedback, its rate, its balance and
//! its agreement with H's predictions), is the microphone hearing the participant, and the
//! halts, the time left and the reaction-delay fit. Every figure comes from
//! [`SessionStats`]; the replay viewer draws the same panel for the scrubbed time.

use super::{feedback_color, minutes_seconds};
use crate::stats::{BlockStats, FeedbackMark, SessionStats};
use crate::worker::Published;
use egui::{Color32, RichText, Ui};
use egui_plot::{Line, Plot, PlotPoints, Points};
use tamer_study::{FeedbackSource, Status};
use tamer_training::HaltReason;

/// The panel's width, points.
pub const DASHBOARD_WIDTH: f32 = 440.0;

/// How many recent verdicts the running consistency figure covers.
pub const CONSISTENCY_WINDOW: usize = 20;

/// What the dashboard shows, as of session time `now`.
pub struct DashboardData<'a> {
    /// The log's figures.
    pub stats: &'a SessionStats,
    /// Session time.
    pub now: f64,
    /// Seconds of training left in the block, if it has a time budget.
    pub time_left: Option<f64>,
    /// Whether and why the agent is halted.
    pub status: Status,
    /// The live microphone (level and device), absent in a replay.
    pub live: Option<&'a Published>,
}

/// Draws the dashboard as a left panel.
pub fn ui(ui: &mut Ui, data: &DashboardData<'_>) {
    egui::Panel::left("dashboard")
        .exact_size(DASHBOARD_WIDTH)
        .show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| contents(ui, data));
        });
}

fn contents(ui: &mut Ui, data: &DashboardData<'_>) {
    let stats = data.stats;
    ui.heading("Dashboard");
    ui.strong("Learning");
    learning_curve(ui, stats);
    // The lines' names in their colours, in place of a legend (whose fill costs).
    for (i, b) in stats.blocks.iter().enumerate() {
        ui.colored_label(block_color(i), block_line(b));
    }
    ui.separator();
    ui.strong("Feedback");
    match stats.latest() {
        Some(b) => feedback_section(ui, b, data.now),
        None => {
            ui.label("No training yet.");
        }
    }
    ui.separator();
    ui.strong("Microphone");
    microphone_section(ui, stats, data.live);
    ui.separator();
    ui.strong("Halts and time");
    halts_section(ui, data);
}

/// One block's line: its episodes, last return and evaluation.
pub fn block_line(b: &BlockStats) -> String {
    let mut line = format!("{}: {} episodes", b.name, b.returns.len());
    if let Some(r) = b.returns.last() {
        line.push_str(&format!(", last return {r:.1}"));
    }
    if let Some(e) = b.evaluation {
        line.push_str(&format!(", evaluation {e:.1}"));
    }
    line
}

/// The learning curve's colour for the `i`-th block.
fn block_color(i: usize) -> Color32 {
    const COLORS: [Color32; 5] = [
        Color32::from_rgb(120, 120, 120),
        Color32::from_rgb(40, 110, 200),
        Color32::from_rgb(220, 120, 20),
        Color32::from_rgb(40, 160, 90),
        Color32::from_rgb(170, 60, 170),
    ];
    COLORS[i % COLORS.len()]
}

/// A plot without a background fill or grid lines: under a software rasteriser every
/// drawn pixel costs, and the participant's frame pays for the experimenter's panel.
fn plot(id: &str, height: f32) -> Plot<'_> {
    Plot::new(id)
        .height(height)
        .show_background(false)
        .show_grid(false)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
}

fn learning_curve(ui: &mut Ui, stats: &SessionStats) {
    plot("learning-curve", 140.0)
        .x_axis_label("episode")
        .y_axis_label("return")
        .show(ui, |plot| {
            for (i, b) in stats.blocks.iter().enumerate() {
                let points: Vec<[f64; 2]> = b
                    .returns
                    .iter()
                    .enumerate()
                    .map(|(i, r)| [i as f64 + 1.0, *r])
                    .collect();
                plot.line(
                    Line::new(b.name.clone(), PlotPoints::from(points)).color(block_color(i)),
                );
                if let Some(e) = b.evaluation {
                    let x = b.returns.len() as f64 + 1.0;
                    plot.points(
                        Points::new(format!("{} evaluation", b.name), vec![[x, e]])
                            .radius(5.0)
                            .color(block_color(i)),
                    );
                }
            }
        });
}

/// The feedback-quality figures of a block as of `now`, each a line of text.
pub fn quality_lines(b: &BlockStats, now: f64) -> Vec<String> {
    let (positive, negative) = b.balance();
    let n = b.feedback.len();
    let share = if positive + negative > 0 {
        format!(
            " ({:.0}% positive)",
            100.0 * positive as f64 / (positive + negative) as f64
        )
    } else {
        String::new()
    };
    let last_minute = b
        .feedback
        .iter()
        .filter(|f| f.time > now - 60.0 && f.time <= now)
        .count();
    let mut lines = vec![
        format!(
            "Feedback: {n} ({:.1}/min), {last_minute} in the last minute",
            b.feedback_per_minute(now)
        ),
        format!("Balance: +{positive} / -{negative}{share}"),
    ];
    let (agreed, judged) = b.consistency(usize::MAX);
    let (recent_agreed, recent) = b.consistency(CONSISTENCY_WINDOW);
    lines.push(if judged == 0 {
        "Agrees with H: no verdicts with a prediction".to_owned()
    } else {
        format!(
            "Agrees with H: {agreed} of {judged} ({:.0}%), last {recent}: {:.0}%",
            100.0 * agreed as f64 / judged as f64,
            100.0 * recent_agreed as f64 / recent as f64
        )
    });
    lines
}

fn feedback_section(ui: &mut Ui, b: &BlockStats, now: f64) {
    ui.label(format!("Block: {}", b.name));
    feedback_timeline(ui, b, now);
    for (i, line) in quality_lines(b, now).into_iter().enumerate() {
        // A teacher who disagrees with the network most of the time may be confused.
        let (agreed, judged) = b.consistency(CONSISTENCY_WINDOW);
        let warn = i == 2 && judged >= 5 && agreed * 2 < judged;
        if warn {
            ui.colored_label(Color32::from_rgb(200, 120, 0), line);
        } else {
            ui.label(line);
        }
    }
}

/// The timeline's series, one per sign of the feedback.
const SERIES: [&str; 3] = ["praise", "criticism", "neutral"];

fn series_of(value: f64) -> usize {
    if value > 0.0 {
        0
    } else if value < 0.0 {
        1
    } else {
        2
    }
}

/// The block's feedback as marks at their times (minutes into the block), coloured by
/// value; hovering a spoken mark shows its transcript.
fn feedback_timeline(ui: &mut Ui, b: &BlockStats, now: f64) {
    let started = b.started;
    let groups: Vec<Vec<&FeedbackMark>> = (0..SERIES.len())
        .map(|g| {
            b.feedback
                .iter()
                .filter(|f| series_of(f.value) == g)
                .collect()
        })
        .collect();
    let end = (b.ended.unwrap_or(now) - started) / 60.0;
    plot("feedback-timeline", 110.0)
        .include_x(0.0)
        .include_x(end.max(0.5))
        .include_y(-2.2)
        .include_y(2.2)
        .x_axis_label("minutes into the block")
        .label_formatter(|pos| {
            let egui_plot::HoverPosition::NearDataPoint {
                plot_name, index, ..
            } = pos
            else {
                return None;
            };
            let group = SERIES.iter().position(|name| name == plot_name)?;
            let mark = groups[group].get(*index)?;
            let what = match (&mark.source, &mark.transcript) {
                (FeedbackSource::Speech, Some(t)) => format!("\"{t}\""),
                (FeedbackSource::Speech, None) => "speech".to_owned(),
                (FeedbackSource::Key, _) => "key".to_owned(),
            };
            Some(format!(
                "{:+.2} at {}: {what}",
                mark.value,
                minutes_seconds(mark.time - started)
            ))
        })
        .show(ui, |plot| {
            for (name, marks) in SERIES.iter().zip(&groups) {
                if marks.is_empty() {
                    continue;
                }
                let color = feedback_color(marks[0].value);
                let points: Vec<[f64; 2]> = marks
                    .iter()
                    .map(|f| [(f.time - started) / 60.0, f.value])
                    .collect();
                plot.points(
                    Points::new(*name, points)
                        .color(color)
                        .radius(4.0)
                        .stems(0.0),
                );
            }
        });
}

fn microphone_section(ui: &mut Ui, stats: &SessionStats, live: Option<&Published>) {
    if let Some(last) = live {
        super::mic_line(ui, last);
    }
    ui.label(format!(
        "Utterances heard: {}, scored: {}",
        stats.heard, stats.scored
    ));
    match &stats.last_utterance {
        Some(u) => {
            ui.label(format!("Last: \"{}\"", u.transcript));
            ui.label(format!(
                "Score {:+.2}, scored {:.2} s after speech ended",
                u.score, u.latency
            ));
        }
        None => {
            ui.label("Last: nothing scored yet");
        }
    }
}

/// The halt counts of a block and the time spent halted.
pub fn halts_line(b: &BlockStats) -> String {
    format!(
        "Halts: {} after keys, {} while speaking, {} by the experimenter ({:.1} s halted)",
        b.halts.key, b.halts.speaking, b.halts.experimenter, b.halts.seconds
    )
}

/// The reaction-delay fit as a line of text.
pub fn reaction_line(stats: &SessionStats) -> String {
    match stats.reaction {
        None => "Reaction delay: not fitted yet".to_owned(),
        Some(fit) => match (fit.delay, fit.correlation) {
            (Some(d), Some(r)) => format!(
                "Reaction delay: {d:.2} s (r = {r:.2}, {} practice events)",
                fit.events
            ),
            _ => format!(
                "Reaction delay: not measured ({} practice events; the configured window is used)",
                fit.events
            ),
        },
    }
}

fn halts_section(ui: &mut Ui, data: &DashboardData<'_>) {
    let stats = data.stats;
    if let Some(b) = stats.latest() {
        ui.label(halts_line(b));
    }
    if let Some((reason, since)) = stats.halted {
        let why = match reason {
            HaltReason::KeyPause => "after a key",
            HaltReason::Speaking => "while speaking",
            HaltReason::Experimenter => "by the experimenter",
        };
        ui.label(
            RichText::new(format!(
                "Halted {why} for {:.1} s",
                (data.now - since).max(0.0)
            ))
            .strong(),
        );
    } else if data.status == Status::Running {
        ui.label("Running");
    }
    if let Some(left) = data.time_left {
        ui.label(format!("Time left: {}", minutes_seconds(left)));
    }
    ui.label(reaction_line(stats));
}
