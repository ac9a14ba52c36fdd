//! A recorded session opened read-only for the replay viewer: the log's records, the
//! protocol it started on (from the text the log itself carries), its stages in time, and
//! the scene as the participant saw it at any time.
//!
//! The log holds every step's action, and the environments are deterministic given the
//! episode seed, so the scene at time `t` is rebuilt the way a resumed session rebuilds its
//! block: the block's environment reset with the episode's seed from
//! [`RunSeeds`](tamer_training::seeds::RunSeeds), then stepped with the logged actions up to
//! the last step shown at or before `t`. Each replayed step's observation is checked
//! against the logged one; [`SceneAt::mismatched`] counts the steps where they differ.
//! Nothing is ever written: the log is read once, with [`read_log`].

use std::path::{Path, PathBuf};
use tamer_env::{Environment, Snapshot};
use tamer_learner::Condition;
use tamer_study::{Block, Event, Protocol, Record, Stage, read_log, stages};
use tamer_training::seeds::RunSeeds;

/// Why a recording could not be opened; each message names the file and the fix.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// No session log at the path given.
    #[error(
        "{}: no session log there; pass a session.jsonl (it is in \
         <data>/<protocol id>/<participant>/) or the participant folder holding one",
        path.display()
    )]
    NotFound {
        /// What was passed.
        path: PathBuf,
    },
    /// A folder with several logs: which one is meant?
    #[error(
        "{} holds {} session logs; pass one of them, e.g. {}",
        path.display(),
        logs.len(),
        logs.first().map(|p| p.display().to_string()).unwrap_or_default()
    )]
    Ambiguous {
        /// The folder.
        path: PathBuf,
        /// The logs in it.
        logs: Vec<PathBuf>,
    },
    /// The log could not be read or a line of it is damaged.
    #[error(
        "cannot replay {}: {reason}. Check the path; a log damaged in the middle cannot be \
         replayed, so use the backup copy of that participant's folder",
        path.display()
    )]
    Unreadable {
        /// The log.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// The log does not begin like a session log.
    #[error(
        "cannot replay {}: its first line is not a session_started event, so it is not a \
         session log written by tamer-lab (pass the session.jsonl of a recorded session)",
        path.display()
    )]
    NotASession {
        /// The log.
        path: PathBuf,
    },
    /// The protocol the session ran on could not be rebuilt.
    #[error(
        "cannot replay {}: the protocol it ran on does not load ({reason}); a log written \
         before protocol texts were recorded needs its protocol file at {file}",
        path.display()
    )]
    Protocol {
        /// The log.
        path: PathBuf,
        /// The protocol file the log names.
        file: String,
        /// The loader's message.
        reason: String,
    },
}

/// One stage as it ran: from its `stage_started` record to the next stage's.
#[derive(Clone, Debug, PartialEq)]
pub struct StageSpan {
    /// Session time it started.
    pub start: f64,
    /// Session time the next stage (or the session's end) began.
    pub end: f64,
    /// Its index in the stage list.
    pub index: usize,
    /// Its name in the log, e.g. `training nlp`.
    pub name: String,
    /// The stage.
    pub stage: Option<Stage>,
}

/// A logged step, by where it is in the records.
#[derive(Clone, Copy, Debug, PartialEq)]
struct StepRef {
    time: f64,
    record: usize,
    /// Index of the stage span it belongs to.
    span: usize,
    episode: u32,
    step: u32,
    action: usize,
    done: bool,
}

/// The scene at a time, and how it was rebuilt.
pub struct SceneAt {
    /// What to draw.
    pub snapshot: Snapshot,
    /// The training block.
    pub block: Block,
    /// The episode on screen (0-based) and the steps taken in it.
    pub episode: u32,
    /// Steps of that episode taken so far.
    pub steps: u32,
    /// Replayed steps whose observation differed from the logged one (0 when exact).
    pub mismatched: u32,
}

/// One saved utterance: where its WAV is and when it began.
#[derive(Clone, Debug, PartialEq)]
pub struct UtteranceClip {
    /// Speech onset, session time.
    pub onset: f64,
    /// The WAV file.
    pub path: PathBuf,
    /// The transcript, or why it was discarded in brackets.
    pub heard: String,
}

