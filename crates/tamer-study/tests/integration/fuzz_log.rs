//! Fuzzing the session log reader ([`read_log`]) and the resume that reads it
//! ([`SessionLog::resume`]) with proptest, as ordinary tests.
//!
//! A participant's `session.jsonl` is the study's data: it survives kills, full disks and
//! power cuts, gets copied between machines, opened in editors and damaged by disks. Whatever
//! its bytes, reading it must return (no panic) and either give the records or a
//! [`StudyError::CorruptLog`] naming the file and the line; what a crash can leave (a valid
//! log cut anywhere) must always load, keep every whole record, and resume to a valid log
//! that keeps the torn bytes aside. The valid log is a real one: a short session run
//! headless with a simulated teacher (keys and bank-scored speech, an experimenter pause),
//! so every common event kind is in it. The inputs are arbitrary bytes, lines of that log
//! mixed with garbage, the log cut anywhere and at line ends, with random bytes
//! overwritten, with two lines glued together, and with its last `seq` set to any number.
//!
//! Each property runs 256 cases by default (`PROPTEST_CASES` overrides, e.g. for a longer
//! fuzzing run); each finishes in a few seconds in a release build.

// The reader's own `Result<_, StudyError>` is passed through threads and helpers as is.
#![allow(clippy::result_large_err)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::common;

use common::{bounded, config};
use proptest::prelude::*;
use tamer_study::{
    Event, LogContents, Protocol, Record, Script, SessionLog, StudyError, read_log, run_session,
};

fn protocols_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols")
}

/// A whole session's log: practice, a key condition with an experimenter pause and a
/// spoken one, 20-step episodes, taught by an expert teacher (bank-scored phrases, so no
/// models are needed).
fn valid_log() -> &'static [u8] {
    static LOG: OnceLock<Vec<u8>> = OnceLock::new();
    LOG.get_or_init(|| {
        let text = serde_json::json!({
            "id": "fuzz", "title": "fuzz",
            "domain": {"env": "mountain-car", "params": {"max_episode_steps": 20}},
            "step_rate_hz": 10.0, "seed": 7,
            "conditions": [{"condition": "deep-tamer"}, {"condition": "nlp"}],
            "order": {"policy": "fixed"},
            "practice": {"iterations": 1, "condition": "deep-tamer"},
            "training": {"episodes": 2},
            "evaluation": {"runs": 1},
            "pauses": {"key_pause_seconds": 1.0},
            "keys": {"ArrowUp": 1.0, "ArrowDown": -1.0},
            "microphone": "voice-activity",
            "questionnaires": {"pre": [], "post_condition": []}
        });
        let protocol =
            Protocol::from_json(&text.to_string(), &protocols_dir().join("fuzz.json")).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let script = serde_json::json!({"blocks": {
            "default": {"teacher": {"person": "expert", "seed": 1, "scorer": "bank"}},
            "deep-tamer": {
                "events": [{"at": 0.5, "experimenter": "pause"},
                           {"at": 1.5, "experimenter": "resume"}],
                "teacher": {"person": "expert", "seed": 1, "scorer": "bank"}
            }
        }});
        let script =
            Script::from_json(&script.to_string(), &dir.path().join("s.json"), &protocol).unwrap();
        let log = run_session(protocol, dir.path(), "P01", &script).unwrap();
        std::fs::read(log).unwrap()
    })
}

/// The valid log's records, as the reader gives them.
fn valid_records() -> &'static [Record] {
    static RECORDS: OnceLock<Vec<Record>> = OnceLock::new();
    RECORDS.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("session.jsonl");
        std::fs::write(&path, valid_log()).unwrap();
        let records = read_log(&path).unwrap().records;
        // The fixture has what the docs above promise.
        let has = |f: fn(&Event) -> bool| records.iter().any(|r| f(&r.event));
        assert!(has(|e| matches!(e, Event::SessionStarted { .. })));
        assert!(has(|e| matches!(e, Event::Halted { .. })));
        assert!(has(|e| matches!(e, Event::Continued { .. })));
        assert!(has(|e| matches!(e, Event::Key { .. })));
        assert!(has(|e| matches!(e, Event::UtteranceScored { .. })));
        assert!(has(|e| matches!(e, Event::Feedback { .. })));
        assert!(has(|e| matches!(e, Event::EpisodeEnded { .. })));
        assert!(has(|e| matches!(e, Event::Evaluation { .. })));
        assert!(has(|e| matches!(e, Event::SessionFinished)));
        records
    })
}

/// The byte offset just past each line of the valid log (its newline included).
fn line_ends() -> Vec<usize> {
    let log = valid_log();
    (0..log.len())
        .filter(|&i| log[i] == b'\n')
        .map(|i| i + 1)
        .collect()
}

