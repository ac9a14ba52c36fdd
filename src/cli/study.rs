//! `tamer-lab study`: plan the condition orders, run or resume a session headless from a
//! script, export the logs as tidy CSV tables, and delete a participant's data.
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use tamer_models::ModelsDir;
use tamer_speech::{SpeechPipeline, TranscriberConfig};
use tamer_study::export::Recordings;
use tamer_study::headless::TeacherScorer;
use tamer_study::pilot::{PilotPerson, pilot_script};
use tamer_study::{
    Durability, Event, ParticipantData, Protocol, Provenance, Script, Session, VirtualClock,
    read_log, run_script,
};

#[derive(Debug, Subcommand)]
pub enum StudyCommand {
    /// Print which participant gets which condition order.
    Plan(PlanArgs),
    /// Run one participant's session (headless, from a script, on a virtual clock).
    Run(RunArgs),
    /// Continue an interrupted session after its last completed phase.
    Resume(RunArgs),
    /// Run the whole study with simulated participants (expert and novice teachers, random
    /// form answers), to try the protocol, the export and the analysis before recruiting.
    Pilot(PilotArgs),
    /// Write tidy CSV tables (participants, sessions, conditions, episodes, evaluations,
    /// feedback, questionnaire items and scores, outcomes) from every session log, with the
    /// recordings of spoken feedback unless --without-recordings.
    Export(ExportArgs),
    /// Delete every file of one participant (a withdrawal): their whole folder under the
    /// data directory, i.e. the session log, its lock, torn-line copies and the audio
    /// recordings. Refuses a session that is running; asks first unless --yes.
    DeleteParticipant(DeleteArgs),
}

#[derive(Debug, Args)]
pub struct PlanArgs {
    /// The protocol file, e.g. study_protocols/mountain_car.json.
    #[arg(long)]
    protocol: PathBuf,
    /// How many participants to plan for (numbered P01, P02, ...).
    #[arg(long, default_value_t = 12)]
    participants: u32,
    /// Print one JSON object per participant instead of a table.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    /// The protocol file, e.g. study_protocols/mountain_car.json.
    #[arg(long)]
    protocol: PathBuf,
    /// The participant id: letters, digits, '-' or '_' ending in a number, e.g. P07.
    #[arg(long)]
    participant: String,
    /// Where session logs go: <DIR>/<protocol id>/<participant>/session.jsonl, with each
    /// utterance's audio in audio/ beside it unless the protocol's save_utterance_audio is
    /// false (the same flag as `gui`, `study export` and `analyze`).
    #[arg(
        long,
        visible_alias = "data",
        value_name = "DIR",
        default_value = "study_data"
    )]
    data_dir: PathBuf,
    /// Run without a window, driven by --script on a virtual clock.
    #[arg(long)]
    headless: bool,
    /// The headless script (schema in crates/tamer-study/src/headless.rs), e.g.
    /// study_protocols/scripts/demo_headless.json.
    #[arg(long)]
    script: Option<PathBuf>,
    /// Models directory (default: $TAMER_LAB_MODELS_DIR, else the user cache dir).
    #[arg(long)]
    models_dir: Option<PathBuf>,
    /// Force the log to disk after every event, as sessions with people do. By default a
    /// headless run forces it at most every 100 ms and at every stage end (each event is
    /// still written at once, so a killed process loses nothing); see tamer_study::Durability.
    #[arg(long)]
    fsync_every_event: bool,
    /// `study resume` only: continue although the protocol file's text differs from the
    /// one the session started on (the log records the change and the new text).
    #[arg(long)]
    accept_protocol_change: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    markers: super::markers::MarkerArgs,
}