/// A session log opened for replay.
pub struct Recording {
    /// The log file.
    pub path: PathBuf,
    /// Every complete record.
    pub records: Vec<Record>,
    /// Bytes of a torn last line that was left out, if any.
    pub torn_bytes: Option<usize>,
    /// The participant id.
    pub participant: String,
    /// The participant's condition order.
    pub order: Vec<Condition>,
    /// The stages as they ran, in time order (a resumed stage appears again).
    pub spans: Vec<StageSpan>,
    protocol: Protocol,
    number: u32,
    steps: Vec<StepRef>,
}

impl Recording {
    /// Opens `path`: a `session.jsonl`, or a folder holding exactly one (a participant
    /// folder, or a data or export folder with one session).
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let log = find_log(path)?;
        let unreadable = |reason: String| RecordingError::Unreadable {
            path: log.clone(),
            reason,
        };
        let contents = read_log(&log).map_err(|e| unreadable(crate::error_text(&e)))?;
        let Some(Event::SessionStarted {
            participant,
            number,
            order,
            protocol_file,
            protocol_text,
            ..
        }) = contents.records.first().map(|r| r.event.clone())
        else {
            return Err(RecordingError::NotASession { path: log });
        };
        let protocol = match &protocol_text {
            Some(text) => Protocol::from_json(text, Path::new(&protocol_file)),
            None => Protocol::load(&protocol_file),
        }
        .map_err(|e| RecordingError::Protocol {
            path: log.clone(),
            file: protocol_file.clone(),
            reason: crate::error_text(&e),
        })?;
        let stage_list = stages(&protocol, &order);
        let records = contents.records;
        let spans = spans(&records, &stage_list);
        let steps = step_refs(&records, &spans);
        Ok(Self {
            path: log,
            torn_bytes: contents.torn_tail.as_ref().map(Vec::len),
            participant,
            order,
            spans,
            protocol,
            number,
            steps,
            records,
        })
    }

    /// The protocol the session ran on.
    pub fn protocol(&self) -> &Protocol {
        &self.protocol
    }

    /// Session time of the first and the last record.
    pub fn time_range(&self) -> (f64, f64) {
        let first = self.records.first().map_or(0.0, |r| r.time);
        let last = self.records.last().map_or(first, |r| r.time);
        (first, last)
    }

    /// The stage running at `t` (the last one started at or before it).
    pub fn span_at(&self, t: f64) -> Option<&StageSpan> {
        let i = self.spans.partition_point(|s| s.start <= t);
        i.checked_sub(1).map(|i| &self.spans[i])
    }

    /// The utterances whose audio the session saved, in time order: each WAV beside the
    /// log (`audio/<block>-<seq>.wav`), or in the export's `audio/` for a log an export
    /// copied, with its speech onset and what was heard; those whose file is not there are
    /// left out.
    pub fn utterance_clips(&self) -> Vec<UtteranceClip> {
        let folder = self.path.parent().unwrap_or(Path::new("."));
        let mut clips: Vec<UtteranceClip> = (self.records.iter())
            .filter_map(|r| match &r.event {
                Event::UtteranceScored {
                    onset,
                    audio: Some(audio),
                    transcript,
                    ..
                } => Some((*onset, audio, transcript.clone())),
                Event::UtteranceDiscarded {
                    onset,
                    audio: Some(audio),
                    reason,
                    ..
                } => Some((*onset, audio, format!("({reason})"))),
                _ => None,
            })
            .map(|(onset, audio, heard)| {
                // Beside the log as the session wrote it, or in an export's audio folder.
                let beside = folder.join(audio);
                let path = match tamer_study::export::exported_recording(&self.path, audio) {
                    Some(exported) if !beside.is_file() => exported,
                    _ => beside,
                };
                UtteranceClip { onset, path, heard }
            })
            // An export copies only the recordings of its rows (not of discarded speech).
            .filter(|clip| clip.path.is_file())
            .collect();
        clips.sort_by(|a, b| a.onset.total_cmp(&b.onset));
        clips
    }

    /// How many records were logged at or before `t`.
    pub fn records_until(&self, t: f64) -> usize {
        self.records.partition_point(|r| r.time <= t)
    }

    /// The scene the participant saw at `t`, or `None` outside training. `cursor` keeps
    /// the environment between calls, so playing forward steps only the new steps.
    pub fn scene_at(&self, t: f64, cursor: &mut Option<SceneCursor>) -> Option<SceneAt> {
        let span_index = self
            .spans
            .partition_point(|s| s.start <= t)
            .checked_sub(1)?;
        let Some(Stage::Training(block)) = self.spans[span_index].stage.clone() else {
            return None;
        };
        let last = self.steps.partition_point(|s| s.time <= t).checked_sub(1)?;
        if self.steps[last].span != span_index {
            return None;
        }
        // The attempt at this episode that was on screen: back to its first step.
        let mut first = last;
        while self.steps[first].step > 1 && first > 0 && self.steps[first - 1].span == span_index {
            first -= 1;
        }
        let seeds = RunSeeds::new(self.protocol.seed, u64::from(self.number)).block(block);
        let shown = self.steps[last];
        let reusable = cursor
            .as_ref()
            .is_some_and(|c| c.first == first && c.next <= last + 1);
        if !reusable {
            let mut env = self.protocol.domain.make().ok()?;
            env.reset(seeds.episode(shown.episode), None).ok()?;
            *cursor = Some(SceneCursor {
                env,
                first,
                next: first,
                mismatched: 0,
            });
        }
        let c = cursor.as_mut()?;
        for s in &self.steps[c.next..=last] {
            if let Event::EnvStep { observation, .. } = &self.records[s.record].event
                && c.env.observation().as_slice() != observation.as_slice()
            {
                c.mismatched += 1;
            }
            c.env.step(s.action).ok()?;
        }
        c.next = last + 1;
        let (snapshot, episode, steps) = if shown.done {
            // The next episode's start was on screen until its first step.
            let mut next = self.protocol.domain.make().ok()?;
            next.reset(seeds.episode(shown.episode + 1), None).ok()?;
            (next.snapshot(), shown.episode + 1, 0)
        } else {
            (c.env.snapshot(), shown.episode, shown.step)
        };
        Some(SceneAt {
            snapshot,
            block,
            episode,
            steps,
            mismatched: c.mismatched,
        })
    }
}

