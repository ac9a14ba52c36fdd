//! Crash-safe session records: one append-only JSON Lines log per participant.
//!
//! The log lives at `<data>/<protocol-id>/<participant>/session.jsonl`. Each line is one
//! [`Record`]: a sequence number, the session clock's time and the [`Event`]. A line is
//! written whole, then flushed and fsync'd, so a killed process loses at most the event it
//! was writing. Nothing is ever overwritten: [`SessionLog::create`] refuses a participant
//! whose log holds a record (one with none, left by a start that failed, is reused), and
//! [`SessionLog::resume`] appends to it. [`read_log`] replays a
//! log, tolerating (and reporting) a torn last line; on resume that fragment is moved to
//! `session.torn-<bytes>.txt` next to the log so the log stays valid and nothing is lost.
//! A [`SessionLog`] holds an exclusive lock on `session.lock` beside the log for its whole
//! life, so a second writer (another `study resume`, the GUI) is refused instead of
//! interleaving its events with the first one's. Each utterance's audio goes to `audio/`
//! beside the log ([`crate::recordings`]), written before the record that names it.

use crate::StudyError;
use crate::provenance::Provenance;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use tamer_learner::Condition;
use tamer_questionnaires::{Answers, Scores};
use tamer_training::{EndReason, ExperimenterCommand, HaltReason};

/// The log's file name inside the participant folder.
pub const LOG_FILE: &str = "session.jsonl";

/// The lock file beside the log: locked while a writer has the log open, and holding
/// that writer's pid so a refused one can say who has it.
pub const LOCK_FILE: &str = "session.lock";

/// Where a feedback event came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeedbackSource {
    /// A feedback key.
    Key,
    /// A scored utterance.
    Speech,
}

