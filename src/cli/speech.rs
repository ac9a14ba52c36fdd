//! `tamer-lab speech bench`: transcription accuracy and the latency from the end of speech to
//! the feedback value.
//!
//! Three sets: the committed espeak-ng fixtures (`assets/audio/fixtures.json`) and the phrase
//! bank's recordings (`crates/tamer-teacher/phrases.json`), each run the way live speech is,
//! and real recorded human speech (`assets/speech/human/`, read and spoken clips from CMU
//! Sphinx's test data), each clip transcribed whole for its word error rate.
//!
//! The first two sets say where in each clip the speech ends, so latency is measured from
//! that acoustic end. Each clip is replayed in virtual time through the voice detector, with
//! the room quiet after it so the detector closes the utterance by its hangover as it would
//! live (not at the end of the file), and one speech worker runs the jobs the study's
//! speech thread runs, taking the wall-clock time they really take here: transcription begun
//! at each pause the detector reports (a pause with a later event already waiting is
//! skipped, as the study skips it), and the close, which takes the speculated value or
//! transcribes. A transcript begun at a pause that is a finished sentence ends the turn
//! when it is ready, as the study's does (`--wait-for-hangover` turns that off). The same
//! clips are also timed with transcription begun only at the close.
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Subcommand};
use serde::Deserialize;
use std::time::Instant;

use tamer_audio::{AtPause, CaptureEvent, SegmentMode, VadConfig, VadEvent};
use tamer_models::ModelsDir;
use tamer_speech::wer;
use tamer_speech::{AudioContext, SpeechPipeline, TranscriberConfig};
use tamer_teacher::PhraseBank;

/// Options every command that runs Whisper takes.
#[derive(Debug, Clone, Args)]
pub struct WhisperArgs {
    /// Models directory (default: $TAMER_LAB_MODELS_DIR, else the user cache dir).
    #[arg(long)]
    pub models_dir: Option<PathBuf>,
    /// whisper.cpp threads (default: 2 with 4 cores or more, else 1). On 2 cores, 2 threads
    /// are the fastest while nothing else runs and stall when another program is busy.
    #[arg(long, default_value_t = TranscriberConfig::for_spare_cores().threads)]
    pub threads: usize,
    /// Encoder context in frames of 20 ms: a number (at least 384 recommended) or `full`.
    #[arg(long, default_value = "384", value_parser = parse_audio_ctx)]
    pub audio_ctx: AudioContext,
    /// Transcribe without the initial prompt that says the words are feedback to a robot.
    #[arg(long)]
    pub no_prompt: bool,
}

impl WhisperArgs {
    /// The transcriber settings these options describe.
    pub fn config(&self) -> TranscriberConfig {
        TranscriberConfig {
            threads: self.threads,
            audio_ctx: self.audio_ctx,
            feedback_prompt: !self.no_prompt,
            ..TranscriberConfig::default()
        }
    }
}

fn parse_audio_ctx(text: &str) -> Result<AudioContext, String> {
    if text.eq_ignore_ascii_case("full") {
        return Ok(AudioContext::Full);
    }
    let frames: u32 = text
        .parse()
        .map_err(|_| format!("expected a number of frames or `full`, got {text:?}"))?;
    if frames < 64 {
        return Err(format!("{frames} frames is too few to decode anything"));
    }
    Ok(AudioContext::Fixed(frames))
}