/// An environment part-way through a logged episode (see [`Recording::scene_at`]).
pub struct SceneCursor {
    env: Box<dyn Environment>,
    /// The episode attempt's first step, an index into the steps.
    first: usize,
    /// The next step to apply.
    next: usize,
    mismatched: u32,
}

/// The log `path` names: itself, or the one session.jsonl under a folder.
fn find_log(path: &Path) -> Result<PathBuf, RecordingError> {
    if path.is_file() {
        return Ok(path.to_owned());
    }
    let not_found = || RecordingError::NotFound {
        path: path.to_owned(),
    };
    if !path.is_dir() {
        return Err(not_found());
    }
    let direct = path.join(tamer_study::record::LOG_FILE);
    if direct.is_file() {
        return Ok(direct);
    }
    let mut logs = tamer_study::export::find_logs(path).map_err(|_| not_found())?;
    match logs.len() {
        0 => Err(not_found()),
        1 => Ok(logs.remove(0)),
        _ => Err(RecordingError::Ambiguous {
            path: path.to_owned(),
            logs,
        }),
    }
}

/// The stages in the order they ran, each until the next began.
fn spans(records: &[Record], stage_list: &[Stage]) -> Vec<StageSpan> {
    let mut out: Vec<StageSpan> = Vec::new();
    for r in records {
        if let Event::StageStarted { stage, name } = &r.event {
            if let Some(prev) = out.last_mut() {
                prev.end = r.time;
            }
            out.push(StageSpan {
                start: r.time,
                end: r.time,
                index: *stage,
                name: name.clone(),
                stage: stage_list.get(*stage).cloned(),
            });
        }
    }
    if let (Some(last), Some(r)) = (out.last_mut(), records.last()) {
        last.end = r.time;
    }
    out
}

/// Every logged step with the stage span it belongs to.
fn step_refs(records: &[Record], spans: &[StageSpan]) -> Vec<StepRef> {
    let mut span = None;
    let mut out = Vec::new();
    for (i, r) in records.iter().enumerate() {
        match &r.event {
            Event::StageStarted { .. } => span = Some(span.map_or(0, |s: usize| s + 1)),
            Event::EnvStep {
                episode,
                step,
                action,
                done,
                ..
            } => {
                if let Some(span) = span.filter(|&s| s < spans.len()) {
                    out.push(StepRef {
                        time: r.time,
                        record: i,
                        span,
                        episode: *episode,
                        step: *step,
                        action: *action,
                        done: *done,
                    });
                }
            }
            _ => {}
        }
    }
    out
}
