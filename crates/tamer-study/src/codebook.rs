//! The export's codebook: `codebook.json`, what every column of every table means.
//!
//! A table read months later, or by someone who did not run the study, is only as good as
//! what its columns are known to mean, so [`crate::export::export`] writes, beside the CSV
//! files, one entry per column of each header it wrote, in header order:
//! ```json
//! {"tables": [{"file": "sessions.csv", "row": "one session log ...",
//!              "columns": [{"name": "status", "type": "category",
//!                           "values": ["finished", "aborted", "consent_declined", "incomplete"],
//!                           "description": "How the session ended: ..."}, ...]}, ...]}
//! ```
//! `type` is `integer`, `number`, `text` or `category` (one of `values`); `unit` is given
//! where a number has one. An empty cell is a missing value in every column.
//!
//! The fixed columns are described here, in `tables()`: a column added to the export needs
//! its one line there. The questionnaire columns of `participants.csv` and `outcomes.csv`
//! (one per score or category of a form filled in outside a condition) depend on the forms
//! a protocol gives, so they are described from the forms themselves: the instrument file
//! each session's protocol names (title, subscale, item text, response scale and range),
//! and, where that file cannot be found any more, the score's name and form id from the log.
//! A column with no entry is listed with type `undocumented` and an empty description, so
//! the export still runs and the gap is plain (the codebook test fails on it).

use crate::StudyError;
use crate::protocol::QuestionnaireSchedule;
use crate::record::{Event, read_log};
use serde::Serialize;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use tamer_env::EnvKind;
use tamer_learner::Condition;
use tamer_questionnaires::{Aggregate, Instrument, Item, ResponseScale, ScoringKey};

/// The codebook's file name in the export folder.
pub const CODEBOOK_FILE: &str = "codebook.json";

/// What a column holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
enum Kind {
    /// Whole numbers.
    Integer,
    /// Numbers, possibly fractional.
    Number,
    /// Free text or identifiers.
    Text,
    /// One of the entry's `values`.
    Category,
    /// A column the codebook has no entry for.
    Undocumented,
}

/// One column's entry.
#[derive(Clone, Debug, PartialEq, Serialize)]
struct Column {
    name: String,
    #[serde(rename = "type")]
    kind: Kind,
    #[serde(skip_serializing_if = "Option::is_none")]
    unit: Option<String>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    values: Vec<String>,
    description: String,
}

impl Column {
    fn new(name: &str, kind: Kind, description: impl Into<String>) -> Self {
        Self {
            name: name.to_owned(),
            kind,
            unit: None,
            values: Vec::new(),
            description: description.into(),
        }
    }

    fn unit(mut self, unit: &str) -> Self {
        self.unit = Some(unit.to_owned());
        self
    }
}

fn integer(name: &str, description: &str) -> Column {
    Column::new(name, Kind::Integer, description)
}

fn number(name: &str, description: &str) -> Column {
    Column::new(name, Kind::Number, description)
}

fn text(name: &str, description: &str) -> Column {
    Column::new(name, Kind::Text, description)
}

fn category<S: Into<String>>(
    name: &str,
    values: impl IntoIterator<Item = S>,
    description: &str,
) -> Column {
    Column {
        values: values.into_iter().map(Into::into).collect(),
        ..Column::new(name, Kind::Category, description)
    }
}

/// One table's entry.
#[derive(Clone, Debug, PartialEq, Serialize)]
struct Table {
    file: String,
    row: String,
    columns: Vec<Column>,
}

/// The whole file.
#[derive(Serialize)]
struct Codebook {
    tables: Vec<Table>,
}

/// A table's fixed columns, and whether the participant's questionnaire columns follow them.
struct Fixed {
    file: &'static str,
    row: &'static str,
    columns: Vec<Column>,
    covariates: bool,
}

// Columns several tables share, described once.
fn participant() -> Column {
    text(
        "participant",
        "The participant id the session was started with (e.g. P07), also the log's folder name.",
    )
}

fn protocol() -> Column {
    text(
        "protocol",
        "The id of the protocol the session ran (its `id` field; the log's folder under the data directory).",
    )
}

fn domain() -> Column {
    category(
        "domain",
        EnvKind::ALL.map(EnvKind::id),
        "The task the agent was taught (the protocol's `domain.env`).",
    )
}

