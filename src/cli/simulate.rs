//! `tamer-lab simulate`: train learners with simulated teachers at full speed on a
//! virtual clock, evaluate them greedily, and report (text or `--json`), with a CSV
//! learning curve and a PNG plot of return against feedback events.

use anyhow::{Context, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use tamer_env::EnvKind;
use tamer_learner::{Condition, LearnerConfig};
use tamer_teacher::simulation::{
    Modality, Pauses, SeedResult, SimulationConfig, oracle_for, run_seed, teaching_step_seconds,
};
use tamer_teacher::{Oracle, PersonModel};

#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Environment: mountain-car or reach.
    #[arg(long, default_value = "mountain-car")]
    env: EnvKind,
    /// Study condition, which picks the learner preset and whether the agent halts for
    /// feedback: deep-tamer, deep-tamer-pauses (halts after each key press), nlp,
    /// nlp-pauses (halts while the teacher speaks).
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
    /// is measured in them, on a throw-away learner (10: the paper's practice).
    #[arg(long, default_value_t = 10)]
    practice_episodes: u32,
    /// Training episodes per seed (0 evaluates the untrained learner).
    #[arg(long, default_value_t = 20)]
    train_episodes: u32,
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
    /// Seconds the agent halts after a key press in the pause conditions (the shipped
    /// protocols' `pauses.key_pause_seconds`).
    #[arg(long, default_value_t = 2.0)]
    key_pause_seconds: f64,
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
    wall_seconds: f64,
}

/// The ablation's learner variants: the paper's two additions, alone and together.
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
    vec![
        ("baseline", base),
        ("+artificial states", artificial),
        ("+target network", target),
        ("both", nlp),
    ]
}

pub fn run(args: SimulateArgs) -> anyhow::Result<()> {
    if args.seeds == 0 || args.eval_episodes == 0 {
        bail!("--seeds and --eval-episodes must each be at least 1");
    }
    let step_seconds = args
        .step_seconds
        .unwrap_or_else(|| teaching_step_seconds(args.env));
    if !(step_seconds.is_finite() && step_seconds > 0.0) {
        bail!("--step-seconds must be a positive number of seconds");
    }
    if !(args.key_pause_seconds.is_finite() && args.key_pause_seconds >= 0.0) {
        bail!("--key-pause-seconds must be a number of seconds >= 0");
    }
    let pauses = args.condition.pauses().then_some(Pauses {
        key_pause_seconds: args.key_pause_seconds,
    });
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
        None => args.condition.learner_preset(args.env),
    };
    if args.print_learner {
        println!("{}", serde_json::to_string_pretty(&base_learner)?);
        return Ok(());
    }
    let groups: Vec<(String, LearnerConfig, String)> = if args.ablation {
        let mut g = Vec::new();
        for teacher in ["expert", "novice"] {
            for (name, learner) in ablation_variants(args.env) {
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

    let oracle: Arc<dyn Oracle> = oracle_for(args.env)?;
    let total = groups.len() as u64 * args.seeds * u64::from(args.train_episodes);
    let bar = ProgressBar::new(total).with_style(
        ProgressStyle::with_template(
            "{msg} [{bar:30}] {pos}/{len} episodes, {elapsed} (eta {eta})",
        )
        .expect("valid template"),
    );
    let mut results = Vec::new();
    for (variant, learner, teacher) in groups {
        let config = SimulationConfig {
            env: args.env,
            learner,
            person: person_model(&teacher)?,
            modality,
            practice_episodes: args.practice_episodes,
            train_episodes: args.train_episodes,
            eval_episodes: args.eval_episodes,
            curve_episodes: args.curve_episodes,
            step_seconds,
            seconds_per_word: 0.35,
            pauses,
        };
        bar.set_message(format!("{variant}, {teacher}"));
        let mut seeds = Vec::new();
        for seed in args.first_seed..args.first_seed + args.seeds {
            let result = run_seed(&config, oracle.clone(), seed, &mut || bar.inc(1))
                .with_context(|| format!("{variant} with the {teacher} teacher, seed {seed}"))?;
            seeds.push(result);
        }
        results.push(summarise(variant, teacher, seeds));
    }
    bar.finish_and_clear();

    if let Some(dir) = &args.out {
        write_outputs(dir, &results)?;
    }
    if args.json {
        let value = if args.ablation {
            serde_json::json!({
                "env": args.env.id(),
                "modality": modality,
                "pauses": args.condition.pauses(),
                "train_episodes": args.train_episodes,
                "eval_episodes": args.eval_episodes,
                "ablation": results,
            })
        } else {
            let mut v = serde_json::to_value(&results[0])?;
            v["env"] = args.env.id().into();
            v["condition"] = args.condition.id().into();
            v["modality"] = serde_json::to_value(modality)?;
            v["train_episodes"] = args.train_episodes.into();
            v["eval_episodes"] = args.eval_episodes.into();
            v
        };
        println!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        print_text(&args, modality, &results);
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
                wall_seconds: s.wall_seconds,
            })
            .collect(),
        curves: seeds,
    }
}

fn print_text(args: &SimulateArgs, modality: Modality, results: &[GroupResult]) {
    println!(
        "{} | {} training episodes | {} evaluation episodes | feedback by {:?}{}",
        args.env,
        args.train_episodes,
        args.eval_episodes,
        modality,
        if args.condition.pauses() {
            " | the agent halts for feedback"
        } else {
            ""
        }
    );
    if !args.ablation {
        let g = &results[0];
        println!("condition {}, teacher {}", g.variant, g.teacher);
        println!(
            "seed  credit window s  feedback  train min  eval mean +- sd    agent score  success  solved  wall s"
        );
        for s in &g.per_seed {
            println!(
                "{:>4}  {:>15}  {:>8}  {:>9.1}  {:>8.1} +- {:<6.1}  {:>11.1}  {:>7}  {:>6}  {:>6.2}",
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
                s.wall_seconds
            );
        }
    }
    println!();
    println!(
        "variant               teacher  solved  eval mean (sd over seeds)  feedback events  success"
    );
    for g in results {
        println!(
            "{:<20}  {:<7}  {:>3}/{:<2}  {:>9.1} ({:>5.1})            {:>15.0}  {:>7}",
            g.variant,
            g.teacher,
            g.solved,
            g.seeds,
            g.eval_mean_return,
            g.eval_std_return,
            g.feedback_events,
            g.success_rate
                .map_or("-".into(), |r| format!("{:.0}%", r * 100.0)),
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
