//! Tidy CSV tables from the session logs, for R, pandas and `tamer-lab analyze`.
//!
//! [`export`] reads every `<data>/<protocol>/<participant>/session.jsonl` and writes, one row
//! per observation (long format), with a header line, `participants.csv`, `sessions.csv`,
//! `conditions.csv`, `episodes.csv`, `evaluations.csv`, `feedback.csv`,
//! `questionnaire_items.csv`, `questionnaire_scores.csv` and `outcomes.csv`, and beside them
//! `codebook.json` ([`crate::codebook`]): what one row of each table is and, for every column
//! of every header written, its type, unit, allowed values and meaning, the questionnaire
//! columns of `participants.csv` and `outcomes.csv` described from their forms.
//!
//! With [`Recordings::Include`] (the default of `study export`) each spoken row's WAV
//! ([`crate::recordings`]) is copied to `<out>/audio/<protocol>/<participant>/` and named
//! in `feedback.csv`'s `audio` column, so the export stands alone; with
//! [`Recordings::Exclude`] (`--without-recordings`, to share data without the
//! participants' voices) the column is empty and no audio is written.
//!
//! Each session log read is copied whole to `<out>/sessions/<protocol>/<participant>/`
//! ([`SESSIONS_DIR`]), so `tamer-lab replay` can show an exported session as it ran; the
//! replay finds its recordings in `<out>/audio/` ([`exported_recording`]).
//!
//! In `feedback.csv`, `time` is when the feedback is credited from (the key press, or the
//! speech onset), `arrived` when it reached the learner, `step` the agent's step counter
//! then, and `oracle_value` the domain oracle's verdict (tamer-teacher, [-2, 2]) on the last
//! step shown at or before `time`; a row of spoken advice names the action in `advice`, has no
//! `value`, and its `oracle_value` judges the advised action in that step's state. Practice is not data and appears in no table. Steps and
//! feedback of an episode cut off by a crash and trained again after the resume are left
//! out ([`crate::superseded`]); the log keeps them. Empty cells are missing values.

use crate::StudyError;
use crate::provenance::Provenance;
use crate::record::{Event, FeedbackSource, LOG_FILE, read_log};
use crate::session::superseded;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tamer_env::EnvKind;
use tamer_learner::Condition;
use tamer_questionnaires::Response;
use tamer_teacher::Oracle;

/// A logged step: its time, observation and action (what the oracle judges).
type ShownStep = (f64, Vec<f64>, usize);

/// The folder of an export that holds a copy of each session log.
pub const SESSIONS_DIR: &str = "sessions";

/// Where an export holds the recording that a copied log (in [`SESSIONS_DIR`]) names as
/// `audio` (`audio/<file>`, relative to the log's folder): the file's copy under
/// `<out>/audio/<protocol>/<participant>/`. `None` when `log` is not in an export's layout.
pub fn exported_recording(log: &Path, audio: &str) -> Option<PathBuf> {
    let participant = log.parent()?;
    let protocol = participant.parent()?;
    let sessions = protocol.parent()?;
    if sessions.file_name()? != SESSIONS_DIR {
        return None;
    }
    Some(
        sessions
            .parent()?
            .join(crate::recordings::AUDIO_DIR)
            .join(protocol.file_name()?)
            .join(participant.file_name()?)
            .join(Path::new(audio).file_name()?),
    )
}

/// Whether an export carries the participants' voices.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Recordings {
    /// Copy each spoken row's WAV into the export and name it in `feedback.csv`.
    Include,
    /// Leave every recording out: the `audio` column stays empty.
    Exclude,
}

/// What [`export`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportSummary {
    /// Session logs read.
    pub sessions: usize,
    /// Each file written and its number of data rows; last, `codebook.json` and its number
    /// of column entries.
    pub tables: Vec<(PathBuf, usize)>,
    /// Logs left out because they could not be read, with the reason: one damaged log
    /// must not keep every other participant out of the tables.
    pub skipped: Vec<(PathBuf, String)>,
    /// Recordings copied into `<out>/audio/`.
    pub recordings: usize,
    /// Recordings a log names that are not in its folder (deleted by hand): their rows
    /// have an empty `audio` cell.
    pub missing_recordings: Vec<PathBuf>,
}

