//! `tamer-lab models train-sentiment`: fit the sentiment head and report held-out figures.
use std::path::PathBuf;

use tamer_models::ModelsDir;
use tamer_sentiment::data::{RATED_SETS, TEACHER_SET, read_rated_set, read_teacher_phrases};
use tamer_sentiment::train::{
    DEFAULT_BATCH_SIZE, DEFAULT_SEED, DEFAULT_TEACHER_WEIGHT, DEFAULT_TEST_FRACTION,
};
use tamer_sentiment::{Encoder, Pooling, TrainConfig, train};

/// Pooling choice on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PoolingArg {
    /// What the checkpoint was built for (mean for BERT/MiniLM, CLS for DistilBERT).
    Checkpoint,
    /// Mean over the tokens.
    Mean,
    /// The [CLS] token.
    Cls,
}

/// Arguments of `tamer-lab models train-sentiment`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Models directory (default: $TAMER_LAB_MODELS_DIR, else the user cache dir).
    #[arg(long)]
    models_dir: Option<PathBuf>,
    /// The encoder checkpoint to train on (default: the installed one, <models dir>/encoder).
    /// For the paper's DistilBERT, put its checkpoint in <models dir>/sentiment and write
    /// the head there too (--out <models dir>/sentiment/head.json): every command then
    /// scores with it.
    #[arg(long)]
    encoder_dir: Option<PathBuf>,
    /// The project's labelled teacher phrases (text<TAB>label).
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/sentiment/teacher_phrases.tsv"))]
    phrases: PathBuf,
    /// Where to write the head.
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/sentiment/head.json"))]
    out: PathBuf,
    /// Sets to train and measure on: any of movies, tweets, nyt, amazon, teacher.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "movies,tweets,nyt,amazon,teacher"
    )]
    sets: Vec<String>,
    /// Weight of each teacher phrase relative to one rated sentence.
    #[arg(long, default_value_t = DEFAULT_TEACHER_WEIGHT)]
    teacher_weight: f64,
    /// Fraction of every set held out for the figures.
    #[arg(long, default_value_t = DEFAULT_TEST_FRACTION)]
    test_fraction: f64,
    /// Seed of the held-out split.
    #[arg(long, default_value_t = DEFAULT_SEED)]
    seed: u64,
    /// Pooling of the token vectors.
    #[arg(long, value_enum, default_value_t = PoolingArg::Checkpoint)]
    pooling: PoolingArg,
    /// Use the pooled vectors as they are instead of scaling them to unit length.
    #[arg(long)]
    no_l2_normalize: bool,
    /// Skip the affine calibration on the teacher phrases.
    #[arg(long)]
    no_calibration: bool,
    /// Encoder threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Sentences per encoder call.
    #[arg(long, default_value_t = DEFAULT_BATCH_SIZE)]
    batch_size: usize,
    /// Use at most this many sentences of each rated set (a seeded choice; all by default).
    #[arg(long)]
    max_per_set: Option<usize>,
    /// Embed everything again instead of reusing <models dir>/cache/sentiment-embeddings.
    #[arg(long)]
    no_cache: bool,
}

/// Trains, prints the held-out table and writes the head.
pub fn run(args: Args) -> anyhow::Result<()> {
    let models = ModelsDir::resolve(args.models_dir.clone());
    let mut sets = Vec::new();
    for name in &args.sets {
        if name == TEACHER_SET {
            sets.push(read_teacher_phrases(&args.phrases)?);
        } else if let Some((_, file)) = RATED_SETS.iter().find(|(short, _)| *short == name.as_str())
        {
            sets.push(read_rated_set(&models.ratings_dir().join(file), name)?);
        } else {
            anyhow::bail!("unknown set {name:?}: use movies, tweets, nyt, amazon or teacher");
        }
    }
    let has_teacher = args.sets.iter().any(|name| name == TEACHER_SET);
    anyhow::ensure!(
        has_teacher || args.no_calibration,
        "calibration is fitted on the teacher phrases: add teacher to --sets or pass --no-calibration"
    );
    let encoder_dir = args
        .encoder_dir
        .clone()
        .unwrap_or_else(|| models.encoder_dir());
    let mut encoder = Encoder::load(&encoder_dir)?;
    encoder.set_threads(args.threads)?;

    let config = TrainConfig {
        teacher_weight: args.teacher_weight,
        test_fraction: args.test_fraction,
        seed: args.seed,
        pooling: match args.pooling {
            PoolingArg::Checkpoint => None,
            PoolingArg::Mean => Some(Pooling::Mean),
            PoolingArg::Cls => Some(Pooling::Cls),
        },
        l2_normalize: !args.no_l2_normalize,
        calibrate: !args.no_calibration,
        batch_size: args.batch_size,
        max_per_set: args.max_per_set,
        cache_dir: (!args.no_cache)
            .then(|| models.root().join("cache").join("sentiment-embeddings")),
        progress: true,
        command: std::iter::once("tamer-lab".to_owned())
            .chain(std::env::args().skip(1))
            .collect::<Vec<_>>()
            .join(" "),
        ..TrainConfig::default()
    };
    let head = train(&encoder, &sets, &config)?;

    println!(
        "{:<10} {:>6} {:>6} {:>9} {:>6} {:>9} {:>6}",
        "set", "train", "test", "pearson_r", "MAE", "5-bin acc", "sign"
    );
    for m in &head.training.evaluation {
        println!(
            "{:<10} {:>6} {:>6} {:>9.3} {:>6.3} {:>9.3} {:>6.3}",
            m.set, m.train, m.test, m.pearson_r, m.mae, m.five_bin_accuracy, m.sign_agreement
        );
    }
    println!(
        "pooling {:?}, l2 {}, ridge lambda {}, calibration scale {:.3} offset {:+.3}",
        head.pooling,
        head.l2_normalize,
        head.training.ridge_lambda,
        head.calibration.scale,
        head.calibration.offset
    );
    println!("sign: fraction of held-out labels with |label| >= 0.5 scored with their sign");
    head.write(&args.out)?;
    println!("wrote {}", args.out.display());
    Ok(())
}