/// Everything that happens in a session, as logged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// The first line of every log.
    SessionStarted {
        /// The protocol id.
        protocol: String,
        /// The protocol file.
        protocol_file: String,
        /// The participant id.
        participant: String,
        /// The participant number the order derives from.
        number: u32,
        /// The domain's environment id.
        domain: String,
        /// The condition order.
        order: Vec<Condition>,
        /// SHA-256 of the protocol file's text (absent in logs written before it was
        /// recorded).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        protocol_sha256: Option<String>,
        /// The protocol file's whole text, as it ran.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        protocol_text: Option<String>,
        /// The build, learners, models and audio input it ran with (absent in older logs).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        provenance: Option<Box<Provenance>>,
    },
    /// The experimenter resumed the session on a protocol whose text differs from the one
    /// it started on (`study resume --accept-protocol-change`); what follows runs on the
    /// new text, recorded here.
    ProtocolChangeAccepted {
        /// SHA-256 of the text the session started on (or last accepted).
        was: String,
        /// SHA-256 of the text it continues on.
        now: String,
        /// The new text.
        text: String,
    },
    /// The session was resumed after an interruption.
    SessionResumed {
        /// The first stage not yet completed, where the session continues.
        stage: usize,
        /// Bytes of a torn last line moved aside, if there was one.
        torn_bytes: Option<usize>,
        /// What it continues with (absent in older logs).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        provenance: Option<Box<Provenance>>,
    },
    /// A stage began (its index in the session's stage list and what it is).
    StageStarted {
        /// Index in the stage list.
        stage: usize,
        /// What the stage is, e.g. `questionnaire nars` or `training nlp`.
        name: String,
    },
    /// A stage finished; resuming starts after the last completed stage.
    StageCompleted {
        /// Index in the stage list.
        stage: usize,
    },
    /// The participant declined consent; the session ends.
    ConsentDeclined,
    /// A questionnaire form was refused (incomplete or out-of-range answers).
    AnswersRejected {
        /// The instrument id.
        instrument: String,
        /// The error shown to the participant.
        problems: String,
    },
    /// A questionnaire form was accepted and scored.
    Questionnaire {
        /// The instrument id.
        instrument: String,
        /// The condition just finished (post-condition forms).
        condition: Option<Condition>,
        /// The form as submitted.
        answers: Answers,
        /// Its scores.
        scores: Scores,
        /// The item ids in the order the form showed them (pairwise comparisons are
        /// shuffled; see [`crate::session::item_order`]). Empty in older logs.
        #[serde(default)]
        item_order: Vec<String>,
    },
    /// The agent acted.
    EnvStep {
        /// The block's condition (`None` in practice).
        condition: Option<Condition>,
        /// Episode number within the block (0-based).
        episode: u32,
        /// Step within the episode (1-based after the step).
        step: u32,
        /// The observation the action was chosen in.
        observation: Vec<f64>,
        /// The action taken.
        action: usize,
        /// The reward received.
        reward: f64,
        /// Whether the episode ended with this step.
        done: bool,
    },
    /// An episode ended. This is the learner's checkpoint: a resumed session restores the
    /// learner by replaying its inputs logged up to here and continues with the next episode.
    EpisodeEnded {
        /// The block's condition (`None` in practice).
        condition: Option<Condition>,
        /// Episode number within the block.
        episode: u32,
        /// Its return.
        episode_return: f64,
        /// Its length in steps.
        steps: u32,
        /// Training seconds of the block used so far (what the time budget counts), so a
        /// resumed block keeps its budget. Absent in logs written before it was added.
        #[serde(default)]
        training_seconds: f64,
    },
    /// A feedback key was pressed.
    Key {
        /// The key's name.
        key: String,
    },
    /// The microphone detected the start of speech.
    SpeechStarted {
        /// Onset, seconds on the session clock.
        onset: f64,
    },
    /// An utterance was heard but gives no feedback (no words in it, or the transcriber
    /// failed on it); a speaking halt ends here.
    UtteranceDiscarded {
        /// Speech onset.
        onset: f64,
        /// Speech end.
        end: f64,
        /// Why, e.g. `no words`.
        reason: String,
        /// Its audio, relative to the log's folder (see [`Event::UtteranceScored`]'s).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        audio: Option<String>,
    },
    /// The learner of a resumed training block was rebuilt from the log: the logged steps
    /// and feedback up to the block's last completed episode were fed to a fresh learner
    /// with the block's seed, so it is the learner as it was at that episode's end.
    LearnerRestored {
        /// Index in the stage list.
        stage: usize,
        /// Completed episodes restored; training continues with this episode number.
        episodes: u32,
        /// Agent steps replayed.
        replayed_steps: u64,
        /// Feedback events replayed.
        replayed_feedback: u64,
        /// Replayed steps whose action the restored learner chose differently from the log
        /// (0 when the restore is exact; the logged action is what is recorded either way).
        mismatched_actions: u64,
    },
    /// An utterance was transcribed and scored.
    UtteranceScored {
        /// What was heard.
        transcript: String,
        /// The sentiment score as produced (before clamping to [-2, 2]).
        score: f64,
        /// Speech onset.
        onset: f64,
        /// Speech end.
        end: f64,
        /// Its audio from `onset` to `end`, a 16 kHz mono WAV relative to the log's folder
        /// (`audio/<block>-<seq>.wav`), written before this record; absent when the
        /// protocol keeps no audio (`save_utterance_audio`) or none came with it.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        audio: Option<String>,
    },
    /// Feedback reached the learner.
    Feedback {
        /// The block's condition (`None` in practice).
        condition: Option<Condition>,
        /// Key or speech.
        source: FeedbackSource,
        /// h in [-2, 2].
        value: f64,
        /// The time it is credited from (key press, or speech onset); the record's own
        /// `time` is when it arrived.
        feedback_time: f64,
        /// The env step counter when it arrived.
        step: u64,
        /// The utterance's transcript, for speech.
        transcript: Option<String>,
        /// State-action pairs it was credited to.
        credited_pairs: usize,
    },
    /// Spoken advice reached the learner (language with advice).
    Advice {
        /// The block's condition (`None` in practice).
        condition: Option<Condition>,
        /// The advised action's index.
        action: usize,
        /// Its name in the environment, e.g. `push_left`.
        action_name: String,
        /// The time it is credited from (the speech onset); the record's own `time` is
        /// when it arrived.
        advice_time: f64,
        /// The env step counter when it arrived.
        step: u64,
        /// The utterance's transcript.
        transcript: Option<String>,
        /// States it was credited to.
        credited_pairs: usize,
        /// Whether the utterance also judged, so that its score was feedback too.
        judged: bool,
    },
    /// Input that the current screen or condition does not use (e.g. a key in a spoken condition).
    Ignored {
        /// What it was.
        input: String,
        /// Why it was ignored.
        reason: String,
    },
    /// The simulation halted.
    Halted {
        /// Why.
        reason: HaltReason,
        /// When it will resume by itself, for timed pauses.
        until: Option<f64>,
    },
    /// The simulation continued.
    Continued {
        /// The halt that ended.
        reason: HaltReason,
    },
    /// An experimenter command.
    Experimenter {
        /// The command.
        command: ExperimenterCommand,
    },
    /// A condition's agent was scored.
    Evaluation {
        /// The condition.
        condition: Condition,
        /// Return of each greedy run.
        returns: Vec<f64>,
        /// Their mean: the condition's agent score.
        mean_return: f64,
    },
    /// Training of a block ended.
    TrainingEnded {
        /// The block's condition (`None` in practice).
        condition: Option<Condition>,
        /// Completed episodes.
        episodes: u32,
        /// Training seconds used.
        seconds: f64,
        /// Why.
        reason: EndReason,
    },
    /// The participant's reaction delay, measured at the end of practice from when their
    /// feedback agreed best with the domain oracle's verdicts. Conditions whose learner has
    /// `credit.fit_to_teacher` credit a time window around it.
    ReactionDelayFitted {
        /// Seconds; `None` when practice gave too few feedback events to measure it (the
        /// conditions then use their configured window).
        delay: Option<f64>,
        /// Correlation of feedback and verdicts at that delay.
        correlation: Option<f64>,
        /// Practice feedback events it was measured from.
        events: usize,
    },
    /// The session reached its end normally.
    SessionFinished,
    /// The experimenter aborted the session.
    SessionAborted,
}

