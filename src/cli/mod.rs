//! Subcommands, one module each.
use clap::{Parser, Subcommand};

mod analyze;
mod env;
mod gui;
mod listen;
mod markers;
mod models;
mod replay;
mod score;
mod simulate;
mod speech;
mod study;
mod train_sentiment;
mod transcribe;

/// Teach a learning agent by talking to it, and run the user study around it.
#[derive(Debug, Parser)]
#[command(name = "tamer-lab", version, about)]
pub struct Cli {
    /// With no command, the study window opens on study_protocols/demo.json.
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fit mixed models to a recorded study (or any CSV) and write the report.
    Analyze(analyze::AnalyzeArgs),
    /// Score typed feedback on [-2, 2] with the sentiment model, as speech would be scored.
    Score(score::Args),
    /// Inspect and drive the environments.
    #[command(subcommand)]
    Env(env::EnvCommand),
    /// Train learners with simulated teachers at full speed, evaluate, and report.
    Simulate(simulate::SimulateArgs),
    /// Install and verify the speech and sentiment models.
    #[command(subcommand)]
    Models(models::ModelsCommand),
    /// Transcribe WAV files with the installed Whisper model.
    Transcribe(transcribe::TranscribeArgs),
    /// Listen on the microphone: each utterance's transcript, score and latency as it happens.
    Listen(listen::ListenArgs),
    /// Speech benchmarks (accuracy and latency).
    #[command(subcommand)]
    Speech(speech::SpeechCommand),
    /// The user study: plan orders, run or resume a session headless, export the data.
    #[command(subcommand)]
    Study(study::StudyCommand),
    /// Open the study window (the default with no command): start screen, participant
    /// flow, training scene; `--bench-frames N` measures frame times.
    Gui(gui::GuiArgs),
    /// Watch a recorded session: the scene as the participant saw it, a timeline to scrub
    /// and play at 1x, 4x or 16x, and the dashboard as of that time (read-only).
    Replay(replay::ReplayArgs),
}

impl Cli {
    /// Whether the command opens the study window (the default with no command).
    pub fn opens_window(&self) -> bool {
        matches!(
            self.command,
            None | Some(Command::Gui(_) | Command::Replay(_))
        )
    }

    /// Threads for candle's matrix products: one, except when training the sentiment head,
    /// whose large batches gain from its `--threads`.
    pub fn matmul_threads(&self) -> usize {
        match &self.command {
            Some(Command::Models(models::ModelsCommand::TrainSentiment(args))) => args.threads,
            _ => 1,
        }
    }
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let Some(command) = cli.command else {
        return gui::run(gui::GuiArgs::default());
    };
    match command {
        Command::Gui(args) => gui::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Analyze(args) => analyze::run(args),
        Command::Score(args) => score::run(args),
        Command::Env(command) => env::run(command),
        Command::Models(command) => models::run(command),
        Command::Simulate(args) => simulate::run(args),
        Command::Transcribe(args) => transcribe::run(args),
        Command::Listen(args) => listen::run(args),
        Command::Speech(command) => speech::run(command),
        Command::Study(command) => study::run(command),
    }
}

/// This binary's version and the commit it was built from, for the session logs.
pub fn build() -> tamer_study::Build {
    let commit = env!("TAMER_LAB_GIT_COMMIT");
    tamer_study::Build {
        version: env!("CARGO_PKG_VERSION").to_owned(),
        git_commit: (!commit.is_empty()).then(|| commit.to_owned()),
    }
}

/// Prints audio devices a line each (id, tab, name), as `listen --list-microphones` and
/// `replay --list-speakers` do; `kind` names them when there are none.
fn print_devices(devices: Vec<tamer_audio::AudioDevice>, kind: &str) -> anyhow::Result<()> {
    if devices.is_empty() {
        anyhow::bail!("the audio system lists no {kind}: connect one");
    }
    for device in devices {
        let default = if device.is_default { " (default)" } else { "" };
        println!("{}\t{}{default}", device.id, device.name);
    }
    Ok(())
}