#[derive(Debug, Args)]
pub struct PilotArgs {
    /// The protocol file, e.g. study_protocols/paper/mountain_car.json.
    #[arg(long)]
    protocol: PathBuf,
    /// How many participants (P01, P02, ...; odd numbers teach as the expert, even as the
    /// novice).
    #[arg(long, default_value_t = 12)]
    participants: u32,
    /// Where the session logs go, as for `study run`.
    #[arg(
        long,
        visible_alias = "data",
        value_name = "DIR",
        default_value = "pilot_data"
    )]
    data_dir: PathBuf,
    /// What scores the simulated speakers' phrases: the installed sentiment model (as the
    /// study does) or the phrase bank's own rating (needs no models).
    #[arg(long, value_enum, default_value = "model")]
    scorer: PilotScorer,
    /// Models directory (default: $TAMER_LAB_MODELS_DIR, else the user cache dir).
    #[arg(long)]
    models_dir: Option<PathBuf>,
}

/// `--scorer` of `study pilot`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum PilotScorer {
    /// The installed sentiment model.
    Model,
    /// The phrase bank's rating.
    Bank,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The data directory the sessions wrote to (the --data-dir of `study run`).
    #[arg(
        long = "data-dir",
        value_name = "DIR",
        required_unless_present = "data_dir"
    )]
    data_dir_flag: Option<PathBuf>,
    /// The same, given without the flag.
    #[arg(value_name = "DATA_DIR", conflicts_with = "data_dir_flag")]
    data_dir: Option<PathBuf>,
    /// Where the CSV files go (created if needed). Each spoken feedback row's recording is
    /// copied to OUT/audio/<protocol>/<participant>/ and named in feedback.csv's `audio`
    /// column, so the folder stands alone.
    #[arg(long)]
    out: PathBuf,
    /// Leave the participants' recordings out (a voice is personal data): no WAV is
    /// copied and feedback.csv's `audio` column is empty, for sharing the tables.
    #[arg(long)]
    without_recordings: bool,
}

#[derive(Debug, Args)]
pub struct DeleteArgs {
    /// The data directory the sessions wrote to (the --data-dir of `study run`).
    #[arg(long, visible_alias = "data", value_name = "DIR")]
    data_dir: PathBuf,
    /// The protocol file, or its id (the folder under the data directory).
    #[arg(long)]
    protocol: String,
    /// The participant id, e.g. P07.
    #[arg(long)]
    participant: String,
    /// Delete without asking to confirm.
    #[arg(long)]
    yes: bool,
}

pub fn run(command: StudyCommand) -> anyhow::Result<()> {
    match command {
        StudyCommand::Plan(args) => plan(args),
        StudyCommand::Run(args) => session(args, false),
        StudyCommand::Resume(args) => session(args, true),
        StudyCommand::Pilot(args) => pilot(args),
        StudyCommand::Export(args) => export(args),
        StudyCommand::DeleteParticipant(args) => delete_participant(args),
    }
}

fn plan(args: PlanArgs) -> anyhow::Result<()> {
    let protocol = Protocol::load(&args.protocol)?;
    let rows = protocol.plan(args.participants);
    if args.json {
        for row in &rows {
            println!(
                "{}",
                serde_json::to_string(row).context("serialising the plan")?
            );
        }
        return Ok(());
    }
    println!(
        "{} ({}), domain {}, order policy {}",
        protocol.id,
        args.protocol.display(),
        protocol.domain.kind(),
        serde_json::to_value(&protocol.order)?["policy"]
            .as_str()
            .unwrap_or("?")
    );
    let width = rows.iter().map(|r| r.participant.len()).max().unwrap_or(3);
    for row in &rows {
        let order: Vec<&str> = row.order.iter().map(|c| c.id()).collect();
        println!("{:width$}  {}", row.participant, order.join(" -> "));
    }
    Ok(())
}