/// One line of the log.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// 0, 1, 2, ... without gaps, across resumes.
    pub seq: u64,
    /// Seconds on the session clock (monotonic; a resumed session continues from the
    /// last logged time).
    pub time: f64,
    /// Wall-clock time it was written, seconds since the Unix epoch (0 in logs written
    /// before it was added).
    #[serde(default)]
    pub wall: f64,
    /// What happened.
    #[serde(flatten)]
    pub event: Event,
}

/// A replayed log.
#[derive(Clone, Debug, PartialEq)]
pub struct LogContents {
    /// Every complete record, in order.
    pub records: Vec<Record>,
    /// The bytes of a torn (unterminated, unparsable) last line, if any.
    pub torn_tail: Option<Vec<u8>>,
    /// Length in bytes of the complete part.
    pub valid_len: u64,
}

impl LogContents {
    /// The spoken conditions that were trained to their evaluation without one utterance
    /// scored or taken as advice: a session that ends so has not given those conditions any feedback (a
    /// silent or muted microphone, or a damaged model), and is not a clean finish.
    pub fn spoken_conditions_without_speech(&self) -> Vec<Condition> {
        let events = || self.records.iter().map(|r| &r.event);
        events()
            .filter_map(|e| match e {
                Event::Evaluation { condition, .. } if condition.spoken() => Some(*condition),
                _ => None,
            })
            .filter(|c| {
                !events().any(|e| match e {
                    Event::Feedback {
                        condition: Some(f),
                        source: FeedbackSource::Speech,
                        ..
                    }
                    | Event::Advice {
                        condition: Some(f), ..
                    } => f == c,
                    _ => false,
                })
            })
            .collect()
    }

    /// Utterances heard but discarded in the whole session.
    pub fn discarded_utterances(&self) -> usize {
        self.records
            .iter()
            .filter(|r| matches!(r.event, Event::UtteranceDiscarded { .. }))
            .count()
    }
}

/// Reads a log. Every complete line must be a record; an unterminated last line that does
/// not parse is a torn write from a killed process and is returned in `torn_tail`.
pub fn read_log(path: &Path) -> Result<LogContents, StudyError> {
    let bytes = std::fs::read(path).map_err(|source| StudyError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mut records = Vec::new();
    let mut offset = 0usize;
    let mut line_no = 0usize;
    while offset < bytes.len() {
        line_no += 1;
        let rest = &bytes[offset..];
        let (line, terminated) = match rest.iter().position(|&b| b == b'\n') {
            Some(end) => (&rest[..end], true),
            None => (rest, false),
        };
        match serde_json::from_slice::<Record>(line) {
            Ok(record) => records.push(record),
            Err(_) if !terminated => {
                return Ok(LogContents {
                    records,
                    torn_tail: Some(line.to_vec()),
                    valid_len: offset as u64,
                });
            }
            Err(e) => {
                return Err(StudyError::CorruptLog {
                    path: path.to_owned(),
                    line: line_no,
                    message: e.to_string(),
                });
            }
        }
        offset += line.len() + usize::from(terminated);
    }
    Ok(LogContents {
        records,
        torn_tail: None,
        valid_len: offset as u64,
    })
}

/// When the log is forced to disk (fsync). Every event is written whole with one `write`
/// as it happens either way, so a killed process (SIGKILL, a panic) loses at most the event
/// in flight; the policy only decides what an operating-system crash or power cut can lose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Durability {
    /// fsync after every event: a power cut loses at most the event in flight. For sessions
    /// with people (about 20 events a second, each fsync a few milliseconds).
    #[default]
    EveryEvent,
    /// fsync when this long has passed since the last one, and always at stage ends and the
    /// session's end: a power cut loses at most that much. For headless runs on a virtual
    /// clock, which write thousands of events a second.
    Grouped {
        /// The longest stretch of events not yet forced to disk.
        max_wait: std::time::Duration,
    },
}