/// The session logs under a data directory, sorted: `<data>/<protocol>/<participant>/session.jsonl`.
pub fn find_logs(data_dir: &Path) -> Result<Vec<PathBuf>, StudyError> {
    let mut logs = Vec::new();
    for protocol in std::fs::read_dir(data_dir).map_err(StudyError::io(data_dir))? {
        let protocol = protocol.map_err(StudyError::io(data_dir))?.path();
        if !protocol.is_dir() {
            continue;
        }
        for participant in std::fs::read_dir(&protocol).map_err(StudyError::io(&protocol))? {
            let log = participant
                .map_err(StudyError::io(&protocol))?
                .path()
                .join(LOG_FILE);
            if log.is_file() {
                logs.push(log);
            }
        }
    }
    logs.sort();
    Ok(logs)
}

/// One CSV table being built.
struct Table {
    name: &'static str,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    fn new(name: &'static str, header: &[&str]) -> Self {
        Self {
            name,
            header: header.iter().map(|s| (*s).to_owned()).collect(),
            rows: Vec::new(),
        }
    }

    fn push(&mut self, row: Vec<String>) {
        debug_assert_eq!(row.len(), self.header.len(), "{}", self.name);
        self.rows.push(row);
    }

    fn write(&self, out: &Path) -> Result<(PathBuf, usize), StudyError> {
        let path = out.join(self.name);
        let io = |e: csv::Error| StudyError::Io {
            path: path.clone(),
            source: std::io::Error::other(e),
        };
        let mut w = csv::Writer::from_path(&path).map_err(io)?;
        w.write_record(&self.header).map_err(io)?;
        for row in &self.rows {
            w.write_record(row).map_err(io)?;
        }
        w.flush().map_err(|source| StudyError::Io {
            path: path.clone(),
            source,
        })?;
        Ok((path, self.rows.len()))
    }
}

fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        String::new()
    }
}

fn opt(x: Option<f64>) -> String {
    x.map(num).unwrap_or_default()
}

/// One participant's data, gathered from a log.
#[derive(Default)]
struct Participant {
    id: String,
    protocol: String,
    domain: String,
    number: u32,
    order: Vec<Condition>,
    /// Covariates: score or category name -> value.
    covariates: BTreeMap<String, String>,
    /// Post-condition scores: (condition, score name) -> value.
    scores: BTreeMap<(&'static str, String), f64>,
    agent_score: BTreeMap<&'static str, f64>,
}

impl Participant {
    fn position(&self, c: Condition) -> String {
        self.order
            .iter()
            .position(|&o| o == c)
            .map(|p| (p + 1).to_string())
            .unwrap_or_default()
    }
}

/// The step of condition `c` on screen at time `t`: the last one shown at or before it.
fn on_screen<'s>(
    shown: &'s BTreeMap<&str, Vec<ShownStep>>,
    c: &Condition,
    t: f64,
) -> Option<&'s ShownStep> {
    let steps = shown.get(c.id()).map_or(&[][..], Vec::as_slice);
    let seen = steps.partition_point(|(time, _, _)| *time <= t);
    seen.checked_sub(1).map(|i| &steps[i])
}

/// `<protocol>/<participant>` of a log at `<data>/<protocol>/<participant>/session.jsonl`:
/// where an export files that session's copies (its log, its recordings).
fn session_folder(log: &Path) -> PathBuf {
    let participant = log.parent().unwrap_or(Path::new("."));
    let protocol = participant.parent().and_then(Path::file_name);
    Path::new(protocol.unwrap_or_default()).join(participant.file_name().unwrap_or_default())
}

/// Copies the recordings of an export's rows into `<out>/audio/`, once each.
struct RecordingCopier {
    out: PathBuf,
    recordings: Recordings,
    copied: std::collections::BTreeSet<PathBuf>,
    missing: Vec<PathBuf>,
}

