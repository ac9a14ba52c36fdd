//! `tamer-lab listen`: live microphone -> utterance -> transcript -> score, as it happens.
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use tamer_audio::{
    AtPause, CaptureEvent, Clock, MicConfig, Microphone, SegmentMode, TurnTaker, VadEvent,
};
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
        // Turns end where the transcript begun at a pause is a finished sentence, as long
        // after the pause as that transcription took, as they would live. A close takes the
        // value found at its pause; a failure there is retried at the close.
        let replay = tamer_audio::replay_wav(path, 0.0, &mode)?;
        let turns = tamer_audio::take_turns(replay, mode.turn_end_silence(), |paused| {
            let heard = paused.heard_samples();
            let value = pipeline
                .feedback_for(heard, paused.onset, paused.end)
                .ok()?;
            let ends_turn_after = (value.as_ref())
                .filter(|f| f.ends_turn())
                .map(|f| f.latency);
            Some(AtPause {
                value,
                ends_turn_after,
            })
        });
        for turned in turns {
            if let Some(VadEvent::Utterance(utterance)) = turned.event.into_speech() {
                let value = match turned.at_pause {
                    Some(value) => Ok(value),
                    None => pipeline.feedback(&utterance),
                };
                report(value, &utterance, args.json, None)?;
            }
        }
        return Ok(());
    }
    // The microphone's clock, read again when a value is ready: how long after the end of
    // the speech (as the samples time it) the value came, device buffering included.
    let t0 = Instant::now();
    let clock: Clock = Arc::new(move || t0.elapsed().as_secs_f64());
    let mut turns = TurnTaker::new(mode.turn_end_silence());
    let microphone =
        Microphone::open(MicConfig::new(mode, clock.clone()).on_device(args.microphone.clone()))?;
    eprintln!(
        "[{:7.2} s] listening on '{}' ({} Hz, {} channel(s)); speak, Ctrl-C to stop",
        clock(),
        microphone.device_name(),
        microphone.device_sample_rate(),
        microphone.device_channels()
    );
    let mut turn_events = Vec::new();
    loop {
        let first = microphone
            .events()
            .recv()
            .context("the capture thread stopped")?;
        // What arrived while the last utterance was transcribed: a pause followed by later
        // speech events is stale, so only the newest is transcribed ahead of its close.
        let arrived = std::iter::once(first).chain(microphone.events().try_iter());
        into_turns(arrived, &mut turns, &mut turn_events)?;
        turn_events.extend(turns.poll(clock()));
        let newest = turn_events.len().checked_sub(1);
        for (i, event) in std::mem::take(&mut turn_events).into_iter().enumerate() {
            match event {
                VadEvent::SpeechStarted { onset, .. } => eprintln!("[{onset:7.2} s] speech..."),
                VadEvent::Paused(paused) if Some(i) == newest => {
                    // A failure here is retried, and reported, at the close. A finished
                    // sentence ends the turn (once its silence has passed), unless speech
                    // heard meanwhile has resumed it.
                    if let Ok(Some(heard)) = pipeline.speculate(&paused)
                        && heard.ends_turn()
                    {
                        let queued = microphone.events().try_iter();
                        into_turns(queued, &mut turns, &mut turn_events)?;
                        if let Some(VadEvent::Utterance(utterance)) =
                            turns.end_turn(&paused, clock())
                        {
                            handle(&mut pipeline, &utterance, args.json, &clock)?;
                        }
                    }
                }
                VadEvent::Utterance(utterance) => {
                    handle(&mut pipeline, &utterance, args.json, &clock)?;
                }
                VadEvent::Paused(_) | VadEvent::Resumed { .. } => {}
            }
        }
    }
}

/// Passes the microphone's speech events through `turns` into `out`; a lost device ends
/// listening.
fn into_turns(
    events: impl Iterator<Item = CaptureEvent>,
    turns: &mut TurnTaker,
    out: &mut Vec<VadEvent>,
) -> anyhow::Result<()> {
    for event in events {
        match event {
            CaptureEvent::Speech(speech) => turns.push(speech, out),
            CaptureEvent::Level(_) => {}
            CaptureEvent::DeviceLost(error) => return Err(error.into()),
        }
    }
    Ok(())
}

/// Transcribes and scores a live utterance (or takes the value found at its pause) and
/// reports it with how long after the speech's end it was ready.
fn handle(
    pipeline: &mut SpeechPipeline,
    utterance: &tamer_audio::Utterance,
    json: bool,
    clock: &Clock,
) -> anyhow::Result<()> {
    report(pipeline.feedback(utterance), utterance, json, Some(clock))
}

/// Prints one utterance's feedback, and with the live `clock` how long after the speech's
/// end it was ready; a runaway decode is reported and skipped.
fn report(
    value: Result<Option<SpokenFeedback>, SpeechError>,
    utterance: &tamer_audio::Utterance,
    json: bool,
    clock: Option<&Clock>,
) -> anyhow::Result<()> {
    match value {
        Ok(Some(feedback)) => {
            let after_end = clock.map(|now| now() - feedback.end);
            print_feedback(&feedback, after_end, json);
        }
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

/// One line per feedback: JSON (`after_end_s` added when live) or text.
fn print_feedback(feedback: &SpokenFeedback, after_end: Option<f64>, json: bool) {
    if json {
        let mut value = serde_json::to_value(feedback).expect("feedback serialises");
        if let Some(after_end) = after_end {
            value["after_end_s"] = after_end.into();
        }
        println!("{value}");
    } else {
        let after_end = after_end.map_or_else(String::new, |s| {
            format!(", ready {:.0} ms after the speech ended", s * 1000.0)
        });
        println!(
            "[{:7.2}-{:7.2} s] {:+.2}  {:?}  ({:.0} ms of transcription{after_end})",
            feedback.onset,
            feedback.end,
            feedback.score,
            feedback.transcript,
            feedback.latency * 1000.0
        );
    }
}