/// The writer of one participant's log.
#[derive(Debug)]
pub struct SessionLog {
    path: PathBuf,
    file: File,
    /// Locked for as long as the writer lives; dropping it releases the lock.
    _lock: File,
    /// The next record's `seq`; `None` once u64::MAX has been written (only a damaged log's
    /// numbers get there), so no number is ever used twice.
    next_seq: Option<u64>,
    durability: Durability,
    last_sync: std::time::Instant,
}

/// The log path for a participant.
pub fn log_path(data_dir: &Path, protocol_id: &str, participant: &str) -> PathBuf {
    data_dir.join(protocol_id).join(participant).join(LOG_FILE)
}

/// Takes the exclusive lock that guards the log at `log`, and writes our pid into it.
/// The OS drops the lock when the process dies, so a killed session never leaves it held.
pub(crate) fn lock_log(log: &Path) -> Result<File, StudyError> {
    let lock_path = log.with_file_name(LOCK_FILE);
    let io = |source| StudyError::Io {
        path: lock_path.clone(),
        source,
    };
    let mut lock = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&lock_path)
        .map_err(io)?;
    match lock.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let mut text = String::new();
            // The holder may not have written its pid yet; it is then unknown.
            let _ = lock.read_to_string(&mut text);
            return Err(StudyError::LogInUse {
                path: log.to_owned(),
                pid: text.trim().parse().ok(),
            });
        }
        Err(std::fs::TryLockError::Error(source)) => return Err(io(source)),
    }
    lock.set_len(0)
        .and_then(|()| lock.write_all(std::process::id().to_string().as_bytes()))
        .map_err(io)?;
    Ok(lock)
}

/// Refuses a new participant id whose number another participant of the protocol already
/// has: `P1`, `p01`, `P001` and `A-1` would all get participant 1's condition order and
/// silently break the counterbalancing.
pub fn refuse_shared_number(
    data_dir: &Path,
    protocol_id: &str,
    participant: &str,
    number: u32,
) -> Result<(), StudyError> {
    let dir = data_dir.join(protocol_id);
    let entries = match std::fs::read_dir(&dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(source) => return Err(StudyError::Io { path: dir, source }),
    };
    let mut taken: Vec<String> = entries
        .flatten()
        .filter(|e| e.path().join(LOG_FILE).is_file())
        .filter_map(|e| e.file_name().into_string().ok())
        .filter(|other| {
            other != participant && crate::participant_number(other).ok() == Some(number)
        })
        .collect();
    taken.sort();
    match taken.into_iter().next() {
        None => Ok(()),
        Some(other) => Err(StudyError::NumberTaken {
            participant: participant.to_owned(),
            number,
            path: dir.join(&other).join(LOG_FILE),
            other,
        }),
    }
}

/// Moves a torn last line into `session.torn-<bytes>.txt` and cuts it off the log. A copy
/// an interrupted earlier attempt left (empty or cut short, e.g. on a full disk) is
/// completed rather than refused; a different fragment of the same name keeps its file.
fn set_torn_tail_aside(path: &Path, contents: &LogContents) -> Result<(), StudyError> {
    let Some(tail) = &contents.torn_tail else {
        return Ok(());
    };
    let mut aside;
    let mut attempt = 1;
    loop {
        let name = match attempt {
            1 => format!("session.torn-{}.txt", contents.valid_len),
            n => format!("session.torn-{}-{n}.txt", contents.valid_len),
        };
        aside = path.with_file_name(name);
        match std::fs::read(&aside) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => break,
            Err(source) => return Err(StudyError::io(&aside)(source)),
            Ok(kept) if tail.starts_with(&kept) => break,
            Ok(_) => attempt += 1,
        }
    }
    // Whatever the file holds is a prefix of the tail, which is still in the log.
    std::fs::write(&aside, tail)
        .and_then(|()| File::open(&aside)?.sync_all())
        .map_err(StudyError::io(&aside))?;
    let f = OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(StudyError::io(path))?;
    f.set_len(contents.valid_len)
        .and_then(|()| f.sync_all())
        .map_err(StudyError::io(path))
}

