//! `tamer-lab simulate`: train learners with simulated teachers at full speed on a
//! virtual clock, evaluate them greedily, and report (text or `--json`), with a CSV
//! learning curve and a PNG plot of return against feedback events. Each seed is a study
//! block with a simulated person in the chair (`tamer-training`): the same loop, seeds,
//! key presses and speech timing as `tamer-lab study run` with a scripted teacher.
//! Seeds run in parallel (`--jobs`), or in shards on several machines (`--shard`, then
//! `simulate merge`).

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use tamer_env::{Domain, EnvKind};
use tamer_learner::config::DecayCounts;
use tamer_learner::{Condition, LearnerConfig};
use tamer_teacher::{BankRatingScorer, Oracle, PersonModel, PhraseBank, SentimentScorer};
use tamer_training::simulation::{
    SeamFactory, SeedResult, SimulationConfig, channel_condition, run_seed, teaching_step_seconds,
};
use tamer_training::{Budget, ModelledSpeech, SpeechSeam, SpeechTiming};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SimulateArgs {
    #[command(subcommand)]
    command: Option<SimulateCommand>,
    /// Environment: mountain-car (the default) or reach.
    #[arg(long, conflicts_with = "protocol")]
    env: Option<EnvKind>,
    /// A study protocol to take the environment, pace, keys, pauses, practice, training
    /// budget, seed and the condition's learner from, so that a simulated condition is
    /// exactly that protocol's (seed S is its participant S).
    #[arg(long, conflicts_with_all = ["env", "step_seconds", "key_pause_seconds"])]
    protocol: Option<PathBuf>,
    /// Study condition, which picks the learner preset and whether the agent halts for
    /// feedback: deep-tamer, deep-tamer-pauses (halts after each key press), nlp,
    /// nlp-pauses (halts while the teacher speaks), nlp-advice (the spoken teacher also
    /// advises actions, "go left", and the learner takes the advice).
    #[arg(long, default_value = "nlp")]
    condition: Condition,
    /// Simulated teacher: the preset expert or novice, or a JSON file of person knobs.
    #[arg(long, default_value = "expert")]
    teacher: String,
    /// How the teacher gives feedback: keys, speech, or auto (speech in the nlp conditions).
    #[arg(long, default_value = "auto")]
    modality: String,
    /// Practice episodes before training when the learner's credit is fitted to the
    /// teacher (`credit.fit_to_teacher`, on in the presets): the teacher's reaction delay
    /// is measured in them, on a throw-away learner: the protocol's practice learner, or
    /// without a protocol the deep-tamer practice preset (10: the paper's practice).
    #[arg(long, default_value_t = 10)]
    practice_episodes: u32,
    /// Training episodes per seed (0 evaluates the untrained learner; default 20, or the
    /// protocol's training budget).
    #[arg(long)]
    train_episodes: Option<u32>,
    /// Greedy evaluation episodes per seed (100: Gym's "solved" test).
    #[arg(long, default_value_t = 100)]
    eval_episodes: u32,
    /// Greedy episodes after each training episode for the learning curve.
    #[arg(long, default_value_t = 10)]
    curve_episodes: u32,
    /// Number of seeds (independent learners and teachers).
    #[arg(long, default_value_t = 10)]
    seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// Seconds the agent halts after a key press in the pause conditions (default 2, the
    /// shipped protocols' `pauses.key_pause_seconds`).
    #[arg(long)]
    key_pause_seconds: Option<f64>,
    /// Virtual seconds per environment step (default: the pace the shipped protocol
    /// shows the environment at, 0.1 for MountainCar and 0.25 for the arm).
    #[arg(long)]
    step_seconds: Option<f64>,
    /// A JSON file with a learner section to use instead of the condition's preset.
    #[arg(long)]
    learner: Option<PathBuf>,
    /// Run the ablation grid {baseline, +artificial states, +target network, both} x
    /// {expert, novice} instead of one condition's preset; a pause `--condition` makes the
    /// agent halt for feedback in every variant. It picks its own learners and teachers,
    /// so it refuses --learner, --teacher and --print-learner.
    #[arg(long, conflicts_with_all = ["learner", "print_learner", "teacher"])]
    ablation: bool,
    /// Print the learner section this run would train (the condition's preset for --env,
    /// or --learner's) as JSON and exit: the whole section, to edit for --learner or a
    /// protocol's `learner`.
    #[arg(long)]
    print_learner: bool,
    /// What scores the spoken teacher's phrases: the installed sentiment model (as the
    /// study does), or the phrase bank's own rating (a listener that understands
    /// perfectly; needs no models).
    #[arg(long, value_enum, default_value = "model")]
    scorer: Scorer,
    /// How the spoken teacher's phrases reach the learner: `modelled` (the text scored by
    /// --scorer, heard on the voice detector's timing plus --scoring-seconds) or
    /// `recorded` (each phrase's recording in --clips through the voice detector, Whisper
    /// and the sentiment model, as the study hears a participant; slow, for a few seeds).
    #[arg(long, value_enum, default_value = "modelled")]
    speech: SpeechPath,
    /// The folder of the phrase bank's recordings (default: the bank's own,
    /// assets/audio/phrases, which `scripts/make-phrase-clips.sh` makes).
    #[arg(long)]
    clips: Option<PathBuf>,
    /// Seconds Whisper and the sentiment model take to score an utterance, begun at the
    /// pause the voice detector reports (the headless study scripts' `scoring_seconds`).
    #[arg(long, default_value_t = 0.2)]
    scoring_seconds: f64,
    /// Score every phrase at the voice detector's close (its hangover after the end), as
    /// before a finished sentence ended its turn at the pause.
    #[arg(long)]
    wait_for_hangover: bool,
    /// Seconds per spoken word: how long the simulated speaker's phrases last.
    #[arg(long, default_value_t = 0.35)]
    seconds_per_word: f64,
    /// Quiet seconds the simulated speaker leaves after a phrase before the next.
    #[arg(long, default_value_t = 0.0)]
    min_gap_seconds: f64,
    /// Where the models are (default: TAMER_LAB_MODELS, else ./models).
    #[arg(long)]
    models_dir: Option<PathBuf>,
    /// Seeds run at once (default: one per core). Results do not depend on it.
    #[arg(long)]
    jobs: Option<usize>,
    /// Run only shard I of N (0 <= I < N): the seeds s with (s - first seed) mod N = I,
    /// each written to --out as seed-S.json; `simulate merge` reports them together.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Directory for learning_curve.csv, learning_curve.png and one seed-S.json per seed.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum SimulateCommand {
    /// Report a sharded run from its seed files, exactly as the unsharded run reports.
    Merge(MergeArgs),
}