fn condition(description: &str) -> Column {
    category("condition", Condition::ALL.map(Condition::id), description)
}

fn trained() -> Column {
    condition("The condition trained: the learner and how the participant gave feedback.")
}

fn condition_position() -> Column {
    integer(
        "condition_position",
        "Where the condition came in the participant's order, 1-based.",
    )
}

fn form_condition() -> Column {
    condition(
        "The condition just finished, for a form given after a condition; empty for forms given before or after all conditions.",
    )
}

fn instrument() -> Column {
    text(
        "instrument",
        "The form's id: its file name in the protocol's questionnaire folder, without `.json`.",
    )
}

fn agent_score() -> Column {
    number(
        "agent_score",
        "Mean return of the greedy evaluation runs after the condition (the condition's agent score); empty when it was not evaluated.",
    )
}

/// The action names spoken advice can name, over every domain.
fn action_names() -> Vec<&'static str> {
    let env_actions = |k: EnvKind| -> Vec<&'static str> {
        let env = tamer_env::make_env(k);
        env.spec().actions.iter().map(|a| a.name).collect()
    };
    EnvKind::ALL.into_iter().flat_map(env_actions).collect()
}

/// Every table the export writes and its fixed columns. A new column is one line in its
/// table's list; the order here does not matter (the codebook follows the header).
fn tables() -> Vec<Fixed> {
    vec![
        Fixed {
            file: "participants.csv",
            row: "one participant (one session log)",
            covariates: true,
            columns: vec![
                participant(),
                protocol(),
                domain(),
                integer(
                    "number",
                    "The participant number the condition order derives from (the id's trailing number).",
                ),
                text(
                    "order",
                    "The conditions in the order the participant was to train them: condition ids separated by spaces.",
                ),
            ],
        },
        Fixed {
            file: "sessions.csv",
            row: "one session log (one participant), however often it was resumed",
            covariates: false,
            columns: vec![
                participant(),
                protocol(),
                text(
                    "protocol_file",
                    "The protocol file the session started from, as its path was given then.",
                ),
                text(
                    "protocol_sha256",
                    "SHA-256 (hex) of the protocol text the session last ran on (after an accepted protocol change, the new text's); empty in logs written before it was recorded.",
                ),
                domain(),
                category(
                    "status",
                    ["finished", "aborted", "consent_declined", "incomplete"],
                    "How the session ended: it reached its end, the experimenter aborted it, the participant declined consent, or the log stops before any of these (a session interrupted and not resumed, or still running).",
                ),
                integer(
                    "resumes",
                    "How many times the session was resumed after an interruption.",
                ),
                integer(
                    "events",
                    "Records in the log, those of episodes trained again after a resume included.",
                ),
                number(
                    "session_seconds",
                    "Session clock time of the log's last record: the session's length, continued across resumes.",
                )
                .unit("seconds"),
                number(
                    "started_unix",
                    "Wall-clock time the session started, seconds since the Unix epoch (0 in logs written before wall time was recorded).",
                )
                .unit("seconds"),
                integer(
                    "torn_bytes",
                    "Bytes of a torn (unfinished) last line of the log, left out of every table; 0 for an intact log.",
                )
                .unit("bytes"),
                number(
                    "reaction_delay",
                    "The participant's reaction delay, fitted at the end of practice as the delay at which their feedback agreed best with the domain oracle; empty when not measured (no practice, or too little feedback in it).",
                )
                .unit("seconds"),
                text(
                    "started_at",
                    "When the session started, ISO 8601 (RFC 3339) in UTC, to the millisecond; empty in logs written before provenance was recorded.",
                ),
                text(
                    "tamer_lab_version",
                    "The tamer-lab version that last ran the session (the start's, or the last resume's).",
                ),
                text(
                    "git_commit",
                    "The git commit that build was made from; empty for a build made outside a git checkout.",
                ),
                text(
                    "models",
                    "The installed models it ran with: `file=sha256` pairs (paths relative to the models folder) joined by `;`, from the models' manifest; empty when none were installed.",
                ),
                text(
                    "audio_device",
                    "The audio input the session listened on: the sound system's device name, or the headless script's recordings; empty when it had none.",
                ),
                integer(
                    "audio_sample_rate",
                    "The rate that input delivered, before resampling to Whisper's 16 kHz; empty when there was none.",
                )
                .unit("Hz"),
                text(
                    "lsl_stream",
                    "The Lab Streaming Layer marker stream the session last ran with (`--lsl`): its name; empty when it sent no markers.",
                ),
                number(
                    "lsl_clock_offset",
                    "LSL's clock minus the session clock when that run attached the stream: a marker at session time t is stamped t + lsl_clock_offset; empty without markers.",
                )
                .unit("seconds"),
            ],
        },
        Fixed {
            file: "conditions.csv",
            row: "one condition a participant trained to the end of its training",
            covariates: false,
            columns: vec![
                participant(),
                domain(),
                trained(),
                condition_position(),
                integer("episodes", "Training episodes completed in the condition."),
                number(
                    "training_seconds",
                    "Training time the condition used, experimenter pauses excluded (what its time budget counts).",
                )
                .unit("seconds"),
                category(
                    "end_reason",
                    ["episodes", "minutes", "experimenter"],
                    "Why training ended: the episode budget or the time budget was spent, or the experimenter skipped to the questionnaire.",
                ),
                integer(
                    "feedback_events",
                    "Feedback events that reached the learner in the condition: key_feedback + speech_feedback (advice not counted).",
                ),
                integer("key_feedback", "Of the feedback events, those from a feedback key."),
                integer(
                    "speech_feedback",
                    "Of the feedback events, those from a scored utterance.",
                ),
                integer(
                    "advice_events",
                    "Spoken advice that reached the learner (one per advising utterance); an utterance that also judged counts in speech_feedback too.",
                ),
                agent_score(),
            ],
        },
        Fixed {
            file: "episodes.csv",
            row: "one training episode of a condition (practice excluded)",
            covariates: false,
            columns: vec![
                participant(),
                domain(),
                trained(),
                condition_position(),
                integer(
                    "episode",
                    "The episode's number within the condition's training, 0-based.",
                ),
                number(
                    "episode_return",
                    "Sum of the environment's rewards over the episode.",
                ),
                integer("steps", "Agent steps in the episode."),
                number(
                    "training_seconds",
                    "Training time of the condition used by the episode's end, counted from the condition's start, experimenter pauses excluded.",
                )
                .unit("seconds"),
            ],
        },
        Fixed {
            file: "evaluations.csv",
            row: "one greedy evaluation run after a condition",
            covariates: false,
            columns: vec![
                participant(),
                domain(),
                trained(),
                condition_position(),
                integer("run", "The run's number, 0-based."),
                number(
                    "episode_return",
                    "Return of the run: the learnt agent acting greedily, without feedback.",
                ),
            ],
        },
        Fixed {
            file: "feedback.csv",
            row: "one feedback or advice event that reached the learner in a condition (practice excluded)",
            covariates: false,
            columns: vec![
                participant(),
                domain(),
                trained(),
                condition_position(),
                number(
                    "time",
                    "Session clock time the event is credited from: the key press, or the speech onset.",
                )
                .unit("seconds"),
                number(
                    "arrived",
                    "Session clock time it reached the learner (for speech, after transcription and scoring).",
                )
                .unit("seconds"),
                integer(
                    "step",
                    "Agent steps of the condition taken before it arrived.",
                ),
                category(
                    "source",
                    ["key", "speech"],
                    "Where it came from: a feedback key, or an utterance.",
                ),
                number(
                    "value",
                    "The feedback h in [-2, 2]: the key's value in the protocol, or the utterance's sentiment score clamped to that range; empty for advice.",
                ),
                category(
                    "advice",
                    action_names(),
                    "The action spoken advice named (language with advice), by the environment's name for it; empty for feedback.",
                ),
                text(
                    "transcript",
                    "What the transcriber heard, for speech; empty for keys.",
                ),
                text(
                    "audio",
                    "The utterance's recording, a 16 kHz mono WAV from its onset to its end, relative to the export folder (audio/<protocol>/<participant>/<block>-<seq>.wav, seq being the utterance's record in the log); empty for keys, for a protocol with save_utterance_audio off, and in an export made with --without-recordings.",
                ),
                integer(
                    "credited_pairs",
                    "State-action pairs the feedback was credited to (for advice, the states it was credited at).",
                ),
                number(
                    "oracle_value",
                    "The domain oracle's verdict (tamer-teacher, [-2, 2]) on the last step shown at or before `time`, or for advice on the advised action in that step's state; empty when no step had been shown.",
                ),
            ],
        },
        Fixed {
            file: "questionnaire_items.csv",
            row: "one answered item of a submitted form",
            covariates: false,
            columns: vec![
                participant(),
                instrument(),
                form_condition(),
                text("item", "The item's id within the form."),
                integer(
                    "position",
                    "The item's place on the form as shown, 1-based; empty in logs written before it was recorded.",
                ),
                text(
                    "response",
                    "The answer: a number (scale point, slider position or typed number) or the chosen choice's id.",
                ),
                text(
                    "text",
                    "The participant's own words, for a choice that asks for them (e.g. self-described gender); otherwise empty.",
                ),
            ],
        },
        Fixed {
            file: "questionnaire_scores.csv",
            row: "one score of a submitted form",
            covariates: false,
            columns: vec![
                participant(),
                instrument(),
                form_condition(),
                text(
                    "score",
                    "The score's name as the form's scoring key gives it (e.g. sus, raw_tlx, nars_s1, or an item id for a recorded answer).",
                ),
                number("value", "The score, for a numeric one; empty for a category."),
                text(
                    "category",
                    "The chosen choice's id, for a choice recorded as a category (e.g. gender); empty for numeric scores.",
                ),
            ],
        },
        Fixed {
            file: "outcomes.csv",
            row: "one condition of a participant that has an agent score or a SUS or TLX form, then the participant's questionnaire columns as in participants.csv",
            covariates: true,
            columns: vec![
                participant(),
                domain(),
                trained(),
                condition_position(),
                number(
                    "sus",
                    "SUS usability score (score `sus`, 0 to 100) of the form filled in after the condition; empty when none was.",
                ),
                number(
                    "tlx_raw",
                    "Raw NASA-TLX workload (score `raw_tlx`: the mean of the six ratings, 0 to 100) of the form filled in after the condition; empty when none was.",
                ),
                number(
                    "tlx_weighted",
                    "Weighted NASA-TLX workload (score `weighted_tlx`, 0 to 100) of the form filled in after the condition; empty for the ratings-only form or none.",
                ),
                agent_score(),
            ],
        },
    ]
}

