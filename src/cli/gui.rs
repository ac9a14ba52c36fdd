//! `tamer-lab gui` (and `tamer-lab` with no arguments): the study window.
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use tamer_gui::{MachineSettings, WindowOptions, run_window, window::training_only_protocol};
use tamer_models::ModelsDir;

#[derive(Debug, Args)]
pub struct GuiArgs {
    /// The protocol selected on the start screen; the others in its folder are listed too.
    #[arg(long, default_value = "study_protocols/demo.json")]
    protocol: PathBuf,
    /// Where session logs go (`<data-dir>/<protocol id>/<participant>/session.jsonl`).
    #[arg(long, default_value = "study_data")]
    data_dir: PathBuf,
    /// The models folder (default: TAMER_LAB_MODELS_DIR, then the user cache).
    #[arg(long)]
    models_dir: Option<PathBuf>,
    /// A WAV clip the device check can play into the speech path (no microphone needed).
    #[arg(long, default_value = "assets/audio/good_job.wav")]
    test_recording: PathBuf,
    /// Do not open the microphone (keyboard feedback only).
    #[arg(long)]
    no_microphone: bool,
    /// Capture from this input device (an id from `tamer-lab listen --list-microphones`)
    /// instead of the one last picked on the start screen.
    #[arg(long, value_name = "ID", conflicts_with = "no_microphone")]
    microphone: Option<String>,
    /// Do not load the speech models.
    #[arg(long)]
    no_speech: bool,
    /// Start this participant's session at once, without the start screen.
    #[arg(long)]
    participant: Option<String>,
    /// With --participant: resume that participant's interrupted session (after a crash)
    /// instead of starting a new one, as the start screen's "Resume session" does.
    #[arg(long, requires = "participant")]
    resume: bool,
    /// Press consent and continue automatically (demos and screenshots, never a study).
    #[arg(long)]
    auto_advance: bool,
    /// Use a copy of the protocol without questionnaires and practice, so --auto-advance
    /// reaches training at once (demos and screenshots, never a study).
    #[arg(long)]
    training_only: bool,
    /// Close after this many seconds.
    #[arg(long)]
    run_seconds: Option<f64>,
    /// Save a screenshot of the window here when --run-seconds are up.
    #[arg(long, requires = "run_seconds")]
    screenshot: Option<PathBuf>,
    /// Draw N frames of the training screen (the reach arm unless --protocol names another
    /// domain's file) as fast as possible and print the frame-time table.
    #[arg(long, value_name = "N")]
    bench_frames: Option<usize>,
    /// Open the experimenter's dashboard at start (Ctrl+D or the bar's button toggles it);
    /// with --bench-frames, measures the frames with it open.
    #[arg(long)]
    dashboard: bool,
    /// Window size in points, WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x720", value_parser = parse_size)]
    size: [f64; 2],
    #[command(flatten)]
    markers: super::markers::MarkerArgs,
}

pub(crate) fn parse_size(s: &str) -> Result<[f64; 2], String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("'{s}' is not WIDTHxHEIGHT, e.g. 1280x720"))?;
    let parse = |v: &str| {
        v.parse::<f64>()
            .ok()
            .filter(|v| *v >= 200.0)
            .ok_or_else(|| format!("'{v}' in '{s}' is not a size of at least 200"))
    };
    Ok([parse(w)?, parse(h)?])
}

impl Default for GuiArgs {
    /// What `tamer-lab` with no arguments opens: the start screen on the demo protocol.
    fn default() -> Self {
        Self {
            protocol: PathBuf::from("study_protocols/demo.json"),
            data_dir: PathBuf::from("study_data"),
            models_dir: None,
            test_recording: PathBuf::from("assets/audio/good_job.wav"),
            no_microphone: false,
            microphone: None,
            no_speech: false,
            participant: None,
            resume: false,
            auto_advance: false,
            training_only: false,
            run_seconds: None,
            screenshot: None,
            bench_frames: None,
            dashboard: false,
            size: [1280.0, 720.0],
            markers: Default::default(),
        }
    }
}

pub fn run(args: GuiArgs) -> anyhow::Result<()> {
    let mut protocol = args.protocol.clone();
    let mut data_dir = args.data_dir.clone();
    let mut participant = args.participant.clone();
    let mut auto_advance = args.auto_advance;
    let scratch = tempfile::tempdir().context("creating a scratch folder")?;
    if args.bench_frames.is_some() {
        // The benchmark draws the arm's training screen: the reach protocol unless told
        // otherwise, without questionnaires, into a scratch data folder.
        if args.protocol == GuiArgs::default().protocol {
            protocol = PathBuf::from("study_protocols/reach.json");
        }
        data_dir = scratch.path().join("data");
        participant = Some(participant.unwrap_or_else(|| "P01".into()));
        auto_advance = true;
    }
    if args.training_only || args.bench_frames.is_some() {
        protocol = training_only_protocol(&protocol, scratch.path())?;
    }
    let protocol_dir = protocol
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .map_or_else(|| PathBuf::from("."), PathBuf::from);
    if !protocol.is_file() {
        anyhow::bail!(
            "no protocol file {}: run from the repository root or pass --protocol",
            protocol.display()
        );
    }
    // The benchmark neither opens a microphone nor touches the machine's settings.
    let settings = args
        .bench_frames
        .is_none()
        .then(MachineSettings::default_path);
    let markers = args.markers.open()?;
    let report = run_window(WindowOptions {
        protocol_dir,
        protocol: Some(protocol),
        data_dir,
        models: ModelsDir::resolve(args.models_dir),
        build: super::build(),
        test_recording: args.test_recording.is_file().then_some(args.test_recording),
        microphone: !args.no_microphone && args.bench_frames.is_none(),
        microphone_device: args.microphone.clone(),
        settings,
        speech: !args.no_speech && args.bench_frames.is_none(),
        auto_start: participant.map(|p| (p, args.resume)),
        auto_advance,
        dashboard: args.dashboard,
        screenshot: args.screenshot,
        run_seconds: args.run_seconds,
        bench_frames: args.bench_frames,
        size: args.size,
        replay: None,
        markers,
    })?;
    if let Some(report) = report {
        println!("{report}");
    }
    Ok(())
}