#[derive(Debug, Subcommand)]
pub enum SpeechCommand {
    /// Measure word accuracy and latency on the fixtures and on recorded human speech.
    Bench(BenchArgs),
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Runs of each clip for the latency figures (the transcript is the first run's).
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    /// The espeak-ng fixtures' description.
    #[arg(long, default_value = "assets/audio/fixtures.json")]
    fixtures: PathBuf,
    /// Recorded human speech: a folder with `transcripts.tsv` (file, tab, transcript).
    #[arg(long, default_value = "assets/speech/human")]
    human: PathBuf,
    /// Seconds of silence that close an utterance (default: the detector's own).
    #[arg(long, default_value_t = VadConfig::default().hangover_s)]
    hangover: f64,
    /// Seconds of silence that report a pause, where transcription starts ahead of the close
    /// (default: the detector's own).
    #[arg(long, default_value_t = VadConfig::default().pause_s)]
    pause: f64,
    /// Never end a turn at a pause: every utterance waits for the detector's hangover, as
    /// before turns ended at finished sentences.
    #[arg(long)]
    wait_for_hangover: bool,
    #[command(flatten)]
    whisper: WhisperArgs,
}

pub fn run(command: SpeechCommand) -> anyhow::Result<()> {
    match command {
        SpeechCommand::Bench(args) => bench(args),
    }
}

#[derive(Deserialize)]
struct FixtureList {
    fixtures: Vec<Fixture>,
}

#[derive(Deserialize)]
struct Fixture {
    file: String,
    kind: String,
    transcript: String,
    #[serde(default)]
    segments: Vec<Segment>,
}

#[derive(Deserialize)]
struct Segment {
    onset_s: f64,
    end_s: f64,
}

/// A clip whose speech the file's annotation times.
struct Annotated {
    set: &'static str,
    path: PathBuf,
    reference: String,
    /// Where the speech starts and ends in the clip, seconds; `None` for silence and noise.
    speech: Option<(f64, f64)>,
}

/// One measured clip.
struct Row {
    set: &'static str,
    file: String,
    speech_s: f64,
    reference: String,
    hypothesis: String,
    /// Wall-clock seconds of transcription and scoring, per run and utterance.
    compute: Vec<f64>,
    /// From the acoustic end to the value, transcribing from the pause, per run.
    from_end: Vec<f64>,
    /// The same, transcribing from the close.
    from_end_at_close: Vec<f64>,
    /// From the acoustic end to the detector's close.
    close_after_end: Option<f64>,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

fn sorted(values: impl IntoIterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.into_iter().collect();
    v.sort_by(f64::total_cmp);
    v
}

/// The detector's events for a clip heard live ([`tamer_audio::hear_clip`]: the room quiet
/// after it until the detector closes).
fn detector_events(samples: &[f32], detector: &VadConfig) -> Vec<VadEvent> {
    tamer_audio::hear_clip(samples, 0.0, &SegmentMode::Vad(detector.clone()))
        .into_iter()
        .filter_map(CaptureEvent::into_speech)
        .collect()
}

/// What one speech worker delivers for a clip's detector events.
struct Delivered {
    texts: Vec<String>,
    compute: Vec<f64>,
    /// Transcriptions begun at a pause, and utterances closed.
    speculated: usize,
    closed: usize,
    /// Virtual time the last utterance's value was ready, and when it was closed.
    last: Option<(f64, f64)>,
}

/// Runs the detector's events through one worker in virtual time, each job taking its
/// measured wall-clock time. With `speculate`, each pause is transcribed ahead of the close
/// (a pause with a later event already waiting is skipped, as the study skips it), and with
/// `end_turns` (the least silence) as well, a finished sentence ends its turn when its
/// transcript is ready and that silence has passed ([`tamer_audio::take_turns`]). A close
/// takes the value computed at its pause, or is transcribed when the worker is free.
fn deliver(
    pipeline: &mut SpeechPipeline,
    events: &[VadEvent],
    speculate: bool,
    end_turns: Option<f64>,
) -> anyhow::Result<Delivered> {
    let mut free = f64::NEG_INFINITY;
    let mut speculated = 0;
    let mut failure = None;
    let next_event_after = |t: f64| (events.iter().map(VadEvent::emitted_at)).find(|&e| e > t);
    let raw = events.iter().cloned().map(CaptureEvent::Speech);
    // Each pause's value, with the virtual time it was ready.
    let turns = tamer_audio::take_turns(raw, end_turns, |paused| {
        let begin = free.max(paused.emitted_at);
        let stale = next_event_after(paused.emitted_at).is_some_and(|next| next <= begin);
        if !speculate || stale || failure.is_some() {
            return None;
        }
        let timer = Instant::now();
        let heard = paused.heard_samples();
        let value = pipeline
            .feedback_for(heard, paused.onset, paused.end)
            .map_err(|e| failure = Some(e))
            .ok()?;
        free = begin + timer.elapsed().as_secs_f64();
        speculated += 1;
        let ends_turn_after = (value.as_ref())
            .filter(|v| v.ends_turn())
            .map(|_| free - paused.emitted_at);
        Some(AtPause {
            value: (value, free),
            ends_turn_after,
        })
    });
    if let Some(e) = failure {
        return Err(e.into());
    }
    let mut out = Delivered {
        texts: Vec::new(),
        compute: Vec::new(),
        speculated,
        closed: 0,
        last: None,
    };
    for (utterance, at_pause) in turns
        .into_iter()
        .filter_map(|t| match t.event.into_speech() {
            Some(VadEvent::Utterance(u)) => Some((u, t.at_pause)),
            _ => None,
        })
    {
        out.closed += 1;
        let (value, ready) = match at_pause {
            Some((value, ready)) => (value, ready.max(utterance.emitted_at)),
            None => {
                let begin = free.max(utterance.emitted_at);
                let timer = Instant::now();
                let heard = utterance.heard_samples();
                let value = pipeline.feedback_for(heard, utterance.onset, utterance.end)?;
                free = begin + timer.elapsed().as_secs_f64();
                (value, free)
            }
        };
        if let Some(feedback) = value {
            out.compute.push(feedback.latency);
            out.texts.push(feedback.transcript);
        }
        out.last = Some((ready, utterance.emitted_at));
    }
    Ok(out)
}

fn annotated_clips(args: &BenchArgs) -> anyhow::Result<Vec<Annotated>> {
    let list: FixtureList = serde_json::from_str(
        &std::fs::read_to_string(&args.fixtures)
            .with_context(|| format!("reading {}", args.fixtures.display()))?,
    )
    .with_context(|| format!("parsing {}", args.fixtures.display()))?;
    let fixture_dir = args.fixtures.parent().unwrap_or(Path::new("."));
    let mut clips: Vec<Annotated> = list
        .fixtures
        .into_iter()
        .filter(|f| f.kind != "multi")
        .map(|f| Annotated {
            set: "fixture",
            path: fixture_dir.join(&f.file),
            speech: f
                .segments
                .first()
                .zip(f.segments.last())
                .map(|(a, b)| (a.onset_s, b.end_s)),
            reference: f.transcript,
        })
        .collect();
    let bank = PhraseBank::builtin();
    let folder = bank
        .clips()
        .context("the phrase bank has no recordings: run scripts/make-phrase-clips.sh")?;
    for phrase in bank.phrases() {
        let (Some(clip), Some(seconds)) = (&phrase.clip, phrase.seconds) else {
            continue;
        };
        clips.push(Annotated {
            set: "phrase",
            path: Path::new(&folder.dir).join(clip),
            reference: phrase.text.clone(),
            speech: Some((folder.speech_starts_at, folder.speech_starts_at + seconds)),
        });
    }
    Ok(clips)
}

fn bench(args: BenchArgs) -> anyhow::Result<()> {
    let models = ModelsDir::resolve(args.whisper.models_dir.clone());
    let config = args.whisper.config();
    let mut pipeline = SpeechPipeline::installed(&models, config)?;
    let repeat = args.repeat.max(1);
    let mut rows = Vec::new();

    let detector = VadConfig {
        hangover_s: args.hangover,
        pause_s: args.pause,
        end_turn_at_pause: !args.wait_for_hangover,
        ..VadConfig::default()
    };
    let mut silent_clips = (0, 0);
    let mut jobs = (0, 0);
    for clip in annotated_clips(&args)? {
        let audio = tamer_audio::load_wav(&clip.path)?;
        let events = detector_events(&audio.samples, &detector);
        let mut row = Row {
            set: clip.set,
            file: clip
                .path
                .file_name()
                .map_or_else(String::new, |f| f.to_string_lossy().into()),
            speech_s: clip.speech.map_or(0.0, |(onset, end)| end - onset),
            reference: clip.reference.clone(),
            hypothesis: String::new(),
            compute: Vec::new(),
            from_end: Vec::new(),
            from_end_at_close: Vec::new(),
            close_after_end: None,
        };
        for run in 0..repeat {
            let silence = SegmentMode::Vad(detector.clone()).turn_end_silence();
            let early = deliver(&mut pipeline, &events, true, silence)?;
            let late = deliver(&mut pipeline, &events, false, None)?;
            jobs = (jobs.0 + early.speculated, jobs.1 + early.closed);
            if let (Some((_, end)), Some((ready, closed)), Some((ready_late, _))) =
                (clip.speech, early.last, late.last)
            {
                row.from_end.push(ready - end);
                row.from_end_at_close.push(ready_late - end);
                row.close_after_end = Some(closed - end);
            }
            row.compute.extend(late.compute);
            if run == 0 {
                row.hypothesis = early.texts.join(" ");
            }
        }
        if clip.reference.is_empty() {
            silent_clips.1 += 1;
            silent_clips.0 += usize::from(row.hypothesis.is_empty());
        }
        rows.push(row);
    }

    let human_list = args.human.join("transcripts.tsv");
    let human = std::fs::read_to_string(&human_list)
        .with_context(|| format!("reading the recorded-speech list {}", human_list.display()))?;
    for line in human
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
    {
        let (file, reference) = line.split_once('\t').with_context(|| {
            format!(
                "{}: expected file<TAB>transcript: {line:?}",
                human_list.display()
            )
        })?;
        let audio = tamer_audio::load_wav(args.human.join(file))?;
        let mut compute = Vec::new();
        let mut hypothesis = String::new();
        for run in 0..repeat {
            if let Some(feedback) = pipeline.feedback_for(&audio.samples, 0.0, audio.duration())? {
                compute.push(feedback.latency);
                if run == 0 {
                    hypothesis = feedback.transcript;
                }
            }
        }
        rows.push(Row {
            set: "human",
            file: file.to_string(),
            speech_s: audio.duration(),
            reference: reference.to_string(),
            hypothesis,
            compute,
            from_end: Vec::new(),
            from_end_at_close: Vec::new(),
            close_after_end: None,
        });
    }

    println!(
        "settings: threads {}, audio_ctx {:?}, greedy, {} run(s) per clip, hangover {:.2} s, \
         turns end at finished sentences: {}",
        config.threads,
        config.audio_ctx,
        repeat,
        detector.hangover_s,
        if detector.end_turn_at_pause {
            "yes"
        } else {
            "no"
        }
    );
    println!(
        "{:<8} {:<46} {:>6} {:>5} {:>9} {:>9} {:>9}  transcript",
        "set", "file", "speech", "exact", "work p50", "end->val", "at close"
    );
    let ms = |values: &[f64]| percentile(&sorted(values.iter().copied()), 50.0) * 1000.0;
    for row in &rows {
        let exact = if wer::word_exact(&row.reference, &row.hypothesis) {
            "yes"
        } else {
            "NO"
        };
        println!(
            "{:<8} {:<46} {:>5.2}s {:>5} {:>9.0} {:>9.0} {:>9.0}  {:?}",
            row.set,
            row.file,
            row.speech_s,
            exact,
            ms(&row.compute),
            ms(&row.from_end),
            ms(&row.from_end_at_close),
            row.hypothesis
        );
    }

    println!();
    for set in ["fixture", "phrase", "human"] {
        let of_set: Vec<&Row> = rows
            .iter()
            .filter(|r| r.set == set && !r.reference.is_empty())
            .collect();
        let exact = of_set
            .iter()
            .filter(|r| wer::word_exact(&r.reference, &r.hypothesis))
            .count();
        let (errors, words) = of_set.iter().fold((0, 0), |(e, w), r| {
            let (de, dw) = wer::errors(&r.reference, &r.hypothesis);
            (e + de, w + dw)
        });
        println!(
            "{set:<8} word-exact {exact}/{} ({:.1}%), WER {errors}/{words} = {:.1}%",
            of_set.len(),
            100.0 * exact as f64 / of_set.len().max(1) as f64,
            100.0 * errors as f64 / words.max(1) as f64
        );
    }
    println!(
        "silence/noise clips with no feedback event: {}/{}",
        silent_clips.0, silent_clips.1
    );
    println!(
        "transcriptions begun at a pause: {} for {} utterances closed (pause after {:.2} s)",
        jobs.0, jobs.1, detector.pause_s
    );
    let short = |r: &&Row| (1.0..=3.0).contains(&r.speech_s);
    let line = |what: &str, values: Vec<f64>| {
        println!(
            "{what} (n={}): p50 {:.0} ms, p95 {:.0} ms",
            values.len(),
            percentile(&values, 50.0) * 1000.0,
            percentile(&values, 95.0) * 1000.0
        );
    };
    line(
        "end of speech -> value, utterances of 1-3 s, transcribing from the pause",
        sorted(rows.iter().filter(short).flat_map(|r| r.from_end.clone())),
    );
    line(
        "end of speech -> value, utterances of 1-3 s, transcribing from the close",
        sorted(
            rows.iter()
                .filter(short)
                .flat_map(|r| r.from_end_at_close.clone()),
        ),
    );
    line(
        "end of speech -> value, all annotated utterances, from the pause",
        sorted(rows.iter().flat_map(|r| r.from_end.clone())),
    );
    line(
        "end of speech -> the turn's close, all annotated utterances",
        sorted(rows.iter().filter_map(|r| r.close_after_end)),
    );
    line(
        "transcription + scoring, utterances of 1-3 s (all sets)",
        sorted(rows.iter().filter(short).flat_map(|r| r.compute.clone())),
    );
    Ok(())
}