/// What the sessions' forms filled in outside a condition tell about the questionnaire
/// columns: one per instrument id, in the order first met.
struct Form {
    id: String,
    /// The instrument file, when the session's protocol still leads to it.
    instrument: Option<Instrument>,
    /// Names of numeric scores the forms gave.
    values: BTreeSet<String>,
    /// Names of categories the forms gave.
    categories: BTreeSet<String>,
}

/// Gathers the forms filled in outside a condition (the export's covariates) from the logs.
/// A log that cannot be read is passed over: the export has already reported it.
fn forms(logs: &[PathBuf]) -> Vec<Form> {
    let mut forms: Vec<Form> = Vec::new();
    for log in logs {
        let Ok(contents) = read_log(log) else {
            continue;
        };
        let (mut file, mut text) = (String::new(), None);
        for record in &contents.records {
            match &record.event {
                Event::SessionStarted {
                    protocol_file,
                    protocol_text,
                    ..
                } => (file, text) = (protocol_file.clone(), protocol_text.clone()),
                Event::ProtocolChangeAccepted { text: now, .. } => text = Some(now.clone()),
                Event::Questionnaire {
                    instrument,
                    condition: None,
                    scores,
                    ..
                } => {
                    let i = match forms.iter().position(|f| &f.id == instrument) {
                        Some(i) => i,
                        None => {
                            forms.push(Form {
                                id: instrument.clone(),
                                instrument: None,
                                values: BTreeSet::new(),
                                categories: BTreeSet::new(),
                            });
                            forms.len() - 1
                        }
                    };
                    let form = &mut forms[i];
                    form.values.extend(scores.values.keys().cloned());
                    form.categories.extend(scores.categories.keys().cloned());
                    if form.instrument.is_none() {
                        form.instrument = load_instrument(&file, text.as_deref(), instrument);
                    }
                }
                _ => {}
            }
        }
    }
    forms
}