/// Runs (or resumes) a headless session and prints what it did.
fn session(args: RunArgs, resume: bool) -> anyhow::Result<()> {
    let Some(script_path) = args.script.as_ref().filter(|_| args.headless) else {
        bail!(
            "only headless sessions run from the command line: pass --headless --script S.json \
             (e.g. study_protocols/scripts/demo_headless.json); sessions with a window run in \
             the GUI"
        );
    };
    let wall = Instant::now();
    let protocol = Protocol::load(&args.protocol)?;
    let script = Script::load(script_path, &protocol)?;
    let mut speech = speech_for(&script, args.models_dir.clone())?;
    let provenance = headless_provenance(&protocol, &script, args.models_dir.clone());
    let markers = args.markers.open()?;
    let mut clock = VirtualClock::default();
    let mut session = if resume {
        Session::resume_recorded(
            protocol,
            &args.data_dir,
            &args.participant,
            &clock,
            args.accept_protocol_change,
            provenance,
            markers,
        )?
    } else {
        if args.accept_protocol_change {
            anyhow::bail!("--accept-protocol-change applies to `study resume`, not `study run`");
        }
        Session::start_recorded(
            protocol,
            &args.data_dir,
            &args.participant,
            &clock,
            provenance,
            markers,
        )?
    };
    if !args.fsync_every_event {
        session.set_durability(Durability::Grouped {
            max_wait: std::time::Duration::from_millis(100),
        });
    }
    let summary = drive(&mut session, &mut clock, &script, speech.as_mut(), "")?;
    report(
        session.log_path(),
        &summary,
        wall.elapsed().as_secs_f64(),
        args.json,
    )
}

/// What a headless session runs with: this build, the installed models, and the script's
/// recordings as its audio input when it plays any.
fn headless_provenance(
    protocol: &Protocol,
    script: &Script,
    models_dir: Option<PathBuf>,
) -> Provenance {
    let models = ModelsDir::resolve(models_dir);
    let audio = script
        .needs_speech()
        .then(tamer_study::AudioSource::headless_script);
    Provenance::collect(super::build(), protocol, Some(&models), audio)
}

/// The speech pipeline a script needs (recorded speech, or phrases scored by the model).
fn speech_for(
    script: &Script,
    models_dir: Option<PathBuf>,
) -> anyhow::Result<Option<SpeechPipeline>> {
    if !script.needs_speech() {
        return Ok(None);
    }
    let models = ModelsDir::resolve(models_dir);
    let pipeline = SpeechPipeline::installed(&models, TranscriberConfig::default())
        .with_context(|| {
            format!(
                "{} plays recorded speech or scores a teacher's phrases, which needs the speech models in {}",
                script.source.display(),
                models.root().display()
            )
        })?;
    Ok(Some(pipeline))
}

/// Runs a script's session to its end with a progress bar (`label` before the stage name).
fn drive(
    session: &mut Session,
    clock: &mut VirtualClock,
    script: &Script,
    speech: Option<&mut SpeechPipeline>,
    label: &str,
) -> anyhow::Result<tamer_study::RunSummary> {
    let needs_teacher = script.blocks.values().any(|b| b.teacher.is_some());
    let oracle = needs_teacher.then(|| tamer_teacher::oracle_for(session.protocol().domain.kind()));
    let log = session.log_path().to_owned();
    let bar = ProgressBar::new(session.stages().len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed:>4} [{bar:30}] {pos}/{len} {msg}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let summary = run_script(
        session,
        clock,
        script,
        speech,
        oracle,
        &mut |index, _, name| {
            bar.set_position(index as u64);
            bar.set_message(format!("{label}{name}"));
        },
    )
    .with_context(|| format!("the session log so far is intact at {}", log.display()))?;
    bar.finish_and_clear();
    Ok(summary)
}