#[derive(Debug, Args)]
struct MergeArgs {
    /// Folders holding the shards' seed-S.json files.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Directory for learning_curve.csv and learning_curve.png.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// One learner variant x teacher over all seeds.
#[derive(Serialize)]
struct GroupResult {
    variant: String,
    teacher: String,
    /// Seeds solved (MountainCar: mean >= -110 over the evaluation; arm: >= 90% success).
    solved: usize,
    seeds: usize,
    /// Mean over seeds of each seed's evaluation mean return.
    eval_mean_return: f64,
    /// Standard deviation of the seeds' evaluation mean returns.
    eval_std_return: f64,
    /// Mean over seeds of the feedback events given.
    feedback_events: f64,
    /// Mean success rate (the arm only).
    success_rate: Option<f64>,
    /// Verdicts needed for the first solve: the median over the seeds whose learning curve
    /// met the solved line, of the feedback events received by then (None without a
    /// curve, or when no seed's curve met it).
    median_events_to_first_solve: Option<f64>,
    /// Seeds whose learning curve met the solved line.
    solved_on_curve: usize,
    per_seed: Vec<SeedSummary>,
    #[serde(skip)]
    curves: Vec<SeedResult>,
}

#[derive(Serialize)]
struct SeedSummary {
    seed: u64,
    solved: bool,
    /// The teacher's reaction delay measured in practice, seconds (None: not fitted).
    fitted_delay: Option<f64>,
    /// The credit window training used, seconds before the feedback (None: a steps window).
    credit_window: Option<[f64; 2]>,
    feedback_events: u64,
    training_steps: u64,
    /// Virtual seconds of training, halts included.
    training_seconds: f64,
    eval_mean_return: f64,
    eval_std_return: f64,
    agent_score: f64,
    success_rate: Option<f64>,
    /// Feedback events received when the learning curve first met the solved line.
    events_to_first_solve: Option<u64>,
}

/// The ablation's learner variants: the paper's two additions, alone and together, and
/// the mechanisms added since, each one change from a row above it; the advice row acts
/// only when the teacher speaks.
/// In Eq. 3-4 the target network acts only through the labels of artificial states, so
/// "+target network" without them trains exactly as the baseline (same seeds, same
/// numbers); the row is kept to show that.
/// Each starts from `env`'s presets ([`LearnerConfig::for_env`]).
fn ablation_variants(env: EnvKind) -> Vec<(&'static str, LearnerConfig)> {
    let base = LearnerConfig::deep_tamer().for_env(env);
    let nlp = LearnerConfig::nlp().for_env(env);
    let mut artificial = base.clone();
    artificial.noise = nlp.noise.clone();
    let mut target = base.clone();
    target.target = nlp.target.clone();
    let mut floored = artificial.clone();
    floored.noise.min_std_fraction = 0.05;
    let mut by_events = nlp.clone();
    by_events.target.decay_counts = DecayCounts::FeedbackEvents;
    let mut decaying = nlp.clone();
    decaying.network.learning_rate_decay_events = 150.0;
    let mut trusting = nlp.clone();
    trusting.noise.trust_verdicts = 20.0;
    let mut advice = nlp.clone();
    advice.advice.enabled = true;
    // Order 3 is 15 features over the car's two inputs and 63 over the arm's three.
    let mut fourier = base.clone();
    fourier.network.fourier_order = 3;
    // Contrast is on in MountainCar's presets and off in the arm's: the row flips it.
    let flipped = 1.0 - base.credit.contrast;
    let (contrast_row, both_contrast_row) = if flipped > 0.0 {
        (
            "+contrast (the moves not taken, the other way)",
            "both, +contrast",
        )
    } else {
        ("baseline without contrast", "both without contrast")
    };
    let mut contrasted = base.clone();
    contrasted.credit.contrast = flipped;
    let mut both_contrasted = nlp.clone();
    both_contrasted.credit.contrast = flipped;
    vec![
        ("baseline", base),
        (contrast_row, contrasted),
        ("baseline, +Fourier basis of order 3", fourier),
        ("+artificial states", artificial),
        ("+target network", target),
        ("both", nlp),
        ("+artificial states, 5% floor", floored),
        ("both, epsilon by verdicts", by_events),
        (both_contrast_row, both_contrasted),
        ("both, step size halved by 150 verdicts", decaying),
        ("both, teacher trust over 20 verdicts", trusting),
        ("both, +advice (a spoken teacher advises)", advice),
    ]
}

/// A seed file's contents: what was run, and that seed's result for every group.
#[derive(Serialize, Deserialize)]
struct SeedFile {
    run: RunHeader,
    seed: u64,
    groups: Vec<SeedResult>,
}

/// What a run was asked to do: everything its report prints besides the results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct RunHeader {
    env: EnvKind,
    /// The protocol the settings came from.
    protocol: Option<String>,
    condition: Condition,
    modality: Modality,
    ablation: bool,
    train: Budget,
    eval_episodes: u32,
    first_seed: u64,
    seeds: u64,
    /// Variant and teacher of each group, in order.
    groups: Vec<(String, String)>,
    /// How spoken phrases reach the learner (None: keys).
    speech: Option<SpeechSettings>,
}