/// The instrument `id` of the protocol a session ran on: its text as logged (or, in logs
/// that lack it, the file), whose questionnaire folder is relative to the protocol file as
/// in [`crate::Protocol::questionnaire_dir`]. Only that section is read, not the whole
/// protocol validated: an old log's text need not pass today's checks to name its forms.
fn load_instrument(protocol_file: &str, text: Option<&str>, id: &str) -> Option<Instrument> {
    let text = match text {
        Some(text) => text.to_owned(),
        None => std::fs::read_to_string(protocol_file).ok()?,
    };
    let raw: serde_json::Value = serde_json::from_str(&text).ok()?;
    let schedule: QuestionnaireSchedule =
        serde_json::from_value(raw.get("questionnaires")?.clone()).ok()?;
    let base = Path::new(protocol_file).parent().unwrap_or(Path::new("."));
    Instrument::load(base.join(schedule.dir).join(format!("{id}.json"))).ok()
}

/// Which score of a form a questionnaire column holds (see the export's `covariate`).
enum Origin<'a> {
    /// A numeric score (for an ordered choice, the chosen answer's value).
    Score(&'a str),
    /// The chosen choice's id of an item whose value is under the item's own name.
    Label(&'a str),
    /// The chosen choice's id of an item recorded as a category only.
    Category(&'a str),
    /// The export's NARS total, nars_s1 + nars_s2 + nars_s3.
    NarsTotal,
}

/// The score of `form` a column called `name` holds, if it is one.
fn origin<'a>(form: &Form, name: &'a str) -> Option<Origin<'a>> {
    if name == "nars_total"
        && ["nars_s1", "nars_s2", "nars_s3"]
            .iter()
            .all(|s| form.values.contains(*s))
    {
        Some(Origin::NarsTotal)
    } else if form.values.contains(name) {
        Some(Origin::Score(name))
    } else if form.categories.contains(name) {
        Some(Origin::Category(name))
    } else {
        let stem = name.strip_suffix("_label")?;
        (form.values.contains(stem) && form.categories.contains(stem))
            .then_some(Origin::Label(stem))
    }
}