impl RecordingCopier {
    /// The `audio` cell of a row whose utterance's record names `audio` (relative to the
    /// folder of `log`): its path in the export, after copying it there.
    fn cell(&mut self, log: &Path, audio: Option<&str>) -> Result<String, StudyError> {
        let Some(audio) = audio.filter(|_| self.recordings == Recordings::Include) else {
            return Ok(String::new());
        };
        let source = log.parent().unwrap_or(Path::new(".")).join(audio);
        let name = Path::new(audio).file_name().unwrap_or_default();
        let cell = Path::new(crate::recordings::AUDIO_DIR)
            .join(session_folder(log))
            .join(name);
        if !source.is_file() {
            self.missing.push(source);
            return Ok(String::new());
        }
        let target = self.out.join(&cell);
        if self.copied.insert(target.clone()) {
            let folder = target.parent().expect("under out");
            std::fs::create_dir_all(folder).map_err(StudyError::io(folder))?;
            std::fs::copy(&source, &target).map_err(StudyError::io(&target))?;
        }
        Ok(cell.to_string_lossy().replace('\\', "/"))
    }
}

/// Writes the tables of every session under `data_dir` into `out` (created if needed),
/// with or without the recordings.
pub fn export(
    data_dir: &Path,
    out: &Path,
    recordings: Recordings,
) -> Result<ExportSummary, StudyError> {
    let logs = find_logs(data_dir)?;
    std::fs::create_dir_all(out).map_err(|source| StudyError::Io {
        path: out.to_owned(),
        source,
    })?;
    let audio_out = out.join(crate::recordings::AUDIO_DIR);
    if recordings == Recordings::Exclude && audio_out.exists() {
        return Err(StudyError::RecordingsInExport { path: audio_out });
    }
    let mut copier = RecordingCopier {
        out: out.to_owned(),
        recordings,
        copied: Default::default(),
        missing: Vec::new(),
    };
    let mut sessions = Table::new(
        "sessions.csv",
        &[
            "participant",
            "protocol",
            "protocol_file",
            "protocol_sha256",
            "domain",
            "status",
            "resumes",
            "events",
            "session_seconds",
            "started_unix",
            "torn_bytes",
            "reaction_delay",
            "started_at",
            "tamer_lab_version",
            "git_commit",
            "models",
            "audio_device",
            "audio_sample_rate",
            "lsl_stream",
            "lsl_clock_offset",
        ],
    );
    let mut conditions = Table::new(
        "conditions.csv",
        &[
            "participant",
            "domain",
            "condition",
            "condition_position",
            "episodes",
            "training_seconds",
            "end_reason",
            "feedback_events",
            "key_feedback",
            "speech_feedback",
            "advice_events",
            "agent_score",
        ],
    );
    let mut episodes = Table::new(
        "episodes.csv",
        &[
            "participant",
            "domain",
            "condition",
            "condition_position",
            "episode",
            "episode_return",
            "steps",
            "training_seconds",
        ],
    );
    let mut evaluations = Table::new(
        "evaluations.csv",
        &[
            "participant",
            "domain",
            "condition",
            "condition_position",
            "run",
            "episode_return",
        ],
    );
    let mut feedback = Table::new(
        "feedback.csv",
        &[
            "participant",
            "domain",
            "condition",
            "condition_position",
            "time",
            "arrived",
            "step",
            "source",
            "value",
            "advice",
            "transcript",
            "audio",
            "credited_pairs",
            "oracle_value",
        ],
    );
    let mut items = Table::new(
        "questionnaire_items.csv",
        &[
            "participant",
            "instrument",
            "condition",
            "item",
            "position",
            "response",
            "text",
        ],
    );
    let mut scores = Table::new(
        "questionnaire_scores.csv",
        &[
            "participant",
            "instrument",
            "condition",
            "score",
            "value",
            "category",
        ],
    );
    let mut oracles: BTreeMap<String, Arc<dyn Oracle>> = BTreeMap::new();
    let mut people = Vec::new();
    let mut skipped = Vec::new();
    for log in &logs {
        let contents = match read_log(log) {
            Ok(contents) => contents,
            Err(e) => {
                skipped.push((log.clone(), e.to_string()));
                continue;
            }
        };
        copy_log(log, out)?;
        let records = contents.records;
        let dropped = superseded(&records);
        let mut p = Participant::default();
        let (mut status, mut resumes, mut started) = ("incomplete", 0, 0.0);
        let mut file = String::new();
        let mut sha = String::new();
        let mut reaction_delay = None;
        // What the session was started with, and last ran with (a resume records its own).
        let mut started_at = String::new();
        let mut ran_with: Option<&Provenance> = None;
        // Per condition: the steps shown (time, observation, action), for the oracle.
        let mut shown: BTreeMap<&str, Vec<ShownStep>> = BTreeMap::new();
        let mut counts: BTreeMap<&str, [u32; 4]> = BTreeMap::new();
        let mut ended: BTreeMap<&str, (u32, f64, String)> = BTreeMap::new();
        let mut pending_feedback = Vec::new();
        // The last utterance's recording: the spoken feedback and advice it gave follow it.
        let mut heard_audio: Option<&str> = None;
        for (r, &gone) in records.iter().zip(&dropped) {
            if gone {
                continue;
            }
            match &r.event {
                Event::SessionStarted {
                    protocol,
                    participant,
                    number,
                    domain,
                    order,
                    protocol_file,
                    protocol_sha256,
                    provenance,
                    ..
                } => {
                    if let Some(first) = provenance {
                        started_at.clone_from(&first.started_at);
                        ran_with = Some(first);
                    }
                    (p.id, p.protocol, p.domain) =
                        (participant.clone(), protocol.clone(), domain.clone());
                    (p.number, p.order) = (*number, order.clone());
                    started = r.wall;
                    file = protocol_file.clone();
                    sha = protocol_sha256.clone().unwrap_or_default();
                }
                Event::ProtocolChangeAccepted { now, .. } => sha = now.clone(),
                Event::SessionResumed { provenance, .. } => {
                    resumes += 1;
                    ran_with = provenance.as_deref().or(ran_with);
                }
                Event::ReactionDelayFitted { delay, .. } => reaction_delay = *delay,
                Event::UtteranceScored { audio, .. } => heard_audio = audio.as_deref(),
                Event::SessionFinished => status = "finished",
                Event::SessionAborted => status = "aborted",
                Event::ConsentDeclined => status = "consent_declined",
                Event::Questionnaire {
                    instrument,
                    condition,
                    answers,
                    scores: s,
                    item_order,
                } => {
                    let cond = condition.map(|c| c.id().to_owned()).unwrap_or_default();
                    for (item, response) in answers.iter() {
                        let position = item_order
                            .iter()
                            .position(|shown| shown == item)
                            .map(|i| (i + 1).to_string())
                            .unwrap_or_default();
                        let (value, text) = match response {
                            Response::Number(x) => (num(*x), String::new()),
                            Response::Choice(c) => (c.clone(), String::new()),
                            Response::ChoiceWithText { choice, text } => {
                                (choice.clone(), text.clone())
                            }
                        };
                        items.push(vec![
                            p.id.clone(),
                            instrument.clone(),
                            cond.clone(),
                            item.to_owned(),
                            position,
                            value,
                            text,
                        ]);
                    }
                    for (name, value) in &s.values {
                        scores.push(vec![
                            p.id.clone(),
                            instrument.clone(),
                            cond.clone(),
                            name.clone(),
                            num(*value),
                            String::new(),
                        ]);
                        match condition {
                            Some(c) => {
                                p.scores.insert((c.id(), name.clone()), *value);
                            }
                            None => covariate(&mut p, instrument, name, num(*value)),
                        }
                    }
                    for (name, category) in &s.categories {
                        scores.push(vec![
                            p.id.clone(),
                            instrument.clone(),
                            cond.clone(),
                            name.clone(),
                            String::new(),
                            category.clone(),
                        ]);
                        if condition.is_none() {
                            // An ordered choice has its rank under the bare name already.
                            let label = if s.values.contains_key(name) {
                                format!("{name}_label")
                            } else {
                                name.clone()
                            };
                            covariate(&mut p, instrument, &label, category.clone());
                        }
                    }
                    if condition.is_none()
                        && let (Some(a), Some(b), Some(c)) =
                            (s.get("nars_s1"), s.get("nars_s2"), s.get("nars_s3"))
                    {
                        covariate(&mut p, instrument, "nars_total", num(a + b + c));
                    }
                }
                Event::EnvStep {
                    condition: Some(c),
                    observation,
                    action,
                    ..
                } => shown
                    .entry(c.id())
                    .or_default()
                    .push((r.time, observation.clone(), *action)),
                Event::EpisodeEnded {
                    condition: Some(c),
                    episode,
                    episode_return,
                    steps,
                    training_seconds,
                } => episodes.push(vec![
                    p.id.clone(),
                    p.domain.clone(),
                    c.id().to_owned(),
                    p.position(*c),
                    episode.to_string(),
                    num(*episode_return),
                    steps.to_string(),
                    num(*training_seconds),
                ]),
                Event::Feedback {
                    condition: Some(c),
                    source,
                    value,
                    feedback_time,
                    step,
                    transcript,
                    credited_pairs,
                } => {
                    let n = counts.entry(c.id()).or_default();
                    n[0] += 1;
                    n[if *source == FeedbackSource::Key { 1 } else { 2 }] += 1;
                    let judged = on_screen(&shown, c, *feedback_time);
                    let audio = match source {
                        FeedbackSource::Key => None,
                        FeedbackSource::Speech => heard_audio,
                    };
                    let audio = copier.cell(log, audio)?;
                    pending_feedback.push((
                        vec![
                            p.id.clone(),
                            p.domain.clone(),
                            c.id().to_owned(),
                            p.position(*c),
                            num(*feedback_time),
                            num(r.time),
                            step.to_string(),
                            match source {
                                FeedbackSource::Key => "key".into(),
                                FeedbackSource::Speech => "speech".into(),
                            },
                            num(*value),
                            String::new(),
                            transcript.clone().unwrap_or_default(),
                            audio,
                            credited_pairs.to_string(),
                        ],
                        judged.map(|(_, obs, a)| (obs.clone(), *a)),
                    ));
                }
                Event::Advice {
                    condition: Some(c),
                    action,
                    action_name,
                    advice_time,
                    step,
                    transcript,
                    credited_pairs,
                    ..
                } => {
                    counts.entry(c.id()).or_default()[3] += 1;
                    // The oracle's verdict on the advised action in the state then on screen.
                    let advised = on_screen(&shown, c, *advice_time)
                        .map(|(_, obs, _)| (obs.clone(), *action));
                    let audio = copier.cell(log, heard_audio)?;
                    pending_feedback.push((
                        vec![
                            p.id.clone(),
                            p.domain.clone(),
                            c.id().to_owned(),
                            p.position(*c),
                            num(*advice_time),
                            num(r.time),
                            step.to_string(),
                            "speech".into(),
                            String::new(),
                            action_name.clone(),
                            transcript.clone().unwrap_or_default(),
                            audio,
                            credited_pairs.to_string(),
                        ],
                        advised,
                    ));
                }
                Event::TrainingEnded {
                    condition: Some(c),
                    episodes,
                    seconds,
                    reason,
                } => {
                    ended.insert(c.id(), (*episodes, *seconds, reason.id().to_owned()));
                }
                Event::Evaluation {
                    condition,
                    returns,
                    mean_return,
                } => {
                    p.agent_score.insert(condition.id(), *mean_return);
                    for (run, ret) in returns.iter().enumerate() {
                        evaluations.push(vec![
                            p.id.clone(),
                            p.domain.clone(),
                            condition.id().to_owned(),
                            p.position(*condition),
                            run.to_string(),
                            num(*ret),
                        ]);
                    }
                }
                _ => {}
            }
        }
        if !pending_feedback.is_empty() && !oracles.contains_key(&p.domain) {
            let kind: EnvKind = p.domain.parse().map_err(|_| StudyError::CorruptLog {
                path: log.clone(),
                line: 1,
                message: format!("unknown domain '{}'", p.domain),
            })?;
            oracles.insert(p.domain.clone(), tamer_teacher::oracle_for(kind));
        }
        for (mut row, judged) in pending_feedback {
            let oracle = &oracles[&p.domain];
            row.push(opt(judged.map(|(obs, a)| oracle.judge(&obs, a))));
            feedback.push(row);
        }
        sessions.push(vec![
            p.id.clone(),
            p.protocol.clone(),
            file,
            sha,
            p.domain.clone(),
            status.to_owned(),
            resumes.to_string(),
            records.len().to_string(),
            num(records.last().map_or(0.0, |r| r.time)),
            num(started),
            contents.torn_tail.as_ref().map_or(0, Vec::len).to_string(),
            opt(reaction_delay),
            started_at,
            ran_with
                .map(|r| r.build.version.clone())
                .unwrap_or_default(),
            ran_with
                .and_then(|r| r.build.git_commit.clone())
                .unwrap_or_default(),
            ran_with.map(Provenance::models_cell).unwrap_or_default(),
            ran_with
                .and_then(|r| r.audio.as_ref())
                .map(|a| a.device.clone())
                .unwrap_or_default(),
            ran_with
                .and_then(|r| r.audio.as_ref())
                .map(|a| a.sample_rate.to_string())
                .unwrap_or_default(),
            ran_with
                .and_then(|r| r.markers.as_ref())
                .map(|m| m.name.clone())
                .unwrap_or_default(),
            opt(ran_with
                .and_then(|r| r.markers.as_ref())
                .map(|m| m.clock_offset)),
        ]);
        for c in p.order.clone() {
            let Some((n, seconds, reason)) = ended.get(c.id()) else {
                continue;
            };
            let fb = counts.get(c.id()).copied().unwrap_or_default();
            conditions.push(vec![
                p.id.clone(),
                p.domain.clone(),
                c.id().to_owned(),
                p.position(c),
                n.to_string(),
                num(*seconds),
                reason.clone(),
                fb[0].to_string(),
                fb[1].to_string(),
                fb[2].to_string(),
                fb[3].to_string(),
                opt(p.agent_score.get(c.id()).copied()),
            ]);
        }
        people.push(p);
    }
    move_unranked_choices_to_labels(&mut people);
    let covariates: Vec<String> = {
        let mut names: Vec<String> = people
            .iter()
            .flat_map(|p| p.covariates.keys().cloned())
            .collect();
        names.sort();
        names.dedup();
        names
    };
    let head = |first: &[&str]| -> Vec<String> {
        first
            .iter()
            .map(|s| (*s).to_owned())
            .chain(covariates.iter().cloned())
            .collect()
    };
    let mut participants = Table {
        name: "participants.csv",
        header: head(&["participant", "protocol", "domain", "number", "order"]),
        rows: Vec::new(),
    };
    let mut outcomes = Table {
        name: "outcomes.csv",
        header: head(&[
            "participant",
            "domain",
            "condition",
            "condition_position",
            "sus",
            "tlx_raw",
            "tlx_weighted",
            "agent_score",
        ]),
        rows: Vec::new(),
    };
    for p in &people {
        let cov = || {
            covariates
                .iter()
                .map(|n| p.covariates.get(n).cloned().unwrap_or_default())
        };
        let order: Vec<&str> = p.order.iter().map(|c| c.id()).collect();
        let mut row = vec![
            p.id.clone(),
            p.protocol.clone(),
            p.domain.clone(),
            p.number.to_string(),
            order.join(" "),
        ];
        row.extend(cov());
        participants.push(row);
        for &c in &p.order {
            let score = |name: &str| p.scores.get(&(c.id(), name.to_owned())).copied();
            let agent = p.agent_score.get(c.id()).copied();
            if agent.is_none() && score("sus").is_none() && score("raw_tlx").is_none() {
                continue;
            }
            let mut row = vec![
                p.id.clone(),
                p.domain.clone(),
                c.id().to_owned(),
                p.position(c),
                opt(score("sus")),
                opt(score("raw_tlx")),
                opt(score("weighted_tlx")),
                opt(agent),
            ];
            row.extend(cov());
            outcomes.push(row);
        }
    }
    let written = [
        &participants,
        &sessions,
        &conditions,
        &episodes,
        &evaluations,
        &feedback,
        &items,
        &scores,
        &outcomes,
    ];
    let mut tables = Vec::new();
    for t in written {
        tables.push(t.write(out)?);
    }
    let headers = written.map(|t| (t.name, t.header.as_slice()));
    tables.push(crate::codebook::write(out, &headers, &logs)?);
    Ok(ExportSummary {
        sessions: logs.len() - skipped.len(),
        tables,
        skipped,
        recordings: copier.copied.len(),
        missing_recordings: copier.missing,
    })
}