/// A participant folder with `bytes` as its log; the folder lives as long as the guard.
fn log_with(bytes: &[u8]) -> (PathBuf, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fuzz/P01/session.jsonl");
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(&path, bytes).unwrap();
    (path, dir)
}

fn read(path: &Path) -> Result<LogContents, StudyError> {
    let path = path.to_owned();
    bounded(move || read_log(&path))
}

/// What every read must satisfy: the complete part and the torn tail make up the file, and
/// an error is a corrupt log naming the file and a line of it.
fn check_read(
    path: &Path,
    bytes: &[u8],
    result: &Result<LogContents, StudyError>,
) -> Result<(), TestCaseError> {
    match result {
        Ok(contents) => {
            let torn = contents.torn_tail.as_ref().map_or(0, Vec::len);
            prop_assert_eq!(contents.valid_len as usize + torn, bytes.len());
            if let Some(tail) = &contents.torn_tail {
                prop_assert!(!tail.is_empty() && !tail.contains(&b'\n'));
                prop_assert_eq!(&bytes[contents.valid_len as usize..], tail.as_slice());
            }
            let lines = bytes[..contents.valid_len as usize]
                .split(|&b| b == b'\n')
                .filter(|l| !l.is_empty())
                .count();
            prop_assert_eq!(contents.records.len(), lines);
        }
        Err(StudyError::CorruptLog { path: p, line, .. }) => {
            prop_assert_eq!(p, path);
            let lines = bytes.split(|&b| b == b'\n').count();
            prop_assert!(*line >= 1 && *line <= lines, "line {} of {}", line, lines);
            let text = result.as_ref().unwrap_err().to_string();
            prop_assert!(
                text.contains(&path.display().to_string())
                    && text.contains(&format!("line {line}")),
                "{}",
                text
            );
        }
        Err(other) => prop_assert!(false, "not a corrupt-log error: {other:?}"),
    }
    Ok(())
}

/// Resumes the log at `path` as `study resume` does and appends one event: a log that reads
/// resumes, keeps its records, sets a torn tail aside byte for byte, and is valid afterwards
/// with the new record numbered next; one that does not read is refused with the same error.
fn check_resume(path: &Path, read: &Result<LogContents, StudyError>) -> Result<(), TestCaseError> {
    let p = path.to_owned();
    let resumed = bounded(move || {
        SessionLog::resume(&p).and_then(|(mut log, records, torn)| {
            let appended = log.append(1e6, Event::SessionAborted)?;
            Ok((records, torn, appended))
        })
    });
    let contents = match read {
        Ok(contents) => contents,
        Err(e) => {
            let err = resumed.err().map(|e| e.to_string());
            prop_assert_eq!(err, Some(e.to_string()));
            return Ok(());
        }
    };
    if contents.records.last().is_some_and(|r| r.seq == u64::MAX) {
        // No next number: see `any_last_seq_resumes_with_the_next_one_or_is_refused`.
        let refused = matches!(resumed, Err(StudyError::CorruptLog { .. }));
        prop_assert!(refused, "{:?}", resumed.map(|r| r.2));
        return Ok(());
    }
    let (records, torn, appended) = match resumed {
        Ok(r) => r,
        Err(e) => {
            prop_assert!(false, "a readable log was not resumed: {}", e);
            unreachable!()
        }
    };
    prop_assert_eq!(&records, &contents.records);
    prop_assert_eq!(torn, contents.torn_tail.as_ref().map(Vec::len));
    let expected_seq = contents
        .records
        .last()
        .map_or(Some(0), |r| r.seq.checked_add(1));
    prop_assert_eq!(Some(appended.seq), expected_seq);
    let after = read_log(path);
    let after = match after {
        Ok(a) => a,
        Err(e) => {
            prop_assert!(false, "the resumed log does not read: {}", e);
            unreachable!()
        }
    };
    prop_assert_eq!(after.torn_tail, None);
    prop_assert_eq!(after.records.len(), contents.records.len() + 1);
    prop_assert_eq!(
        &after.records[..contents.records.len()],
        contents.records.as_slice()
    );
    prop_assert_eq!(&after.records[contents.records.len()], &appended);
    if let Some(tail) = &contents.torn_tail {
        let aside = path.with_file_name(format!("session.torn-{}.txt", contents.valid_len));
        prop_assert_eq!(&std::fs::read(aside).unwrap(), tail);
    }
    Ok(())
}