/// The form and score behind a questionnaire column: its bare name is the first form's to
/// give it, and `<form id>_<name>` a later form's that gave the same name.
fn resolve<'a, 'n>(forms: &'a [Form], column: &'n str) -> Option<(&'a Form, Origin<'n>)> {
    let bare = forms.iter().find_map(|f| origin(f, column).map(|o| (f, o)));
    bare.or_else(|| {
        forms.iter().find_map(|f| {
            let rest = column.strip_prefix(f.id.as_str())?.strip_prefix('_')?;
            origin(f, rest).map(|o| (f, o))
        })
    })
}

fn plain(x: f64) -> String {
    format!("{x}")
}

/// An item's smallest and largest numeric answer, where its scale has numbers.
fn item_range(scale: &ResponseScale) -> Option<(f64, f64)> {
    match scale {
        ResponseScale::Likert { points } => {
            Some((points.first()?.value as f64, points.last()?.value as f64))
        }
        ResponseScale::Slider { min, max, .. } | ResponseScale::Number { min, max, .. } => {
            Some((*min, *max))
        }
        ResponseScale::Choice { choices } => {
            let values = choices.iter().filter_map(|c| c.value);
            let lo = values.clone().reduce(f64::min)?;
            Some((lo, values.reduce(f64::max)?))
        }
        ResponseScale::Pairwise { .. } => None,
    }
}

/// Whether every numeric answer of the item is a whole number.
fn whole(scale: &ResponseScale) -> bool {
    match scale {
        ResponseScale::Likert { .. } => true,
        ResponseScale::Number { integer, .. } => *integer,
        ResponseScale::Slider { min, step, .. } => min.fract() == 0.0 && step.fract() == 0.0,
        ResponseScale::Choice { choices } => choices
            .iter()
            .filter_map(|c| c.value)
            .all(|v| v.fract() == 0.0),
        ResponseScale::Pairwise { .. } => false,
    }
}

fn range(lo: f64, hi: f64) -> String {
    format!("; range {} to {}", plain(lo), plain(hi))
}

/// The form's title and id, as descriptions name it.
fn title(inst: &Instrument) -> String {
    format!("the form \"{}\" ({})", inst.title, inst.id)
}