/// Copies `log` (`<data>/<protocol>/<participant>/session.jsonl`) whole to
/// `<out>/sessions/<protocol>/<participant>/`.
fn copy_log(log: &Path, out: &Path) -> Result<(), StudyError> {
    let folder = out.join(SESSIONS_DIR).join(session_folder(log));
    std::fs::create_dir_all(&folder).map_err(StudyError::io(&folder))?;
    let target = folder.join(LOG_FILE);
    std::fs::copy(log, &target).map_err(StudyError::io(&target))?;
    Ok(())
}

/// Records a participant-level score under its bare name, or `<instrument>_<name>` when
/// another form already used the name.
/// An ordered choice gives its rank under its name and the choice under `<name>_label`;
/// a choice without a rank ("prefer not to say") has only the choice, which would land in
/// the rank's column as text. Where another participant's `<name>_label` shows the item is
/// ranked, such a choice moves to the label and the rank stays empty.
fn move_unranked_choices_to_labels(people: &mut [Participant]) {
    let ranked: std::collections::BTreeSet<String> = people
        .iter()
        .flat_map(|p| p.covariates.keys())
        .filter_map(|k| k.strip_suffix("_label").map(str::to_owned))
        .collect();
    for p in people {
        for name in &ranked {
            let label = format!("{name}_label");
            if p.covariates.contains_key(&label) {
                continue;
            }
            if let Some(choice) = p.covariates.get(name)
                && choice.parse::<f64>().is_err()
            {
                let choice = choice.clone();
                p.covariates.insert(name.clone(), String::new());
                p.covariates.insert(label, choice);
            }
        }
    }
}