/// One line of something log-like: a line of the valid log, one mangled, or garbage.
fn log_like_line() -> impl Strategy<Value = Vec<u8>> {
    let lines = valid_log()
        .split(|&b| b == b'\n')
        .filter(|l| !l.is_empty())
        .count();
    let line = move |i: prop::sample::Index| -> Vec<u8> {
        valid_log()
            .split(|&b| b == b'\n')
            .filter(|l| !l.is_empty())
            .nth(i.index(lines))
            .unwrap()
            .to_vec()
    };
    prop_oneof![
        4 => any::<prop::sample::Index>().prop_map(line),
        2 => (any::<prop::sample::Index>(), any::<prop::sample::Index>())
            .prop_map(move |(i, cut)| { let l = line(i); l[..cut.index(l.len())].to_vec() }),
        1 => Just(Vec::new()),
        1 => Just(b"\r".to_vec()),
        1 => "[ -~]{0,40}".prop_map(String::into_bytes),
        1 => proptest::collection::vec(any::<u8>(), 0..40),
        1 => Just(br#"{"seq":0,"time":0.0,"event":"no_such_event"}"#.to_vec()),
        1 => Just(br#"{"seq":-1,"time":1e999,"event":"session_finished"}"#.to_vec()),
        1 => Just(b"[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[".to_vec()),
    ]
}

proptest! {
    #![proptest_config(config(256))]

    /// Arbitrary bytes read as records or a corrupt-log error naming the file and line, and
    /// resume agrees with the reader.
    #[test]
    fn arbitrary_bytes_read_or_are_refused_naming_the_file(
        bytes in proptest::collection::vec(any::<u8>(), 0..2048),
    ) {
        let (path, _dir) = log_with(&bytes);
        let result = read(&path);
        check_read(&path, &bytes, &result)?;
        check_resume(&path, &result)?;
    }

    /// Lines of the real log, mangled lines and garbage, in any order and with or without
    /// a final newline: the same as for arbitrary bytes, and a file of only whole lines of
    /// the log reads exactly those records.
    #[test]
    fn log_like_lines_read_or_are_refused_naming_the_file(
        lines in proptest::collection::vec(log_like_line(), 0..12),
        final_newline in any::<bool>(),
    ) {
        let mut bytes = lines.join(&b'\n');
        if final_newline && !lines.is_empty() {
            bytes.push(b'\n');
        }
        let (path, _dir) = log_with(&bytes);
        let result = read(&path);
        check_read(&path, &bytes, &result)?;
        let whole: Option<Vec<Record>> = lines
            .iter()
            .map(|l| serde_json::from_slice::<Record>(l).ok())
            .collect();
        if let Some(records) = whole {
            prop_assert_eq!(&result.as_ref().unwrap().records, &records);
        }
        check_resume(&path, &result)?;
    }

    /// What a killed process leaves: the valid log cut at any byte reads every whole record
    /// before the cut (a last record lacking only its newline included) and no more; the
    /// rest is the torn tail; resuming keeps the records, sets the tail aside and continues.
    #[test]
    fn a_valid_log_cut_anywhere_keeps_every_whole_record_and_resumes(
        cut in any::<prop::sample::Index>(),
    ) {
        let log = valid_log();
        let cut = cut.index(log.len() + 1);
        let bytes = &log[..cut];
        let (path, _dir) = log_with(bytes);
        let result = read(&path);
        check_read(&path, bytes, &result)?;
        let contents = result.as_ref().expect("a cut log reads");
        let ends = line_ends();
        let whole = ends.iter().filter(|&&end| end <= cut).count();
        // Cut just before a newline: the record is whole but for it, and is kept.
        let unterminated = ends.contains(&(cut + 1));
        let kept = whole + usize::from(unterminated);
        prop_assert_eq!(contents.records.as_slice(), &valid_records()[..kept]);
        let at_boundary = cut == 0 || ends.contains(&cut) || unterminated;
        prop_assert_eq!(contents.torn_tail.is_none(), at_boundary);
        check_resume(&path, &result)?;
    }

    /// The valid log cut at a line end (what a clean stop or an fsync'd crash leaves) reads
    /// that prefix exactly: no torn tail, every byte valid.
    #[test]
    fn a_valid_log_cut_at_a_line_end_loads_that_prefix(line in any::<prop::sample::Index>()) {
        let ends = line_ends();
        let lines = line.index(ends.len() + 1);
        let cut = if lines == 0 { 0 } else { ends[lines - 1] };
        let bytes = &valid_log()[..cut];
        let (path, _dir) = log_with(bytes);
        let result = read(&path);
        check_read(&path, bytes, &result)?;
        let contents = result.as_ref().unwrap();
        prop_assert_eq!(contents.records.as_slice(), &valid_records()[..lines]);
        prop_assert_eq!((contents.torn_tail.as_ref(), contents.valid_len), (None, cut as u64));
        check_resume(&path, &result)?;
    }

    /// The valid log with up to eight bytes overwritten (a damaged disk or copy): it reads
    /// or is refused; the lines before the first damaged one read as they were; a refusal
    /// names a line at or after the first damaged one; resume agrees with the reader.
    #[test]
    fn a_valid_log_with_bytes_overwritten_reads_or_names_a_damaged_line(
        pokes in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
    ) {
        let mut bytes = valid_log().to_vec();
        let mut first = usize::MAX;
        for (at, byte) in pokes {
            let at = at.index(bytes.len());
            if bytes[at] != byte {
                first = first.min(at);
            }
            bytes[at] = byte;
        }
        let (path, _dir) = log_with(&bytes);
        let result = read(&path);
        check_read(&path, &bytes, &result)?;
        let ends = line_ends();
        // Whole lines before the first changed byte (a changed newline ends the line before).
        let intact = ends.iter().filter(|&&end| end <= first).count();
        match &result {
            Ok(contents) => {
                prop_assert!(contents.records.len() >= intact);
                prop_assert_eq!(&contents.records[..intact], &valid_records()[..intact]);
            }
            Err(StudyError::CorruptLog { line, .. }) => {
                prop_assert!(*line > intact, "line {} is before the damage (line {})", line, intact + 1);
            }
            Err(_) => unreachable!("check_read allows only corrupt-log errors"),
        }
        check_resume(&path, &result)?;
    }

    /// Two lines glued into one (a newline lost, or a record appended to one that lacked
    /// its newline): a corrupt-log error naming exactly that line, which resume refuses too
    /// instead of appending to a log it cannot read; gluing nothing onto the last line
    /// leaves a log that reads whole.
    #[test]
    fn glued_lines_are_refused_naming_the_line(
        line in any::<prop::sample::Index>(),
        torn_part in any::<prop::sample::Index>(),
        cut_first in any::<bool>(),
    ) {
        let log = valid_log();
        let ends = line_ends();
        let i = line.index(ends.len());
        let end = ends[i] - 1; // the newline after line i + 1
        let start = if i == 0 { 0 } else { ends[i - 1] };
        // Either the whole line loses its newline, or a torn start of it does (a write cut
        // off, then the next session's record appended after it).
        let keep = if cut_first { start + 1 + torn_part.index(end - start - 1) } else { end };
        let mut bytes = log[..keep].to_vec();
        bytes.extend_from_slice(&log[end + 1..]);
        let (path, _dir) = log_with(&bytes);
        let result = read(&path);
        check_read(&path, &bytes, &result)?;
        let last = i + 1 == ends.len();
        if last && keep == end {
            prop_assert_eq!(result.as_ref().unwrap().records.as_slice(), valid_records());
        } else if last {
            prop_assert!(result.as_ref().unwrap().torn_tail.is_some());
        } else {
            prop_assert!(
                matches!(&result, Err(StudyError::CorruptLog { line, .. }) if *line == i + 1),
                "{:?}",
                result.as_ref().err()
            );
        }
        check_resume(&path, &result)?;
    }

    /// The last record's `seq` set to any number, the largest included: resume continues
    /// with the next number, or refuses the log naming it; it never wraps round to 0.
    #[test]
    fn any_last_seq_resumes_with_the_next_one_or_is_refused(
        seq in prop_oneof![Just(u64::MAX), Just(u64::MAX - 1), any::<u64>()],
        lines in 1usize..6,
    ) {
        let ends = line_ends();
        let log = valid_log();
        let mut records: Vec<Record> = valid_records()[..lines].to_vec();
        records.last_mut().unwrap().seq = seq;
        let mut bytes = log[..if lines > 1 { ends[lines - 2] } else { 0 }].to_vec();
        bytes.extend_from_slice(&serde_json::to_vec(records.last().unwrap()).unwrap());
        bytes.push(b'\n');
        let (path, _dir) = log_with(&bytes);
        let result = read(&path);
        check_read(&path, &bytes, &result)?;
        prop_assert_eq!(&result.as_ref().unwrap().records, &records);
        let p = path.clone();
        let resumed = bounded(move || {
            SessionLog::resume(&p).and_then(|(mut log, _, _)| log.append(1e6, Event::SessionAborted))
        });
        match seq.checked_add(1) {
            Some(next) => prop_assert_eq!(resumed.unwrap().seq, next),
            None => {
                let err = resumed.unwrap_err();
                prop_assert!(
                    matches!(&err, StudyError::CorruptLog { line, .. } if *line == lines),
                    "{:?}",
                    err
                );
                prop_assert!(err.to_string().contains(&path.display().to_string()));
                prop_assert_eq!(std::fs::read(&path).unwrap(), bytes, "the refused log is unchanged");
            }
        }
    }
}
