//! Each utterance's audio, kept as a WAV beside the session log when the protocol says so
//! (`save_utterance_audio`, on by default).
//!
//! The file is `<participant>/audio/<block>-<seq>.wav`: the block (`practice` or the
//! condition id) and the `seq` of the utterance record that names it, so a name is stable
//! and sorts in session order. It holds the utterance from its onset to its end, 16 kHz
//! mono 16-bit PCM: its first sample is at the record's `onset`. It is written to a
//! temporary file, fsync'd and renamed into place before the record is appended, so a
//! record never names a missing or half-written file. A crash between the two leaves a
//! WAV no record names; it is kept, and a later utterance that would get its name takes
//! the next free one (`-2`, ...): no file of a participant's is ever overwritten.

use crate::StudyError;
use std::fmt;
use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use tamer_audio::{SAMPLE_RATE, Utterance};

/// The folder of a participant's recordings, inside their folder.
pub const AUDIO_DIR: &str = "audio";

/// What the microphone heard of an utterance (its samples and their times), given to the
/// session with the speech pipeline's report on it. Shared, so that an input carrying it
/// stays cheap to clone.
#[derive(Clone, PartialEq)]
pub struct Recording(Arc<Utterance>);

impl From<Utterance> for Recording {
    fn from(utterance: Utterance) -> Self {
        Self(Arc::new(utterance))
    }
}

impl fmt::Debug for Recording {
    // Tens of thousands of samples say nothing in a log line or a test failure.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Recording")
            .field("onset", &self.0.onset)
            .field("end", &self.0.end)
            .field("samples", &self.0.samples.len())
            .finish()
    }
}

impl Recording {
    /// The samples from the utterance's onset to its end (the pre-roll and hangover the
    /// detector kept around it are left out, so the file lines up with the record).
    pub fn speech(&self) -> &[f32] {
        let u = &*self.0;
        let index = |t: f64| {
            let i = ((t - u.start) * f64::from(SAMPLE_RATE)).round().max(0.0);
            (i as usize).min(u.samples.len())
        };
        let from = index(u.onset);
        &u.samples[from..index(u.end).max(from)]
    }
}

/// Writes `recording`'s speech as `<log folder>/audio/<block>-<seq>.wav` (or the next free
/// name) crash-safely, and returns its path relative to the log's folder, with `/` on
/// every platform, for the record. The session's lock on the log makes it the only writer.
pub(crate) fn save(
    log: &Path,
    block: &str,
    seq: u64,
    recording: &Recording,
) -> Result<String, StudyError> {
    let participant = log.parent().unwrap_or(Path::new("."));
    let dir = participant.join(AUDIO_DIR);
    let created = !dir.is_dir();
    std::fs::create_dir_all(&dir).map_err(StudyError::io(&dir))?;
    let stem = format!("{block}-{seq:06}");
    let name = (1..)
        .map(|n| match n {
            1 => format!("{stem}.wav"),
            n => format!("{stem}-{n}.wav"),
        })
        .find(|name| !dir.join(name).exists())
        .expect("some name is free");
    let path = dir.join(&name);
    let part = dir.join(format!(".{name}.part"));
    let bytes = tamer_audio::wav_bytes(recording.speech());
    File::create(&part)
        .and_then(|mut f| f.write_all(&bytes).and_then(|()| f.sync_all()))
        .map_err(StudyError::io(&part))?;
    std::fs::rename(&part, &path).map_err(StudyError::io(&path))?;
    sync_dir(&dir)?;
    if created {
        sync_dir(participant)?;
    }
    Ok(format!("{AUDIO_DIR}/{name}"))
}

/// Makes a folder's entries (a rename, a new file) durable. POSIX only: elsewhere a
/// folder cannot be opened, and the file system orders its own metadata.
fn sync_dir(dir: &Path) -> Result<(), StudyError> {
    if cfg!(unix) {
        File::open(dir)
            .and_then(|d| d.sync_all())
            .map_err(StudyError::io(dir))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recording(samples: usize, start: f64, onset: f64, end: f64) -> Recording {
        Recording::from(Utterance {
            samples: (0..samples).map(|i| (i as f32 / 1e5).sin()).collect(),
            start,
            onset,
            end,
            emitted_at: end + 0.3,
            pause: None,
        })
    }

    #[test]
    fn the_speech_is_onset_to_end_and_a_taken_name_is_never_overwritten() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("P01/session.jsonl");
        std::fs::create_dir_all(log.parent().unwrap()).unwrap();
        // 0.2 s of pre-roll before the onset, 0.3 s of hangover after the end.
        let r = recording(16_000, 10.0, 10.2, 10.7);
        assert_eq!(r.speech().len(), 8_000);
        assert_eq!(save(&log, "nlp", 7, &r).unwrap(), "audio/nlp-000007.wav");
        // A crash left that name without its record: the next utterance there keeps it.
        let first = std::fs::read(dir.path().join("P01/audio/nlp-000007.wav")).unwrap();
        let other = recording(4_000, 0.0, 0.0, 0.25);
        assert_eq!(
            save(&log, "nlp", 7, &other).unwrap(),
            "audio/nlp-000007-2.wav"
        );
        let audio = dir.path().join("P01/audio");
        assert_eq!(std::fs::read(audio.join("nlp-000007.wav")).unwrap(), first);
        let second = tamer_audio::load_wav(audio.join("nlp-000007-2.wav")).unwrap();
        assert_eq!(second.samples.len(), 4_000);
        // No temporary file is left behind.
        let names: Vec<String> = std::fs::read_dir(&audio)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
    }
}