/// How the simulated speaker is heard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct SpeechSettings {
    path: SpeechPath,
    scorer: Scorer,
    seconds_per_word: f64,
    timing: SpeechTiming,
}

/// How the teacher gives feedback.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Modality {
    Keys,
    Speech,
}

/// How a spoken phrase reaches the learner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SpeechPath {
    /// Its text, scored, on the speech path's timing.
    Modelled,
    /// Its recording through the voice detector, Whisper and the sentiment model.
    Recorded,
}

/// What scores a spoken phrase.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Scorer {
    /// The installed sentiment model, as the study scores speech.
    Model,
    /// The phrase bank's own rating: a listener that understands perfectly.
    Bank,
}

/// The installed sentiment model shared by every worker, each phrase scored once.
struct SharedModel(Arc<Mutex<(tamer_sentiment::SentimentScorer, HashMap<String, f64>)>>);

impl SentimentScorer for SharedModel {
    fn score(&mut self, text: &str) -> Result<f64, String> {
        let mut guard = self
            .0
            .lock()
            .map_err(|_| "the scorer panicked".to_string())?;
        let (model, known) = &mut *guard;
        if let Some(&score) = known.get(text) {
            return Ok(score);
        }
        let score = model.score(text).map_err(|e| tamer_study::error_text(&e))?;
        known.insert(text.to_owned(), score);
        Ok(score)
    }
}

/// One group of seeds to run: a learner variant taught by a teacher.
struct Group {
    variant: String,
    teacher: String,
    config: SimulationConfig,
}

pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    if let Some(SimulateCommand::Merge(merge_args)) = &args.command {
        return merge(merge_args);
    }
    if args.seeds == 0 || args.eval_episodes == 0 {
        bail!("--seeds and --eval-episodes must each be at least 1");
    }
    let protocol = args
        .protocol
        .as_ref()
        .map(tamer_study::Protocol::load)
        .transpose()?;
    let domain = match &protocol {
        Some(p) => p.domain.clone(),
        None => Domain::default_for(args.env.unwrap_or(EnvKind::MountainCar)),
    };
    let env = domain.kind();
    let step_seconds = match &protocol {
        Some(p) => 1.0 / p.step_rate_hz,
        None => args
            .step_seconds
            .unwrap_or_else(|| teaching_step_seconds(env)),
    };
    if !(step_seconds.is_finite() && step_seconds > 0.0) {
        bail!("--step-seconds must be a positive number of seconds");
    }
    let key_pause_seconds = match &protocol {
        Some(p) => p.pauses.key_pause_seconds,
        None => args.key_pause_seconds.unwrap_or(2.0),
    };
    let train = match (&protocol, args.train_episodes) {
        (_, Some(episodes)) => Budget {
            episodes: Some(episodes),
            ..Budget::default()
        },
        (Some(p), None) => Budget {
            episodes: p.training.episodes,
            seconds: p.training.minutes.map(|m| m * 60.0),
            steps: None,
        },
        (None, None) => Budget {
            episodes: Some(20),
            ..Budget::default()
        },
    };
    if let Some(p) = &protocol {
        if p.condition(args.condition).is_none() {
            bail!(
                "{} has no condition {}: choose one of {}",
                p.source.display(),
                args.condition.id(),
                p.conditions
                    .iter()
                    .map(|c| c.condition.id())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        if p.practice.unit == tamer_study::PracticeUnit::Steps {
            bail!(
                "{}: practice counted in steps is not simulated; use \"unit\": \"episodes\"",
                p.source.display()
            );
        }
    }
    for (flag, x) in [
        ("--key-pause-seconds", key_pause_seconds),
        ("--scoring-seconds", args.scoring_seconds),
        ("--min-gap-seconds", args.min_gap_seconds),
    ] {
        if !(x.is_finite() && x >= 0.0) {
            bail!("{flag} must be a number of seconds >= 0");
        }
    }
    if !(args.seconds_per_word.is_finite() && args.seconds_per_word > 0.0) {
        bail!("--seconds-per-word must be a positive number of seconds");
    }
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    if shard.is_some() && args.out.is_none() {
        bail!("--shard writes one file per seed: give the folder with --out DIR");
    }
    let modality = match args.modality.as_str() {
        "auto" if args.condition.spoken() => Modality::Speech,
        "auto" | "keys" => Modality::Keys,
        "speech" => Modality::Speech,
        other => bail!("unknown --modality '{other}': choose auto, keys or speech"),
    };
    let base_learner = match &args.learner {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading the learner section {}", path.display()))?;
            let config: LearnerConfig = serde_json::from_str(&text)
                .with_context(|| format!("parsing the learner section {}", path.display()))?;
            config
                .validate()
                .with_context(|| path.display().to_string())?;
            config
        }
        None => match &protocol {
            Some(p) => p.learner_for(args.condition),
            None => args.condition.learner_preset(env),
        },
    };
    if args.print_learner {
        println!("{}", serde_json::to_string_pretty(&base_learner)?);
        return Ok(());
    }
    let variants: Vec<(String, LearnerConfig, String)> = if args.ablation {
        let mut g = Vec::new();
        for teacher in ["expert", "novice"] {
            for (name, learner) in ablation_variants(env) {
                g.push((name.to_string(), learner, teacher.to_string()));
            }
        }
        g
    } else {
        person_model(&args.teacher)?;
        vec![(
            args.condition.id().to_string(),
            base_learner,
            args.teacher.clone(),
        )]
    };
    let spoken = modality == Modality::Speech;
    let condition = channel_condition(args.condition, spoken);
    let mut timing = tamer_study::modelled_speech_timing(args.scoring_seconds);
    if args.wait_for_hangover {
        timing.turn_end_seconds = None;
    }
    let mut groups = Vec::new();
    for (variant, learner, teacher) in variants {
        let mut config = SimulationConfig::preset(env, condition, person_model(&teacher)?);
        config.domain = domain.clone();
        config.learner = learner;
        config.practice = Some(match &protocol {
            Some(p) => (
                p.practice.condition,
                p.practice_learner(),
                p.practice.iterations,
            ),
            None => (
                Condition::DeepTamer,
                Condition::DeepTamer.practice_preset(env),
                args.practice_episodes,
            ),
        });
        if let Some(p) = &protocol {
            config.protocol_seed = p.seed;
            config.keys = p.keys.clone();
        }
        config.train = train;
        config.eval_episodes = args.eval_episodes;
        config.curve_episodes = args.curve_episodes;
        config.step_seconds = step_seconds;
        config.key_pause_seconds = key_pause_seconds;
        config.voice.seconds_per_word = args.seconds_per_word;
        config.voice.min_gap_seconds = args.min_gap_seconds;
        groups.push(Group {
            variant,
            teacher,
            config,
        });
    }
    let header = RunHeader {
        env,
        protocol: args.protocol.as_ref().map(|p| p.display().to_string()),
        condition: args.condition,
        modality,
        ablation: args.ablation,
        train,
        eval_episodes: args.eval_episodes,
        first_seed: args.first_seed,
        seeds: args.seeds,
        groups: groups
            .iter()
            .map(|g| (g.variant.clone(), g.teacher.clone()))
            .collect(),
        speech: spoken.then_some(SpeechSettings {
            path: args.speech,
            scorer: if args.speech == SpeechPath::Recorded {
                Scorer::Model
            } else {
                args.scorer
            },
            seconds_per_word: args.seconds_per_word,
            timing,
        }),
    };
    let models = tamer_models::ModelsDir::resolve(args.models_dir.clone());
    let recorded = if spoken && args.speech == SpeechPath::Recorded {
        let pipeline = tamer_speech::SpeechPipeline::installed(
            &models,
            tamer_speech::TranscriberConfig::default(),
        )
        .with_context(|| {
            format!(
                "--speech recorded runs Whisper and the sentiment model from {}; run \
                 `tamer-lab models install`",
                models.root().display()
            )
        })?;
        let bank = PhraseBank::builtin();
        let dir = match (&args.clips, bank.clips()) {
            (Some(dir), _) => dir.clone(),
            (None, Some(folder)) => PathBuf::from(&folder.dir),
            (None, None) => bail!("the phrase bank has no recordings: give --clips DIR"),
        };
        let detector = tamer_audio::VadConfig {
            end_turn_at_pause: !args.wait_for_hangover,
            ..tamer_audio::VadConfig::default()
        };
        let recorded = tamer_study::RecordedSpeech::load(
            &bank,
            &dir,
            pipeline,
            tamer_audio::SegmentMode::Vad(detector),
            args.scoring_seconds,
        )
        .map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
        Some(recorded)
    } else {
        None
    };
    let model = match (spoken && recorded.is_none(), args.scorer) {
        (true, Scorer::Model) => {
            let scorer =
                tamer_sentiment::SentimentScorer::installed(&models).with_context(|| {
                    format!(
                        "the spoken teacher's phrases are scored by the sentiment model in {}; run \
                     `tamer-lab models install`, or pass --scorer bank",
                        models.root().display()
                    )
                })?;
            Some(Arc::new(Mutex::new((scorer, HashMap::new()))))
        }
        _ => None,
    };
    let seam = move || -> Result<Box<dyn SpeechSeam + Send>, String> {
        Ok(match (&recorded, &model) {
            (Some(r), _) => Box::new(r.clone()),
            (None, Some(m)) => Box::new(ModelledSpeech::new(SharedModel(m.clone()), timing)),
            (None, None) => Box::new(ModelledSpeech::new(
                BankRatingScorer(PhraseBank::builtin()),
                timing,
            )),
        })
    };
    let seeds: Vec<u64> = (args.first_seed..args.first_seed + args.seeds)
        .filter(|s| shard.is_none_or(|(i, n)| (s - args.first_seed) % n == i))
        .collect();
    let oracle: Arc<dyn Oracle> = tamer_teacher::oracle_for(env);
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let total = seeds.len() as u64 * groups.len() as u64 * u64::from(train.episodes.unwrap_or(0));
    let bar = ProgressBar::new(total).with_style(
        ProgressStyle::with_template(
            "simulating {msg} [{bar:30}] {pos}/{len} episodes, {elapsed} (eta {eta})",
        )
        .expect("valid template"),
    );
    bar.set_message(format!("{} seeds on {jobs} jobs", seeds.len()));
    let run_one = |seed: u64| -> anyhow::Result<SeedFile> {
        let mut results = Vec::with_capacity(groups.len());
        for g in &groups {
            let mut make_seam = seam.clone();
            let make_seam: &mut SeamFactory<'_> = &mut make_seam;
            let result = run_seed(&g.config, oracle.clone(), seed, make_seam, &mut || {
                bar.inc(1)
            })
            .with_context(|| {
                format!("{} with the {} teacher, seed {seed}", g.variant, g.teacher)
            })?;
            results.push(result);
        }
        Ok(SeedFile {
            run: header.clone(),
            seed,
            groups: results,
        })
    };
    let per_seed = in_parallel(&seeds, jobs, run_one)?;
    bar.finish_and_clear();
    eprintln!(
        "{} seeds x {} groups in {:.1} s on {jobs} jobs",
        seeds.len(),
        groups.len(),
        bar.elapsed().as_secs_f64()
    );
    if let Some(dir) = &args.out {
        write_seed_files(dir, &per_seed)?;
    }
    if shard.is_some() {
        return Ok(());
    }
    report(&header, per_seed, args.json, args.out.as_deref())
}