impl SessionLog {
    /// Starts a new log; refuses a participant whose log holds a record.
    pub fn create(path: &Path, participant: &str) -> Result<Self, StudyError> {
        let io = |source| StudyError::Io {
            path: path.to_owned(),
            source,
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let lock = lock_log(path)?;
        let file = match OpenOptions::new().append(true).create_new(true).open(path) {
            Ok(file) => file,
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                // A start that failed before its first record was written whole (a full
                // disk) leaves an empty or torn file; a retry may reuse it. A log with any
                // record is a session, to resume and never to overwrite.
                let contents = read_log(path)?;
                if !contents.records.is_empty() {
                    return Err(StudyError::ParticipantExists {
                        participant: participant.to_owned(),
                        path: path.to_owned(),
                    });
                }
                set_torn_tail_aside(path, &contents)?;
                OpenOptions::new().append(true).open(path).map_err(io)?
            }
            Err(source) => return Err(io(source)),
        };
        Ok(Self {
            path: path.to_owned(),
            file,
            _lock: lock,
            next_seq: Some(0),
            durability: Durability::EveryEvent,
            last_sync: std::time::Instant::now(),
        })
    }

    /// Reopens an existing log for appending, after moving a torn last line aside.
    /// Returns the writer, the records so far and the torn fragment's length.
    pub fn resume(path: &Path) -> Result<(Self, Vec<Record>, Option<usize>), StudyError> {
        if !path.is_file() {
            return Err(StudyError::NothingToResume {
                path: path.to_owned(),
            });
        }
        let io = |source| StudyError::Io {
            path: path.to_owned(),
            source,
        };
        // Locked before reading, so no other writer can append after what we read.
        let lock = lock_log(path)?;
        let contents = read_log(path)?;
        // Checked before anything is changed: a damaged last `seq` of u64::MAX has no next
        // number, and wrapping round to 0 would repeat the numbers already in the log.
        let next_seq = match contents.records.last() {
            None => 0,
            Some(last) => last
                .seq
                .checked_add(1)
                .ok_or_else(|| StudyError::CorruptLog {
                    path: path.to_owned(),
                    line: contents.records.len(),
                    message: format!("seq {} leaves no number for the next event", last.seq),
                })?,
        };
        let torn = contents.torn_tail.as_ref().map(Vec::len);
        set_torn_tail_aside(path, &contents)?;
        let mut file = OpenOptions::new()
            .read(true)
            .append(true)
            .open(path)
            .map_err(io)?;
        // A last record written whole but for its newline parses, and the next append
        // would be glued onto it: end the line first.
        if contents.valid_len > 0 {
            let mut last = [0u8];
            file.seek(SeekFrom::Start(contents.valid_len - 1))
                .and_then(|_| file.read_exact(&mut last))
                .map_err(io)?;
            if last[0] != b'\n' {
                file.write_all(b"\n")
                    .and_then(|()| file.sync_data())
                    .map_err(io)?;
            }
        }
        Ok((
            Self {
                path: path.to_owned(),
                file,
                _lock: lock,
                next_seq: Some(next_seq),
                durability: Durability::EveryEvent,
                last_sync: std::time::Instant::now(),
            },
            contents.records,
            torn,
        ))
    }

    /// Sets when the log is forced to disk (default: after every event).
    pub fn set_durability(&mut self, durability: Durability) {
        self.durability = durability;
    }

    /// Forces everything written so far to disk.
    pub fn sync(&mut self) -> Result<(), StudyError> {
        self.file.sync_data().map_err(|source| StudyError::Io {
            path: self.path.clone(),
            source,
        })?;
        self.last_sync = std::time::Instant::now();
        Ok(())
    }

