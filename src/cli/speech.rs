//! `tamer-lab speech bench`: transcription accuracy and utterance-to-feedback latency.
//!
//! Two sets: the committed espeak-ng fixtures (`assets/audio/fixtures.json`), run the way live
//! speech is (replayed through the voice-activity detector, each utterance transcribed and
//! scored), and real recorded human speech (`assets/speech/human/`, read and spoken clips from
//! CMU Sphinx's test data), each clip transcribed whole. Latency is wall-clock transcription
//! plus scoring of a finished utterance, the part this machine controls; the detector's
//! end-of-speech hangover comes on top and is printed separately.
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Subcommand};
use serde::Deserialize;
use tamer_audio::{SegmentMode, VadEvent};
use tamer_models::ModelsDir;
use tamer_speech::wer;
use tamer_speech::{AudioContext, SpeechPipeline, TranscriberConfig};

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
    /// Encoder context in frames of 20 ms: a number (at least 512 recommended) or `full`.
    #[arg(long, default_value = "512", value_parser = parse_audio_ctx)]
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
}

/// One measured clip.
struct Row {
    set: &'static str,
    file: String,
    speech_s: f64,
    reference: String,
    hypothesis: String,
    latencies: Vec<f64>,
    hangover_s: Option<f64>,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

fn bench(args: BenchArgs) -> anyhow::Result<()> {
    let models = ModelsDir::resolve(args.whisper.models_dir.clone());
    let config = args.whisper.config();
    let mut pipeline = SpeechPipeline::installed(&models, config)?;
    let repeat = args.repeat.max(1);
    let mut rows = Vec::new();

    let list: FixtureList = serde_json::from_str(
        &std::fs::read_to_string(&args.fixtures)
            .with_context(|| format!("reading {}", args.fixtures.display()))?,
    )
    .with_context(|| format!("parsing {}", args.fixtures.display()))?;
    let fixture_dir = args.fixtures.parent().unwrap_or(Path::new("."));
    let mut silent_clips = (0, 0);
    for fixture in &list.fixtures {
        if fixture.kind == "multi" {
            continue;
        }
        let path = fixture_dir.join(&fixture.file);
        let mut texts = Vec::new();
        let mut latencies = Vec::new();
        let mut speech_s = 0.0;
        let mut hangover_s = None;
        let replay = tamer_audio::replay_wav(&path, 0.0, &SegmentMode::default())?;
        for event in replay {
            let Some(VadEvent::Utterance(utterance)) = event.into_speech() else {
                continue;
            };
            speech_s += utterance.end - utterance.onset;
            hangover_s = Some(utterance.emitted_at - utterance.end);
            for run in 0..repeat {
                if let Some(feedback) = pipeline.feedback(&utterance)? {
                    latencies.push(feedback.latency);
                    if run == 0 {
                        texts.push(feedback.transcript);
                    }
                }
            }
        }
        if fixture.transcript.is_empty() {
            silent_clips.1 += 1;
            silent_clips.0 += usize::from(texts.is_empty());
        }
        rows.push(Row {
            set: "fixture",
            file: fixture.file.clone(),
            speech_s,
            reference: fixture.transcript.clone(),
            hypothesis: texts.join(" "),
            latencies,
            hangover_s,
        });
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
        let mut latencies = Vec::new();
        let mut hypothesis = String::new();
        for run in 0..repeat {
            if let Some(feedback) = pipeline.feedback_for(&audio.samples, 0.0, audio.duration())? {
                latencies.push(feedback.latency);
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
            latencies,
            hangover_s: None,
        });
    }

    println!(
        "settings: threads {}, audio_ctx {:?}, greedy, {} run(s) per clip",
        config.threads, config.audio_ctx, repeat
    );
    println!(
        "{:<8} {:<46} {:>6} {:>5} {:>8} {:>8}  transcript",
        "set", "file", "speech", "exact", "p50 ms", "max ms"
    );
    for row in &rows {
        let mut sorted = row.latencies.clone();
        sorted.sort_by(f64::total_cmp);
        let exact = if wer::word_exact(&row.reference, &row.hypothesis) {
            "yes"
        } else {
            "NO"
        };
        println!(
            "{:<8} {:<46} {:>5.2}s {:>5} {:>8.0} {:>8.0}  {:?}",
            row.set,
            row.file,
            row.speech_s,
            exact,
            percentile(&sorted, 50.0) * 1000.0,
            sorted.last().copied().unwrap_or(f64::NAN) * 1000.0,
            row.hypothesis
        );
    }

    println!();
    for set in ["fixture", "human"] {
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
    let mut short: Vec<f64> = rows
        .iter()
        .filter(|r| (1.0..=3.0).contains(&r.speech_s))
        .flat_map(|r| r.latencies.iter().copied())
        .collect();
    short.sort_by(f64::total_cmp);
    let mut all: Vec<f64> = rows
        .iter()
        .flat_map(|r| r.latencies.iter().copied())
        .collect();
    all.sort_by(f64::total_cmp);
    println!(
        "latency, utterances of 1-3 s (n={}): p50 {:.0} ms, p95 {:.0} ms  (target p50 <= 400, p95 <= 800)",
        short.len(),
        percentile(&short, 50.0) * 1000.0,
        percentile(&short, 95.0) * 1000.0
    );
    println!(
        "latency, all utterances (n={}): p50 {:.0} ms, p95 {:.0} ms",
        all.len(),
        percentile(&all, 50.0) * 1000.0,
        percentile(&all, 95.0) * 1000.0
    );
    if let Some(hangover) = rows.iter().find_map(|r| r.hangover_s) {
        println!(
            "the detector closes an utterance {:.0} ms after speech ends (its hangover), before the above",
            hangover * 1000.0
        );
    }
    Ok(())
}