/// `work` for every seed on `jobs` plain threads, each taking the next seed when it is
/// free; the results in seed order. Plain threads rather than a work-stealing pool: the
/// sentiment model parallelises inside a shared scorer's lock, and a stealing worker
/// waiting there could start another seed that wants the same lock.
fn in_parallel<T: Send>(
    seeds: &[u64],
    jobs: usize,
    work: impl Fn(u64) -> anyhow::Result<T> + Sync,
) -> anyhow::Result<Vec<T>> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done: Mutex<Vec<Option<anyhow::Result<T>>>> =
        Mutex::new((0..seeds.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, seeds.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(&seed) = seeds.get(i) else { break };
                    let result = work(seed);
                    let failed = result.is_err();
                    done.lock().expect("no worker panicked")[i] = Some(result);
                    if failed {
                        next.store(seeds.len(), std::sync::atomic::Ordering::Relaxed);
                    }
                }
            });
        }
    });
    done.into_inner()
        .expect("no worker panicked")
        .into_iter()
        .flatten()
        .collect()
}

/// `I/N`: shard I (0-based) of N.
fn parse_shard(text: &str) -> anyhow::Result<(u64, u64)> {
    let parsed = text
        .split_once('/')
        .and_then(|(i, n)| Some((i.trim().parse::<u64>().ok()?, n.trim().parse::<u64>().ok()?)));
    match parsed {
        Some((i, n)) if n > 0 && i < n => Ok((i, n)),
        _ => bail!("--shard {text}: give I/N with 0 <= I < N, e.g. --shard 0/4"),
    }
}

