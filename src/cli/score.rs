//! `tamer-lab score`: the feedback value the speech pipeline would give typed utterances,
//! and with `--env` the advice a condition that takes advice would hear in them.
use std::path::PathBuf;

use tamer_advice::AdviceVocabulary;
use tamer_env::EnvKind;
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
    /// `reason`, for a text without a word the model knows; a `warning` for one that does
    /// not read as English), and with `--env` an `advice` field: the advised action's
    /// name, or null.
    #[arg(long)]
    json: bool,
    /// Also read each text for advice to this environment's actions (`mountain-car`,
    /// `reach`), as the nlp-advice condition does: a text that only advises ("go left") has
    /// no score, one that also judges ("no, go left") has both.
    #[arg(long, value_name = "ENV")]
    env: Option<EnvKind>,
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
    let vocabulary = args.env.map(AdviceVocabulary::builtin);
    for text in &args.texts {
        let advice = vocabulary.as_ref().and_then(|v| v.parse(text));
        if let (Some(v), Some(a)) = (&vocabulary, advice) {
            let name = v.action_name(a.action);
            let score = if a.judges {
                Some(scorer.score(text)?)
            } else {
                None
            };
            if args.json {
                let line = serde_json::json!({ "text": text, "score": score, "advice": name });
                println!("{line}");
            } else {
                let shown = score.map_or("  none".to_owned(), |s| format!("{s:+.3}"));
                println!(
                    "{shown}  {text}  -> {name} ({})",
                    v.action_description(a.action)
                );
            }
            continue;
        }
        let no_advice = vocabulary.as_ref().map(|_| serde_json::Value::Null);
        if !scorer.has_words(text)? {
            // What the speech path does with such an utterance: no feedback.
            if args.json {
                let mut line =
                    serde_json::json!({ "text": text, "score": null, "reason": NO_WORDS_READ });
                if let Some(null) = &no_advice {
                    line["advice"] = null.clone();
                }
                println!("{line}");
            } else {
                println!("  none  {text}  ({NO_WORDS_READ})");
            }
            continue;
        }
        let score = scorer.score(text)?;
        let warning = tamer_sentiment::language::other_language(text).map(|language| {
            format!(
                "this reads as {language}: the sentiment model reads English, so the score \
                 is likely meaningless"
            )
        });
        if args.json {
            let mut line = serde_json::json!({ "text": text, "score": score });
            if let Some(null) = &no_advice {
                line["advice"] = null.clone();
            }
            if let Some(warning) = warning {
                line["warning"] = warning.into();
            }
            println!("{line}");
        } else if let Some(warning) = warning {
            println!("{score:+.3}  {text}  (warning: {warning})");
        } else {
            println!("{score:+.3}  {text}");
        }
    }
    Ok(())
}
