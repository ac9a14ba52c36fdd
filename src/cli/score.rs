//! `tamer-lab score`: the feedback value the speech pipeline would give typed utterances.
use std::path::PathBuf;

use tamer_models::ModelsDir;
use tamer_sentiment::SentimentScorer;

/// Why a text gets no score: nothing in it the model can read.
const NO_WORDS_READ: &str = "no word the model knows: empty, emoji or symbols; no feedback";

/// Arguments of `tamer-lab score`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Utterances to score, each on [-2, 2] (very negative .. very positive).
    #[arg(required = true, value_name = "TEXT")]
    texts: Vec<String>,
    /// Print one JSON object per line, `{"text": ..., "score": ...}` (`score` null, with a
    /// `reason`, for a text without a word the model knows).
    #[arg(long)]
    json: bool,
    /// Models directory (default: $TAMER_LAB_MODELS_DIR, else the user cache dir).
    #[arg(long)]
    models_dir: Option<PathBuf>,
    /// A head file to use instead of the one shipped in assets/sentiment/head.json.
    #[arg(long)]
    head: Option<PathBuf>,
    /// Encoder threads (one was fastest on a 2-core machine).
    #[arg(long, default_value_t = 1)]
    threads: usize,
}

/// Loads the scorer once and prints each utterance's score.
pub fn run(args: Args) -> anyhow::Result<()> {
    let models = ModelsDir::resolve(args.models_dir);
    let mut scorer = match &args.head {
        Some(head) => SentimentScorer::load(&models.encoder_dir(), head)?,
        None => SentimentScorer::installed(&models)?,
    };
    scorer.set_threads(args.threads)?;
    for text in &args.texts {
        if !scorer.has_words(text)? {
            // What the speech path does with such an utterance: no feedback.
            if args.json {
                println!(
                    "{}",
                    serde_json::json!({ "text": text, "score": null, "reason": NO_WORDS_READ })
                );
            } else {
                println!("  none  {text}  ({NO_WORDS_READ})");
            }
            continue;
        }
        let score = scorer.score(text)?;
        if args.json {
            println!("{}", serde_json::json!({ "text": text, "score": score }));
        } else {
            println!("{score:+.3}  {text}");
        }
    }
    Ok(())
}