/// Runs every pilot participant's session, then says how to export and analyse them.
fn pilot(args: PilotArgs) -> anyhow::Result<()> {
    let protocol = Protocol::load(&args.protocol)?;
    let scorer = match args.scorer {
        PilotScorer::Model => TeacherScorer::Model,
        PilotScorer::Bank => TeacherScorer::Bank,
    };
    let mut speech = None;
    for number in 1..=args.participants {
        let participant = tamer_study::participant_id(number);
        let script = pilot_script(&protocol, number, scorer)?;
        if speech.is_none() {
            speech = speech_for(&script, args.models_dir.clone())?;
        }
        let mut clock = VirtualClock::default();
        let provenance = headless_provenance(&protocol, &script, args.models_dir.clone());
        let mut session = Session::start_recorded(
            protocol.clone(),
            &args.data_dir,
            &participant,
            &clock,
            provenance,
            None,
        )?;
        session.set_durability(Durability::Grouped {
            max_wait: std::time::Duration::from_millis(100),
        });
        let person = PilotPerson::of(protocol.seed, number);
        let label = format!("{participant} ({person}) ");
        let summary = drive(&mut session, &mut clock, &script, speech.as_mut(), &label)?;
        let scored = read_log(session.log_path())?
            .records
            .iter()
            .filter(|r| matches!(r.event, Event::UtteranceScored { .. }))
            .count();
        println!(
            "{participant} ({person}): {} key presses, {scored} utterances scored, log {}",
            summary.keys,
            session.log_path().display()
        );
    }
    println!(
        "next: tamer-lab analyze --data-dir {} --out REPORT (or tamer-lab study export --data-dir {} --out EXPORT for the tables alone)",
        args.data_dir.display(),
        args.data_dir.display()
    );
    Ok(())
}

/// Prints the outcome, each condition's agent score and the speech heard.
fn report(
    log: &Path,
    summary: &tamer_study::RunSummary,
    wall_s: f64,
    json: bool,
) -> anyhow::Result<()> {
    let contents = read_log(log)?;
    let silent = contents.spoken_conditions_without_speech();
    let discarded = contents.discarded_utterances();
    let records = contents.records;
    let evaluations: Vec<(String, f64)> = records
        .iter()
        .filter_map(|r| match &r.event {
            Event::Evaluation {
                condition,
                mean_return,
                ..
            } => Some((condition.id().to_owned(), *mean_return)),
            _ => None,
        })
        .collect();
    let outcome = records
        .iter()
        .rev()
        .find_map(|r| match r.event {
            Event::SessionFinished => Some("finished"),
            Event::SessionAborted => Some("aborted"),
            Event::ConsentDeclined => Some("consent declined"),
            _ => None,
        })
        .unwrap_or("incomplete");
    if json {
        let value = serde_json::json!({
            "log": log,
            "outcome": outcome,
            "events": records.len(),
            "virtual_seconds": summary.seconds,
            "wall_seconds": wall_s,
            "keys": summary.keys,
            "utterances": summary.utterances,
            "discarded_utterances": summary.discarded,
            "transcribed_utterances": summary.transcribed,
            "evaluations": evaluations,
        });
        println!("{value}");
    } else {
        print_summary(log, summary, wall_s, outcome, &records, &evaluations);
    }
    refuse_silent_conditions(log, &silent, discarded)?;
    refuse_unfinished(log, outcome)
}

/// The summary as text.
fn print_summary(
    log: &Path,
    summary: &tamer_study::RunSummary,
    wall_s: f64,
    outcome: &str,
    records: &[tamer_study::Record],
    evaluations: &[(String, f64)],
) {
    println!(
        "{outcome}: {} events in {} ({:.0} s of session time in {wall_s:.1} s)",
        records.len(),
        log.display(),
        summary.seconds
    );
    for (condition, mean) in evaluations {
        println!("  {condition:<18} agent score (mean greedy return) {mean:8.2}");
    }
    println!(
        "  {} key presses, {} utterances scored ({} transcribed, the rest repeats), {} without words",
        summary.keys,
        summary.utterances.len(),
        summary.transcribed,
        summary.discarded
    );
    for (text, score) in &summary.utterances {
        println!("    {score:+.2}  {text:?}");
    }
}

/// A session the experimenter aborted, or that stopped before its end, is not a success:
/// the exit status says so, for the scripts that run many sessions.
fn refuse_unfinished(log: &Path, outcome: &str) -> anyhow::Result<()> {
    match outcome {
        "aborted" => bail!(
            "the session was aborted; what it recorded is in {} (`study resume` cannot \
             continue an aborted session: start the participant again or leave them out)",
            log.display()
        ),
        "incomplete" => bail!(
            "the session stopped before its end; continue it with `tamer-lab study resume` \
             (its log is intact at {})",
            log.display()
        ),
        _ => Ok(()),
    }
}