/// A numeric score's entry, from its form's scoring key or item.
fn score_column(name: &str, inst: &Instrument, score: &str) -> Column {
    let of = title(inst);
    let item_ranges = |ids: &[String]| -> Option<Vec<(f64, f64)>> {
        ids.iter()
            .map(|id| item_range(&inst.item(id)?.scale))
            .collect()
    };
    match &inst.scoring {
        ScoringKey::Sum { subscales, .. } => {
            if let Some(s) = subscales.iter().find(|s| s.id == score) {
                let (what, integral) = match s.aggregate {
                    Aggregate::Sum => ("sum", true),
                    Aggregate::Mean => ("mean", false),
                };
                let integral = integral
                    && s.items
                        .iter()
                        .all(|id| inst.item(id).is_some_and(|i| whole(&i.scale)));
                let reversed = if s.reverse.is_empty() {
                    String::new()
                } else {
                    format!(" ({} reverse-keyed)", s.reverse.join(", "))
                };
                let bounds = item_ranges(&s.items).map_or_else(String::new, |r| {
                    let n = match s.aggregate {
                        Aggregate::Sum => 1.0,
                        Aggregate::Mean => r.len() as f64,
                    };
                    let lo: f64 = r.iter().map(|(lo, _)| lo).sum();
                    let hi: f64 = r.iter().map(|(_, hi)| hi).sum();
                    range(lo / n, hi / n)
                });
                let kind = if integral {
                    Kind::Integer
                } else {
                    Kind::Number
                };
                let description = format!(
                    "Subscale \"{}\" of {of}: the {what} of its items {}{reversed}{bounds}.",
                    s.label,
                    s.items.join(", ")
                );
                return Column::new(name, kind, description);
            }
        }
        ScoringKey::NasaTlx { ratings, pairs } => {
            let bounds = item_ranges(ratings).map_or_else(String::new, |r| {
                let n = r.len() as f64;
                range(
                    r.iter().map(|(lo, _)| lo).sum::<f64>() / n,
                    r.iter().map(|(_, hi)| hi).sum::<f64>() / n,
                )
            });
            if score == "raw_tlx" {
                let description = format!(
                    "Raw TLX workload of {of}: the mean of its {} ratings{bounds}.",
                    ratings.len()
                );
                return Column::new(name, Kind::Number, description);
            }
            if score == "weighted_tlx" {
                let description = format!(
                    "Weighted TLX workload of {of} (Hart & Staveland 1988): each rating weighted by how often it was chosen in the {} pairwise comparisons{bounds}.",
                    pairs.len()
                );
                return Column::new(name, Kind::Number, description);
            }
            if let Some(rating) = score.strip_prefix("weight_").and_then(|r| inst.item(r)) {
                let description = format!(
                    "Weight of the rating `{}` on {of}: how often it was chosen in the {} pairwise comparisons{}.",
                    rating.id,
                    pairs.len(),
                    range(0.0, (ratings.len() - 1) as f64)
                );
                return Column::new(name, Kind::Integer, description);
            }
        }
        ScoringKey::Sus { .. } if score == "sus" => {
            let description = format!(
                "SUS usability score of {of} (Brooke 1996): 2.5 times the sum of the ten items' scores{}.",
                range(0.0, 100.0)
            );
            return Column::new(name, Kind::Number, description);
        }
        _ => {}
    }
    match inst.item(score) {
        Some(item) => item_column(name, inst, item),
        None => Column::new(
            name,
            Kind::Number,
            format!("Score `{score}` of {of}, which its scoring key gives."),
        ),
    }
}