fn write_seed_files(dir: &Path, files: &[SeedFile]) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for f in files {
        let path = dir.join(format!("seed-{}.json", f.seed));
        let text = serde_json::to_string(f)?;
        let tmp = path.with_extension("json.partial");
        std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// `simulate merge`: the report of the unsharded run, from its shards' seed files.
fn merge(args: &MergeArgs) -> anyhow::Result<()> {
    let mut files: Vec<SeedFile> = Vec::new();
    for dir in &args.dirs {
        let entries =
            std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
        for entry in entries {
            let path = entry?.path();
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if !(name.starts_with("seed-") && name.ends_with(".json")) {
                continue;
            }
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("reading {}", path.display()))?;
            let file: SeedFile = serde_json::from_str(&text)
                .with_context(|| format!("{} is not a simulate seed file", path.display()))?;
            files.push(file);
        }
    }
    let Some(header) = files.first().map(|f| f.run.clone()) else {
        bail!(
            "no seed-*.json files in {:?}: run `simulate --shard I/N --out DIR` first",
            args.dirs
        );
    };
    if let Some(other) = files.iter().find(|f| f.run != header) {
        bail!(
            "seed {} comes from a different run than seed {}: merge the shards of one run only",
            other.seed,
            files[0].seed
        );
    }
    files.sort_by_key(|f| f.seed);
    files.dedup_by_key(|f| f.seed);
    let expected: Vec<u64> = (header.first_seed..header.first_seed + header.seeds).collect();
    let missing: Vec<u64> = expected
        .iter()
        .copied()
        .filter(|s| files.binary_search_by_key(s, |f| f.seed).is_err())
        .collect();
    if !missing.is_empty() {
        bail!("the run's seeds {missing:?} have no file yet: run their shards first");
    }
    report(&header, files, args.json, args.out.as_deref())
}

/// Prints the run's report (and writes the curve and plot to `out`).
fn report(
    header: &RunHeader,
    per_seed: Vec<SeedFile>,
    json: bool,
    out: Option<&Path>,
) -> anyhow::Result<()> {
    let mut by_group: Vec<Vec<SeedResult>> = vec![Vec::new(); header.groups.len()];
    for file in per_seed {
        for (i, r) in file.groups.into_iter().enumerate() {
            by_group[i].push(r);
        }
    }
    let results: Vec<GroupResult> = header
        .groups
        .iter()
        .zip(by_group)
        .map(|((variant, teacher), seeds)| summarise(variant.clone(), teacher.clone(), seeds))
        .collect();
    if let Some(dir) = out {
        write_outputs(dir, &results)?;
    }
    if json {
        let mut value = if header.ablation {
            serde_json::json!({
                "env": header.env.id(),
                "modality": header.modality,
                "pauses": header.condition.pauses(),
                "train_episodes": header.train.episodes,
                "train_minutes": header.train.seconds.map(|s| s / 60.0),
                "eval_episodes": header.eval_episodes,
                "ablation": results,
            })
        } else {
            let mut v = serde_json::to_value(&results[0])?;
            v["env"] = header.env.id().into();
            v["condition"] = header.condition.id().into();
            v["modality"] = serde_json::to_value(header.modality)?;
            v["train_episodes"] = header.train.episodes.into();
            v["train_minutes"] = header.train.seconds.map(|s| s / 60.0).into();
            v["eval_episodes"] = header.eval_episodes.into();
            v
        };
        value["speech"] = serde_json::to_value(&header.speech)?;
        value["protocol"] = header.protocol.clone().into();
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        print_text(header, &results);
    }
    Ok(())
}

