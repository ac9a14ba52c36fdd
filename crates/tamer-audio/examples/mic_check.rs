//! Check a microphone (or a WAV file) without any model installed: prints the input level and
//! every utterance the detector finds.
//!
//! `cargo run -p tamer-audio --example mic_check [SECONDS]` listens live (default 10 s);
//! `cargo run -p tamer-audio --example mic_check FILE.wav` replays a file in virtual time.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use tamer_audio::{CaptureEvent, MicConfig, Microphone, SegmentMode, VadEvent, replay_wav};

/// Prints an event; `nl` ends the meter line first (live mode).
fn show(event: &CaptureEvent, nl: &str) {
    match event {
        CaptureEvent::Level(l) => {
            let bar = "#".repeat((l.meter_fraction() * 40.0).round() as usize);
            eprint!("\r{:7.2} s {:>6.1} dBFS |{bar:<40}|", l.time, l.rms_dbfs());
        }
        CaptureEvent::Speech(VadEvent::SpeechStarted { onset, detected_at }) => {
            eprintln!("{nl}speech from {onset:.2} s (known at {detected_at:.2} s)");
        }
        CaptureEvent::Speech(VadEvent::Paused(u)) => {
            eprintln!("{nl}pause at {:.2} s", u.emitted_at);
        }
        CaptureEvent::Speech(VadEvent::Resumed { onset, .. }) => {
            eprintln!("{nl}speech again from {onset:.2} s");
        }
        CaptureEvent::Speech(VadEvent::Utterance(u)) => {
            eprintln!(
                "{nl}utterance {:.2}-{:.2} s: {} samples, closed at {:.2} s",
                u.onset,
                u.end,
                u.samples.len(),
                u.emitted_at
            );
        }
        CaptureEvent::DeviceLost(e) => eprintln!("{nl}{e}"),
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), tamer_audio::AudioError> {
    let arg = std::env::args().nth(1);
    if let Some(path) = arg.as_deref().filter(|a| a.parse::<f64>().is_err()) {
        for event in replay_wav(path, 0.0, &SegmentMode::default())? {
            if !matches!(event, CaptureEvent::Level(_)) {
                show(&event, "");
            }
        }
        return Ok(());
    }
    let seconds: f64 = arg.and_then(|a| a.parse().ok()).unwrap_or(10.0);
    let mic = Microphone::open(MicConfig::default())?;
    eprintln!(
        "listening on '{}' ({} Hz, {} channel(s)) for {seconds} s",
        mic.device_name(),
        mic.device_sample_rate(),
        mic.device_channels()
    );
    let stop = Instant::now() + Duration::from_secs_f64(seconds);
    while let Ok(event) = mic.events().recv_deadline(stop) {
        show(&event, "\n");
        if matches!(event, CaptureEvent::DeviceLost(_)) {
            break;
        }
    }
    eprintln!();
    Ok(())
}