/// A session whose spoken condition scored no utterance while utterances were heard (and
/// discarded) is not a clean finish: the speech path failed on every one. One where nothing
/// was heard at all gets a warning (a participant may stay silent, a short test block may
/// end before a simulated speaker speaks).
fn refuse_silent_conditions(
    log: &Path,
    silent: &[tamer_learner::Condition],
    discarded: usize,
) -> anyhow::Result<()> {
    if silent.is_empty() {
        return Ok(());
    }
    let names: Vec<&str> = silent.iter().map(|c| c.id()).collect();
    if discarded == 0 {
        eprintln!(
            "warning: the spoken condition(s) {} heard no speech at all: was the microphone on?",
            names.join(", ")
        );
        return Ok(());
    }
    bail!(
        "the session ran to its end, but the spoken condition(s) {} scored no utterance \
         ({discarded} heard in the session were discarded): check the speech with \
         `tamer-lab models status` and `tamer-lab listen`; the log is intact at {}",
        names.join(", "),
        log.display()
    )
}

fn export(args: ExportArgs) -> anyhow::Result<()> {
    let data_dir = args
        .data_dir_flag
        .or(args.data_dir)
        .expect("clap requires one of the two");
    let recordings = match args.without_recordings {
        true => Recordings::Exclude,
        false => Recordings::Include,
    };
    export_logs(&data_dir, &args.out, recordings)
}

/// Writes the tidy tables of every session log under `data_dir` to `out` and says what
/// it wrote (`study export`, and `analyze --data-dir` before its report).
pub fn export_logs(data_dir: &Path, out: &Path, recordings: Recordings) -> anyhow::Result<()> {
    if tamer_study::export::find_logs(data_dir)?.is_empty() {
        bail!(
            "no session logs under {} (expected <data-dir>/<protocol>/<participant>/session.jsonl)",
            data_dir.display()
        );
    }
    let summary = tamer_study::export::export(data_dir, out, recordings)?;
    for (log, reason) in &summary.skipped {
        eprintln!("warning: left out {}: {reason}", log.display());
    }
    for wav in &summary.missing_recordings {
        eprintln!(
            "warning: {} is named by its log but missing; its rows' audio cell is empty",
            wav.display()
        );
    }
    println!(
        "{} session(s) from {}",
        summary.sessions,
        data_dir.display()
    );
    for (path, rows) in &summary.tables {
        println!("  {:>7} rows  {}", rows, path.display());
    }
    match recordings {
        Recordings::Include => println!(
            "  {:>7} recordings in {}",
            summary.recordings,
            out.join(tamer_study::recordings::AUDIO_DIR).display()
        ),
        Recordings::Exclude => println!("  recordings left out"),
    }
    println!(
        "  session logs in {} (tamer-lab replay opens them)",
        out.join(tamer_study::export::SESSIONS_DIR).display()
    );
    Ok(())
}

/// Deletes one participant's folder after listing it, and asking unless `--yes`.
fn delete_participant(args: DeleteArgs) -> anyhow::Result<()> {
    let protocol_id = match Path::new(&args.protocol).is_file() {
        true => Protocol::load(&args.protocol)?.id,
        false => args.protocol.clone(),
    };
    let data = ParticipantData::open(&args.data_dir, &protocol_id, &args.participant)?;
    let who = &args.participant;
    println!(
        "participant {who} of protocol {protocol_id}: {} file(s) in {}",
        data.files().len(),
        data.folder().display()
    );
    for file in data.files() {
        println!("  {}", file.display());
    }
    if !args.yes {
        use std::io::Write;
        print!("Delete them for good? Type the participant id ({who}) to confirm: ");
        std::io::stdout().flush()?;
        let mut answer = String::new();
        std::io::stdin().read_line(&mut answer)?;
        if answer.trim() != who {
            bail!("nothing deleted (the answer was not '{who}')");
        }
    }
    let removed = data.delete()?;
    println!(
        "deleted {} file(s) of {who} and the folder; exports written before still hold \
         their rows: export again",
        removed.len()
    );
    Ok(())
}