/// A teacher preset by name, or person knobs from a JSON file (a name ending in `.json`).
fn person_model(name: &str) -> anyhow::Result<PersonModel> {
    if !name.ends_with(".json") {
        return PersonModel::preset(name).map_err(anyhow::Error::msg);
    }
    let text = std::fs::read_to_string(name).with_context(|| format!("reading teacher {name}"))?;
    let person: PersonModel =
        serde_json::from_str(&text).with_context(|| format!("parsing teacher {name}"))?;
    person
        .validate()
        .map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    Ok(person)
}

fn summarise(variant: String, teacher: String, seeds: Vec<SeedResult>) -> GroupResult {
    let n = seeds.len() as f64;
    let means: Vec<f64> = seeds.iter().map(|s| s.eval.mean_return).collect();
    let mean = means.iter().sum::<f64>() / n;
    let std = (means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / n).sqrt();
    let success: Vec<f64> = seeds.iter().filter_map(|s| s.eval.success_rate).collect();
    let mut to_solve: Vec<u64> = seeds
        .iter()
        .filter_map(SeedResult::events_to_first_solve)
        .collect();
    to_solve.sort_unstable();
    GroupResult {
        variant,
        teacher,
        solved: seeds.iter().filter(|s| s.solved).count(),
        seeds: seeds.len(),
        eval_mean_return: mean,
        eval_std_return: std,
        feedback_events: seeds.iter().map(|s| s.feedback_events as f64).sum::<f64>() / n,
        success_rate: (!success.is_empty())
            .then(|| success.iter().sum::<f64>() / success.len() as f64),
        median_events_to_first_solve: median(&to_solve),
        solved_on_curve: to_solve.len(),
        per_seed: seeds
            .iter()
            .map(|s| SeedSummary {
                seed: s.seed,
                solved: s.solved,
                fitted_delay: s.fitted_delay.as_ref().map(|f| f.delay),
                credit_window: s.credit_window,
                feedback_events: s.feedback_events,
                training_steps: s.training_steps,
                training_seconds: s.training_seconds,
                eval_mean_return: s.eval.mean_return,
                eval_std_return: s.eval.std_return,
                agent_score: s.eval.agent_score,
                success_rate: s.eval.success_rate,
                events_to_first_solve: s.events_to_first_solve(),
            })
            .collect(),
        curves: seeds,
    }
}

/// The median of sorted counts (the mean of the middle two for an even number).
fn median(sorted: &[u64]) -> Option<f64> {
    let n = sorted.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(sorted[n / 2] as f64),
        _ => Some((sorted[n / 2 - 1] + sorted[n / 2]) as f64 / 2.0),
    }
}

/// "20 episodes", "8 minutes" or "15 episodes or 8 minutes".
fn budget_text(budget: Budget) -> String {
    let parts: Vec<String> = [
        budget.episodes.map(|e| format!("{e} episodes")),
        budget.seconds.map(|s| format!("{} minutes", s / 60.0)),
    ]
    .into_iter()
    .flatten()
    .collect();
    parts.join(" or ")
}