    /// Appends one event as a whole line with a single write, then forces it to disk as the
    /// [`Durability`] says (by default at once).
    pub fn append(&mut self, time: f64, event: Event) -> Result<Record, StudyError> {
        let wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        let seq = self.next_seq()?;
        let record = Record {
            seq,
            time,
            wall,
            event,
        };
        let mut line = serde_json::to_vec(&record).expect("events serialise");
        line.push(b'\n');
        self.file
            .write_all(&line)
            .map_err(|source| StudyError::Io {
                path: self.path.clone(),
                source,
            })?;
        self.next_seq = seq.checked_add(1);
        let due = match self.durability {
            Durability::EveryEvent => true,
            Durability::Grouped { max_wait } => self.last_sync.elapsed() >= max_wait,
        };
        if due {
            self.sync()?;
        }
        Ok(record)
    }

    /// The log file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The sequence number the next record gets: names the files a record refers to
    /// (an utterance's WAV) before the record is written. An error once the numbers are used
    /// up (a damaged log resumed at u64::MAX - 1).
    pub fn next_seq(&self) -> Result<u64, StudyError> {
        self.next_seq.ok_or_else(|| StudyError::Io {
            path: self.path.clone(),
            source: std::io::Error::other(
                "the log's sequence numbers are used up (its last seq is u64::MAX); the log \
                 is damaged: restore it from a backup",
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spoken_condition_evaluated_without_one_scored_utterance_is_named() {
        let record = |seq, event| Record {
            seq,
            time: seq as f64,
            wall: 0.0,
            event,
        };
        let evaluation = |condition| Event::Evaluation {
            condition,
            returns: vec![-200.0],
            mean_return: -200.0,
        };
        let speech = |condition| Event::Feedback {
            condition: Some(condition),
            source: FeedbackSource::Speech,
            value: 1.0,
            feedback_time: 0.0,
            step: 0,
            transcript: Some("good".into()),
            credited_pairs: 10,
        };
        let discarded = Event::UtteranceDiscarded {
            onset: 0.0,
            end: 1.0,
            reason: "no words".into(),
            audio: None,
        };
        let contents = LogContents {
            records: vec![
                record(0, speech(Condition::NlpPauses)),
                record(1, evaluation(Condition::NlpPauses)),
                record(2, discarded.clone()),
                record(3, discarded),
                record(4, evaluation(Condition::Nlp)),
                record(5, evaluation(Condition::DeepTamer)),
            ],
            torn_tail: None,
            valid_len: 0,
        };
        assert_eq!(
            contents.spoken_conditions_without_speech(),
            [Condition::Nlp]
        );
        assert_eq!(contents.discarded_utterances(), 2);
    }

    #[test]
    fn append_read_refuse_and_resume_after_a_torn_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = log_path(dir.path(), "demo", "P01");
        let mut log = SessionLog::create(&path, "P01").unwrap();
        log.append(0.0, Event::ConsentDeclined).unwrap();
        log.append(
            1.5,
            Event::Key {
                key: "ArrowUp".into(),
            },
        )
        .unwrap();
        drop(log);
        assert!(matches!(
            SessionLog::create(&path, "P01"),
            Err(StudyError::ParticipantExists { .. })
        ));
        // A killed process left half a line.
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        f.write_all(br#"{"seq":2,"time":2.0,"event":"ke"#).unwrap();
        drop(f);
        let contents = read_log(&path).unwrap();
        assert_eq!(contents.records.len(), 2);
        assert_eq!(contents.torn_tail.as_ref().unwrap().len(), 31);
        let (mut log, records, torn) = SessionLog::resume(&path).unwrap();
        assert_eq!((records.len(), torn), (2, Some(31)));
        let r = log.append(3.0, Event::SessionFinished).unwrap();
        assert_eq!(r.seq, 2);
        let contents = read_log(&path).unwrap();
        assert_eq!(contents.torn_tail, None);
        let seqs: Vec<u64> = contents.records.iter().map(|r| r.seq).collect();
        assert_eq!(seqs, [0, 1, 2]);
        let torn_files: Vec<_> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with("session.torn-"))
            .collect();
        assert_eq!(torn_files.len(), 1);
        assert_eq!(std::fs::read(torn_files[0].path()).unwrap().len(), 31);
    }

    #[test]
    fn a_log_has_one_writer_at_a_time() {
        let dir = tempfile::tempdir().unwrap();
        let path = log_path(dir.path(), "demo", "P01");
        let mut first = SessionLog::create(&path, "P01").unwrap();
        first.append(0.0, Event::ConsentDeclined).unwrap();
        let err = match SessionLog::resume(&path) {
            Err(e @ StudyError::LogInUse { .. }) => e,
            other => panic!("{other:?}"),
        };
        let pid = std::process::id();
        assert!(
            matches!(err, StudyError::LogInUse { pid: Some(p), .. } if p == pid),
            "{err:?}"
        );
        let text = err.to_string();
        assert!(
            text.contains("demo/P01/session.jsonl") && text.contains(&format!("process {pid}")),
            "{text}"
        );
        assert!(matches!(
            SessionLog::create(&path, "P01"),
            Err(StudyError::LogInUse { .. })
        ));
        // The refused writers wrote nothing.
        assert_eq!(read_log(&path).unwrap().records.len(), 1);
        drop(first);
        let (mut second, records, _) = SessionLog::resume(&path).unwrap();
        assert_eq!(records.len(), 1);
        assert_eq!(second.append(1.0, Event::SessionFinished).unwrap().seq, 1);
    }

    #[test]
    fn a_last_record_without_its_newline_is_ended_before_the_next_append() {
        let dir = tempfile::tempdir().unwrap();
        let path = log_path(dir.path(), "demo", "P01");
        let mut log = SessionLog::create(&path, "P01").unwrap();
        log.append(0.0, Event::ConsentDeclined).unwrap();
        log.append(
            1.0,
            Event::Key {
                key: "ArrowUp".into(),
            },
        )
        .unwrap();
        drop(log);
        // A write cut off just before its newline.
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 1]).unwrap();
        let (mut log, records, torn) = SessionLog::resume(&path).unwrap();
        assert_eq!((records.len(), torn), (2, None));
        log.append(2.0, Event::SessionFinished).unwrap();
        drop(log);
        let contents = read_log(&path).unwrap();
        let seqs: Vec<u64> = contents.records.iter().map(|r| r.seq).collect();
        assert_eq!(seqs, [0, 1, 2]);
        assert_eq!(contents.records[2].event, Event::SessionFinished);
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 3);
        assert!(
            text.ends_with("\"event\":\"session_finished\"}\n"),
            "{text}"
        );
    }