/// A numeric answer's entry: the item's text and scale.
fn item_column(name: &str, inst: &Instrument, item: &Item) -> Column {
    let kind = if whole(&item.scale) {
        Kind::Integer
    } else {
        Kind::Number
    };
    let (scale, unit) = match &item.scale {
        ResponseScale::Likert { points } => {
            let end = |p: Option<&tamer_questionnaires::ScalePoint>| {
                p.map_or_else(String::new, |p| match &p.label {
                    Some(label) => format!("{} ({label})", p.value),
                    None => p.value.to_string(),
                })
            };
            (
                format!(
                    "a scale point from {} to {}",
                    end(points.first()),
                    end(points.last())
                ),
                None,
            )
        }
        ResponseScale::Slider {
            min,
            max,
            step,
            low_label,
            high_label,
        } => (
            format!(
                "a slider position from {} ({low_label}) to {} ({high_label}) in steps of {}",
                plain(*min),
                plain(*max),
                plain(*step)
            ),
            None,
        ),
        ResponseScale::Number { min, max, unit, .. } => (
            format!("a number from {} to {}", plain(*min), plain(*max)),
            unit.clone(),
        ),
        ResponseScale::Choice { choices } => {
            let scored: Vec<String> = choices
                .iter()
                .filter_map(|c| c.value.map(|v| format!("{} = {}", c.id, plain(v))))
                .collect();
            let unscored: Vec<&str> = choices
                .iter()
                .filter(|c| c.value.is_none())
                .map(|c| c.id.as_str())
                .collect();
            let none = if unscored.is_empty() {
                String::new()
            } else {
                format!("; no value for {}", unscored.join(", "))
            };
            (
                format!("the chosen answer's value ({}){none}", scored.join(", ")),
                None,
            )
        }
        ResponseScale::Pairwise { options } => (
            format!("the option chosen, {} or {}", options[0].id, options[1].id),
            None,
        ),
    };
    let mut column = Column::new(
        name,
        kind,
        format!("Answer to \"{}\" on {}: {scale}.", item.text, title(inst)),
    );
    column.unit = unit;
    column
}

/// A chosen category's entry: the item's choices; `value_column` names the column with
/// the answer's value, for an ordered choice.
fn category_column(
    name: &str,
    inst: &Instrument,
    item: &str,
    value_column: Option<&str>,
) -> Option<Column> {
    let item = inst.item(item)?;
    let ResponseScale::Choice { choices } = &item.scale else {
        return None;
    };
    let value = value_column.map_or_else(String::new, |c| format!("; its value is in `{c}`"));
    Some(category(
        name,
        choices.iter().map(|c| c.id.clone()),
        &format!(
            "The answer chosen to \"{}\" on {}, by the choice's id{value}.",
            item.text,
            title(inst)
        ),
    ))
}

/// A questionnaire column's entry, from its form; the log's names alone where the form's
/// file is not found.
fn covariate_column(forms: &[Form], name: &str) -> Column {
    let Some((form, origin)) = resolve(forms, name) else {
        return undocumented(name);
    };
    let missing = format!(
        "the form `{}` (its file was not found when exporting, so no more is known)",
        form.id
    );
    match (origin, &form.instrument) {
        (Origin::Score(score), Some(inst)) => score_column(name, inst, score),
        (Origin::Score(score), None) => {
            Column::new(name, Kind::Number, format!("Score `{score}` of {missing}."))
        }
        (Origin::NarsTotal, inst) => {
            let parts = ["nars_s1", "nars_s2", "nars_s3"];
            let bounds = inst
                .as_ref()
                .and_then(|inst| {
                    let ScoringKey::Sum { subscales, .. } = &inst.scoring else {
                        return None;
                    };
                    let mut lo = 0.0;
                    let mut hi = 0.0;
                    for part in parts {
                        let s = subscales.iter().find(|s| s.id == part)?;
                        for id in &s.items {
                            let (a, b) = item_range(&inst.item(id)?.scale)?;
                            (lo, hi) = (lo + a, hi + b);
                        }
                    }
                    Some(range(lo, hi))
                })
                .unwrap_or_default();
            let of = inst.as_ref().map_or(missing, title);
            Column::new(
                name,
                Kind::Integer,
                format!(
                    "NARS total of {of}: nars_s1 + nars_s2 + nars_s3, added by the export{bounds}."
                ),
            )
        }
        (Origin::Label(item), inst) => {
            let stem = &name[..name.len() - "_label".len()];
            inst.as_ref()
                .and_then(|inst| category_column(name, inst, item, Some(stem)))
                .unwrap_or_else(|| {
                    text(
                        name,
                        &format!("The chosen answer's id to item `{item}` of {missing}."),
                    )
                })
        }
        (Origin::Category(item), inst) => inst
            .as_ref()
            .and_then(|inst| category_column(name, inst, item, None))
            .unwrap_or_else(|| {
                text(
                    name,
                    &format!("The chosen answer's id to item `{item}` of {missing}."),
                )
            }),
    }
}

