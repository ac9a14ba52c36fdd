//! `tamer-lab replay LOG`: a recorded session in the replay viewer, read-only.
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use tamer_gui::recording::Recording;
use tamer_gui::screens::replay::ReplayApp;
use tamer_gui::{ReplayOptions, WindowOptions, run_window};
use tamer_models::ModelsDir;

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The session log (`<data>/<protocol id>/<participant>/session.jsonl`), or the folder
    /// holding it.
    #[arg(required_unless_present = "list_speakers")]
    log: Option<PathBuf>,
    /// Session time to open at, seconds (default: the start).
    #[arg(long, value_name = "SECONDS")]
    at: Option<f64>,
    /// Start playing at once at this speed.
    #[arg(long, value_parser = ["1", "4", "16"])]
    play: Option<String>,
    /// Open with the dashboard hidden (Ctrl+D or the bar's button shows it).
    #[arg(long)]
    no_dashboard: bool,
    /// Close after this many seconds.
    #[arg(long)]
    run_seconds: Option<f64>,
    /// Save a screenshot of the window here when --run-seconds are up.
    #[arg(long, requires = "run_seconds")]
    screenshot: Option<PathBuf>,
    /// Time opening the log without a window (reading it, the first frame's state, and
    /// seeking to its end), print the figures and exit.
    #[arg(long)]
    bench_open: bool,
    /// Window size in points, WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720", value_parser = super::gui::parse_size)]
    size: [f64; 2],
    /// Play the saved utterances on this output device (an id from --list-speakers)
    /// instead of the system's default.
    #[arg(long, value_name = "ID", conflicts_with = "no_sound")]
    speaker: Option<String>,
    /// Do not play the saved utterances.
    #[arg(long)]
    no_sound: bool,
    /// List the output devices (id, then name) and exit.
    #[arg(long)]
    list_speakers: bool,
}

pub fn run(args: ReplayArgs) -> anyhow::Result<()> {
    if args.list_speakers {
        return super::print_devices(tamer_audio::output_devices()?, "output device (speaker)");
    }
    let started = Instant::now();
    let log = args.log.as_ref().expect("clap requires the log");
    let recording = Recording::open(log)?;
    if args.bench_open {
        return bench_open(recording, started);
    }
    let at = args.at.map(|t| recording.time_range().0 + t);
    run_window(WindowOptions {
        protocol_dir: PathBuf::from("."),
        protocol: None,
        data_dir: PathBuf::from("."),
        models: ModelsDir::resolve(None),
        build: super::build(),
        test_recording: None,
        microphone: false,
        microphone_device: None,
        settings: None,
        speech: false,
        auto_start: None,
        auto_advance: false,
        dashboard: !args.no_dashboard,
        screenshot: args.screenshot,
        run_seconds: args.run_seconds,
        bench_frames: None,
        size: args.size,
        replay: Some(ReplayOptions {
            recording,
            at,
            play: args
                .play
                .map(|s| s.parse().expect("clap checked the speed")),
            sound: !args.no_sound,
            speaker: args.speaker,
        }),
        markers: None,
    })?;
    Ok(())
}

/// Prints how long opening took: the log read and parsed, the first frame's state (scene
/// and dashboard figures at the start), and a seek to the end (the whole session folded).
fn bench_open(recording: Recording, started: Instant) -> anyhow::Result<()> {
    let read = started.elapsed().as_secs_f64();
    let (first, last) = recording.time_range();
    let records = recording.records.len();
    let stages = recording.spans.len();
    let path = recording.path.clone();
    let mut app = ReplayApp::headless(recording);
    let opened = started.elapsed().as_secs_f64();
    let before_seek = Instant::now();
    app.seek(last);
    let seek = before_seek.elapsed().as_secs_f64();
    println!(
        "replay open: {} ({records} records, {stages} stages, {:.1} min of session)",
        path.display(),
        (last - first) / 60.0
    );
    println!("  read and parse the log       {read:.3} s");
    println!("  first frame's state          {:.3} s", opened - read);
    println!(
        "  opened                       {opened:.3} s ({} the 2 s target)",
        if opened < 2.0 { "meets" } else { "misses" }
    );
    println!("  seek to the end              {seek:.3} s");
    Ok(())
}