    #[test]
    fn an_id_whose_number_another_id_has_is_refused_naming_both() {
        let dir = tempfile::tempdir().unwrap();
        let first = log_path(dir.path(), "demo", "P01");
        SessionLog::create(&first, "P01").unwrap();
        // A folder without a log is nobody's.
        std::fs::create_dir_all(dir.path().join("demo/P2")).unwrap();
        for (id, number) in [("p01", 1), ("P1", 1), ("P001", 1), ("A-1", 1)] {
            match refuse_shared_number(dir.path(), "demo", id, number) {
                Err(e @ StudyError::NumberTaken { .. }) => {
                    let text = e.to_string();
                    assert!(
                        text.contains(&format!("'{id}'"))
                            && text.contains("'P01'")
                            && text.contains("number 1"),
                        "{text}"
                    );
                }
                other => panic!("{id}: {other:?}"),
            }
        }
        refuse_shared_number(dir.path(), "demo", "P01", 1).unwrap();
        refuse_shared_number(dir.path(), "demo", "P02", 2).unwrap();
        refuse_shared_number(dir.path(), "other-protocol", "P1", 1).unwrap();
    }

    #[test]
    fn a_retry_after_a_full_disk_reuses_what_no_record_reached_and_keeps_every_byte() {
        let dir = tempfile::tempdir().unwrap();
        let path = log_path(dir.path(), "demo", "P01");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        // The first record never made it whole: an empty file, then half a line.
        std::fs::write(&path, "").unwrap();
        let mut log = SessionLog::create(&path, "P01").unwrap();
        assert_eq!(log.append(0.0, Event::ConsentDeclined).unwrap().seq, 0);
        drop(log);
        let path = log_path(dir.path(), "demo", "P02");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, r#"{"seq":0,"time":0.0,"ev"#).unwrap();
        let mut log = SessionLog::create(&path, "P02").unwrap();
        log.append(0.0, Event::ConsentDeclined).unwrap();
        drop(log);
        assert_eq!(read_log(&path).unwrap().records.len(), 1);
        let kept = std::fs::read_to_string(path.with_file_name("session.torn-0.txt")).unwrap();
        assert_eq!(kept, r#"{"seq":0,"time":0.0,"ev"#);
        // A log with a record is refused, and left as it was.
        let before = std::fs::read(&path).unwrap();
        assert!(matches!(
            SessionLog::create(&path, "P02"),
            Err(StudyError::ParticipantExists { .. })
        ));
        assert_eq!(std::fs::read(&path).unwrap(), before);
    }

    #[test]
    fn a_resume_completes_a_torn_copy_cut_short_and_keeps_a_different_one() {
        let dir = tempfile::tempdir().unwrap();
        let path = log_path(dir.path(), "demo", "P01");
        let mut log = SessionLog::create(&path, "P01").unwrap();
        log.append(0.0, Event::ConsentDeclined).unwrap();
        drop(log);
        let valid = std::fs::metadata(&path).unwrap().len();
        let tail = br#"{"seq":1,"time":1.0,"event":"ke"#;
        let aside = path.with_file_name(format!("session.torn-{valid}.txt"));
        let append_tail = || {
            let mut f = OpenOptions::new().append(true).open(&path).unwrap();
            f.write_all(tail).unwrap();
        };
        // An earlier resume created the copy, then the disk filled before it was written.
        append_tail();
        std::fs::write(&aside, &tail[..5]).unwrap();
        let (log, records, torn) = SessionLog::resume(&path).unwrap();
        assert_eq!((records.len(), torn), (1, Some(31)));
        drop(log);
        assert_eq!(std::fs::read(&aside).unwrap(), tail);
        // Another torn line at the same place, but different: both are kept.
        let other = path.with_file_name(format!("session.torn-{valid}.txt"));
        std::fs::write(&other, b"something else").unwrap();
        append_tail();
        SessionLog::resume(&path).unwrap();
        assert_eq!(std::fs::read(&other).unwrap(), b"something else");
        let second = path.with_file_name(format!("session.torn-{valid}-2.txt"));
        assert_eq!(std::fs::read(&second).unwrap(), tail);
        assert_eq!(std::fs::metadata(&path).unwrap().len(), valid);
    }

    /// Found by `tests/integration/fuzz_log.rs`: a last record whose `seq` is u64::MAX made resume
    /// overflow (a panic in a debug build; in a release build the next event was numbered 0,
    /// repeating the log's numbers). It is refused as a corrupt line, the log left as it was.
    #[test]
    fn a_last_seq_with_no_next_number_is_refused_on_resume() {
        let dir = tempfile::tempdir().unwrap();
        let path = log_path(dir.path(), "demo", "P01");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let text = format!(
            "{{\"seq\":0,\"time\":0.0,\"event\":\"key\",\"key\":\"ArrowUp\"}}\n\
             {{\"seq\":{},\"time\":1.0,\"event\":\"key\",\"key\":\"ArrowUp\"}}\n",
            u64::MAX
        );
        std::fs::write(&path, &text).unwrap();
        match SessionLog::resume(&path) {
            Err(e @ StudyError::CorruptLog { line: 2, .. }) => {
                let message = e.to_string();
                assert!(
                    message.contains("demo/P01/session.jsonl") && message.contains("line 2"),
                    "{message}"
                );
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
    }

    /// Found by `tests/integration/fuzz_log.rs` in a debug build: a log resumed at seq u64::MAX - 1
    /// wrote u64::MAX, then overflowed counting on. The last number is written once and the
    /// next append is refused, the log keeping every number once.
    #[test]
    fn the_last_sequence_number_is_written_once_and_then_appends_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = log_path(dir.path(), "demo", "P01");
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        let text = format!(
            "{{\"seq\":{},\"time\":1.0,\"event\":\"key\",\"key\":\"ArrowUp\"}}\n",
            u64::MAX - 1
        );
        std::fs::write(&path, &text).unwrap();
        let (mut log, _, _) = SessionLog::resume(&path).unwrap();
        assert_eq!(
            log.append(2.0, Event::SessionAborted).unwrap().seq,
            u64::MAX
        );
        let err = log.append(3.0, Event::SessionAborted).unwrap_err();
        let message = crate::error_text(&err);
        assert!(message.contains("used up"), "{message}");
        let seqs: Vec<u64> = read_log(&path)
            .unwrap()
            .records
            .iter()
            .map(|r| r.seq)
            .collect();
        assert_eq!(seqs, [u64::MAX - 1, u64::MAX]);
    }

    #[test]
    fn a_damaged_middle_line_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(LOG_FILE);
        std::fs::write(
            &path,
            "{\"seq\":0,\"time\":0.0,\"event\":\"consent_declined\"}\nnot json\n",
        )
        .unwrap();
        match read_log(&path) {
            Err(StudyError::CorruptLog { line, .. }) => assert_eq!(line, 2),
            other => panic!("{other:?}"),
        }
    }
}