/// The entry of a column the codebook does not know: listed, so the gap shows.
fn undocumented(name: &str) -> Column {
    Column::new(name, Kind::Undocumented, "")
}

/// Describes `tables` (each written file's name and header) and writes
/// `<out>/codebook.json`; the questionnaire columns are described from the forms the
/// sessions in `logs` filled in. Returns the file and its number of column entries.
pub fn write(
    out: &Path,
    tables: &[(&str, &[String])],
    logs: &[PathBuf],
) -> Result<(PathBuf, usize), StudyError> {
    let known = self::tables();
    let forms = forms(logs);
    let mut entries = 0;
    let tables = tables
        .iter()
        .map(|&(file, header)| {
            let fixed = known.iter().find(|t| t.file == file);
            let columns: Vec<Column> = header
                .iter()
                .map(|name| {
                    let entry = fixed.and_then(|t| t.columns.iter().find(|c| &c.name == name));
                    match entry {
                        Some(c) => c.clone(),
                        None if fixed.is_some_and(|t| t.covariates) => {
                            covariate_column(&forms, name)
                        }
                        None => undocumented(name),
                    }
                })
                .collect();
            entries += columns.len();
            Table {
                file: file.to_owned(),
                row: fixed.map_or_else(String::new, |t| t.row.to_owned()),
                columns,
            }
        })
        .collect();
    let path = out.join(CODEBOOK_FILE);
    let json = serde_json::to_string_pretty(&Codebook { tables }).expect("plain data");
    std::fs::write(&path, json + "\n").map_err(|source| StudyError::Io {
        path: path.clone(),
        source,
    })?;
    Ok((path, entries))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{SessionLog, log_path};

    /// The headers of a real export (a session that declined consent writes every header).
    fn headers() -> Vec<(String, Vec<String>)> {
        let dir = tempfile::tempdir().unwrap();
        let mut log = SessionLog::create(&log_path(dir.path(), "demo", "P01"), "P01").unwrap();
        let started = Event::SessionStarted {
            protocol: "demo".into(),
            protocol_file: "demo.json".into(),
            participant: "P01".into(),
            number: 1,
            domain: "mountain-car".into(),
            order: vec![Condition::Nlp],
            protocol_sha256: None,
            protocol_text: None,
            provenance: None,
        };
        log.append(0.0, started).unwrap();
        log.append(1.0, Event::ConsentDeclined).unwrap();
        let out = dir.path().join("out");
        let summary =
            crate::export::export(dir.path(), &out, crate::export::Recordings::Include).unwrap();
        summary
            .tables
            .iter()
            .filter(|(path, _)| path.extension().is_some_and(|e| e == "csv"))
            .map(|(path, _)| {
                let mut reader = csv::Reader::from_path(path).unwrap();
                let header = reader.headers().unwrap().iter().map(str::to_owned);
                let file = path.file_name().unwrap().to_string_lossy().into_owned();
                (file, header.collect())
            })
            .collect()
    }

    #[test]
    fn every_described_table_and_fixed_column_is_one_the_export_writes() {
        let written = headers();
        let known = tables();
        let files: Vec<&str> = written.iter().map(|(f, _)| f.as_str()).collect();
        let described: Vec<&str> = known.iter().map(|t| t.file).collect();
        assert_eq!(
            files, described,
            "the codebook's tables, in the export's order"
        );
        for (t, (_, header)) in known.iter().zip(&written) {
            for c in &t.columns {
                assert!(
                    header.contains(&c.name),
                    "{} describes `{}`, which the export does not write: {header:?}",
                    t.file,
                    c.name
                );
                assert!(!c.description.is_empty(), "{} {}", t.file, c.name);
                assert_eq!(c.kind == Kind::Category, !c.values.is_empty());
            }
            // No covariates in this export: the header is exactly the fixed columns.
            assert_eq!(header.len(), t.columns.len(), "{}", t.file);
        }
    }

    #[test]
    fn advice_lists_every_domains_actions() {
        let names = action_names();
        assert!(names.starts_with(&["push_left", "no_push", "push_right"]));
        assert_eq!(names.len(), 3 + 7, "mountain car's 3 and reach's 7");
    }
}
