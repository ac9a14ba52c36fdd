//! `tamer-lab listen`: live microphone -> utterance -> transcript -> score, as it happens.
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use tamer_audio::{CaptureEvent, MicConfig, Microphone, SegmentMode, VadEvent};
use tamer_models::ModelsDir;
use tamer_speech::{SpeechError, SpeechPipeline, SpokenFeedback};

use super::speech::WhisperArgs;

#[derive(Debug, Args)]
pub struct ListenArgs {
    /// Replay this WAV file in virtual time instead of the microphone (same detector and
    /// pipeline; for headless checks and recorded sessions).
    #[arg(long)]
    replay: Option<PathBuf>,
    /// One JSON object per feedback event instead of text.
    #[arg(long)]
    json: bool,
    /// Capture from this input device (an id from --list-microphones) instead of the
    /// system's default.
    #[arg(long, value_name = "ID")]
    microphone: Option<String>,
    /// Print the input devices (id, then name) and exit.
    #[arg(long)]
    list_microphones: bool,
    #[command(flatten)]
    whisper: WhisperArgs,
}

pub fn run(args: ListenArgs) -> anyhow::Result<()> {
    if args.list_microphones {
        return super::print_devices(tamer_audio::input_devices()?, "input device (microphone)");
    }
    let models = ModelsDir::resolve(args.whisper.models_dir.clone());
    let mut pipeline = SpeechPipeline::installed(&models, args.whisper.config())?;
    let mode = SegmentMode::default();
    if let Some(path) = &args.replay {
        let replay = tamer_audio::replay_wav(path, 0.0, &mode)?;
        for event in replay {
            if let Some(VadEvent::Utterance(utterance)) = event.into_speech() {
                handle(&mut pipeline, &utterance, args.json)?;
            }
        }
        return Ok(());
    }
    let microphone = Microphone::open(MicConfig::default().on_device(args.microphone.clone()))?;
    eprintln!(
        "listening on '{}' ({} Hz, {} channel(s)); speak, Ctrl-C to stop",
        microphone.device_name(),
        microphone.device_sample_rate(),
        microphone.device_channels()
    );
    loop {
        let event = microphone
            .events()
            .recv()
            .context("the capture thread stopped")?;
        match event {
            CaptureEvent::Speech(VadEvent::SpeechStarted { onset, .. }) => {
                eprintln!("[{onset:7.2} s] speech...");
            }
            CaptureEvent::Speech(VadEvent::Utterance(utterance)) => {
                handle(&mut pipeline, &utterance, args.json)?;
            }
            CaptureEvent::Level(_) => {}
            CaptureEvent::DeviceLost(error) => return Err(error.into()),
        }
    }
}

/// Prints one utterance's feedback; a runaway decode is reported and skipped.
fn handle(
    pipeline: &mut SpeechPipeline,
    utterance: &tamer_audio::Utterance,
    json: bool,
) -> anyhow::Result<()> {
    match pipeline.feedback(utterance) {
        Ok(Some(feedback)) => print_feedback(&feedback, json),
        Ok(None) => eprintln!(
            "[{:7.2} s] no words in {:.1} s of sound; no feedback",
            utterance.onset,
            utterance.end - utterance.onset
        ),
        Err(error @ SpeechError::Runaway { .. }) => eprintln!("warning: {error}"),
        Err(error) => return Err(error.into()),
    }
    Ok(())
}

fn print_feedback(feedback: &SpokenFeedback, json: bool) {
    if json {
        println!(
            "{}",
            serde_json::to_string(feedback).expect("feedback serialises")
        );
    } else {
        println!(
            "[{:7.2}-{:7.2} s] {:+.2}  {:?}  ({:.0} ms)",
            feedback.onset,
            feedback.end,
            feedback.score,
            feedback.transcript,
            feedback.latency * 1000.0
        );
    }
}