fn print_text(header: &RunHeader, results: &[GroupResult]) {
    println!(
        "{} | training {} | {} evaluation episodes | feedback by {:?}{}",
        header.env.id(),
        budget_text(header.train),
        header.eval_episodes,
        header.modality,
        if header.condition.pauses() {
            " | the agent halts for feedback"
        } else {
            ""
        }
    );
    if let Some(speech) = &header.speech {
        let t = speech.timing;
        match speech.path {
            SpeechPath::Modelled => println!(
                "speech: modelled, {:?} scorer; heard {} s after the onset, scored {:.2} s after \
                 the end",
                speech.scorer,
                t.onset_report_seconds,
                t.score_seconds()
            ),
            SpeechPath::Recorded => println!(
                "speech: recorded clips through the voice detector, Whisper and the sentiment \
                 model, {} s of scoring from the pause the detector reports",
                t.scoring_seconds
            ),
        }
    }
    if !header.ablation {
        let g = &results[0];
        println!("condition {}, teacher {}", g.variant, g.teacher);
        println!(
            "seed  credit window s  feedback  train min  eval mean +- sd    agent score  success  solved"
        );
        for s in &g.per_seed {
            println!(
                "{:>4}  {:>15}  {:>8}  {:>9.1}  {:>8.1} +- {:<6.1}  {:>11.1}  {:>7}  {:>6}",
                s.seed,
                s.credit_window
                    .map_or("pairs".into(), |[lo, hi]| format!("{lo:.2}-{hi:.2}")),
                s.feedback_events,
                s.training_seconds / 60.0,
                s.eval_mean_return,
                s.eval_std_return,
                s.agent_score,
                s.success_rate
                    .map_or("-".into(), |r| format!("{:.0}%", r * 100.0)),
                if s.solved { "yes" } else { "no" },
            );
        }
    }
    println!();
    // The variant column is as wide as its longest name, so the ablation's rows line up.
    let width = results
        .iter()
        .map(|g| g.variant.len())
        .chain(["variant".len()])
        .max()
        .unwrap_or(0);
    println!(
        "{:<width$}  teacher  solved  eval mean (sd over seeds)  feedback events  success  verdicts to first solve",
        "variant"
    );
    for g in results {
        println!(
            "{:<width$}  {:<7}  {:>3}/{:<2}  {:>9.1} ({:>5.1})            {:>15.0}  {:>7}  {}",
            g.variant,
            g.teacher,
            g.solved,
            g.seeds,
            g.eval_mean_return,
            g.eval_std_return,
            g.feedback_events,
            g.success_rate
                .map_or("-".into(), |r| format!("{:.0}%", r * 100.0)),
            g.median_events_to_first_solve
                .map_or("-".into(), |m| format!(
                    "{m:.0} (median of {} seeds)",
                    g.solved_on_curve
                )),
        );
    }
}

fn write_outputs(dir: &Path, results: &[GroupResult]) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut csv = String::from(
        "variant,teacher,seed,episode,feedback_events,train_return,eval_mean_return\n",
    );
    for g in results {
        for s in &g.curves {
            for p in &s.curve {
                csv.push_str(&format!(
                    "{},{},{},{},{},{},{}\n",
                    g.variant,
                    g.teacher,
                    s.seed,
                    p.episode,
                    p.feedback_events,
                    p.train_return,
                    p.eval_mean_return.map_or(String::new(), |r| r.to_string())
                ));
            }
        }
    }
    let csv_path = dir.join("learning_curve.csv");
    std::fs::write(&csv_path, csv).with_context(|| format!("writing {}", csv_path.display()))?;
    let png_path = dir.join("learning_curve.png");
    plot(&png_path, results).with_context(|| format!("drawing {}", png_path.display()))?;
    Ok(())
}

/// Return against feedback events, one line per variant x teacher, averaged over seeds
/// episode by episode (the curve's evaluation return, or the training return without it).
fn plot(path: &Path, results: &[GroupResult]) -> anyhow::Result<()> {
    use plotters::prelude::*;
    // plotters draws text with ab_glyph and a registered font; egui's bundled font keeps
    // the binary free of system font dependencies.
    plotters::style::register_font(
        "sans-serif",
        FontStyle::Normal,
        epaint_default_fonts::UBUNTU_LIGHT,
    )
    .map_err(|_| anyhow::anyhow!("the bundled font did not load"))?;
    let series: Vec<(String, Vec<(f64, f64)>)> = results
        .iter()
        .map(|g| {
            let episodes = g.curves.iter().map(|s| s.curve.len()).min().unwrap_or(0);
            let n = g.curves.len().max(1) as f64;
            let points = (0..episodes)
                .map(|e| {
                    let x = g
                        .curves
                        .iter()
                        .map(|s| s.curve[e].feedback_events as f64)
                        .sum::<f64>()
                        / n;
                    let y = g
                        .curves
                        .iter()
                        .map(|s| {
                            s.curve[e]
                                .eval_mean_return
                                .unwrap_or(s.curve[e].train_return)
                        })
                        .sum::<f64>()
                        / n;
                    (x, y)
                })
                .collect();
            (format!("{} / {}", g.variant, g.teacher), points)
        })
        .collect();
    let all = series.iter().flat_map(|(_, p)| p.iter());
    let (mut x_max, mut y_min, mut y_max) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in all {
        x_max = x_max.max(x);
        y_min = y_min.min(y);
        y_max = y_max.max(y);
    }
    if !y_min.is_finite() {
        (y_min, y_max) = (-1.0, 0.0);
    }
    let pad = ((y_max - y_min) * 0.05).max(1.0);
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Greedy return against feedback events", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x_max * 1.02, (y_min - pad)..(y_max + pad))?;
    chart
        .configure_mesh()
        .x_desc("feedback events (mean over seeds)")
        .y_desc("return")
        .draw()?;
    for (i, (name, points)) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                color.stroke_width(2),
            ))?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()?;
    root.present()?;
    Ok(())
}