fn covariate(p: &mut Participant, instrument: &str, name: &str, value: String) {
    let key = if p.covariates.contains_key(name) {
        format!("{instrument}_{name}")
    } else {
        name.to_owned()
    };
    p.covariates.insert(key, value);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_copied_logs_recordings_are_found_in_the_exports_audio_folder() {
        let log = Path::new("out/sessions/demo/P01/session.jsonl");
        assert_eq!(
            exported_recording(log, "audio/nlp-000042.wav"),
            Some(PathBuf::from("out/audio/demo/P01/nlp-000042.wav"))
        );
        // A log where the session wrote it is not in an export's layout.
        let log = Path::new("study_data/demo/P01/session.jsonl");
        assert_eq!(exported_recording(log, "audio/nlp-000042.wav"), None);
    }

    #[test]
    fn numbers_print_plainly_and_missing_is_empty() {
        assert_eq!(num(-110.0), "-110");
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(f64::NAN), "");
        assert_eq!(opt(None), "");
    }

    #[test]
    fn a_log_that_cannot_be_read_is_left_out_and_the_rest_exported() {
        use crate::record::{SessionLog, log_path};
        let dir = tempfile::tempdir().unwrap();
        for who in ["P01", "P02"] {
            let mut log = SessionLog::create(&log_path(dir.path(), "demo", who), who).unwrap();
            let started = Event::SessionStarted {
                protocol: "demo".into(),
                protocol_file: "demo.json".into(),
                participant: who.into(),
                number: who[1..].parse().unwrap(),
                domain: "mountain-car".into(),
                order: vec![Condition::Nlp],
                protocol_sha256: None,
                protocol_text: None,
                provenance: None,
            };
            log.append(0.0, started).unwrap();
            log.append(1.0, Event::ConsentDeclined).unwrap();
        }
        let bad = log_path(dir.path(), "demo", "P01");
        let text = std::fs::read_to_string(&bad).unwrap();
        std::fs::write(&bad, text.replacen('\n', "", 1)).unwrap();
        let out = dir.path().join("out");
        let summary = export(dir.path(), &out, Recordings::Include).unwrap();
        assert_eq!(summary.sessions, 1);
        assert_eq!(summary.skipped.len(), 1);
        assert_eq!(summary.skipped[0].0, bad);
        assert!(
            summary.skipped[0].1.contains("line 1"),
            "{:?}",
            summary.skipped
        );
        let sessions = std::fs::read_to_string(out.join("sessions.csv")).unwrap();
        let rows: Vec<&str> = sessions.lines().skip(1).collect();
        assert_eq!(rows.len(), 1, "{sessions}");
        assert!(rows[0].starts_with("P02,demo,"), "{sessions}");
    }
}
