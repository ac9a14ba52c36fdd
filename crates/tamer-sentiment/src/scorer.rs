//! Text in, feedback value out: the encoder and the head together.
use std::path::Path;

use tamer_models::ModelsDir;

use crate::encoder::Encoder;
use crate::error::{Result, SentimentError};
use crate::head::SentimentHead;

/// Scores teacher feedback on [-2, 2] (very negative .. very positive, the paper's scale).
///
/// Safe to share between threads; each call runs the encoder on the scorer's own thread pool
/// (one thread unless [`SentimentScorer::set_threads`] says otherwise).
#[derive(Debug)]
pub struct SentimentScorer {
    encoder: Encoder,
    head: SentimentHead,
}

impl SentimentScorer {
    /// Loads the encoder in `encoder_dir` and the head file at `head_path`, refusing a head
    /// that was trained on another encoder.
    pub fn load(encoder_dir: &Path, head_path: &Path) -> Result<Self> {
        let head = SentimentHead::read(head_path)?;
        Self::with_head(encoder_dir, head, head_path)
    }

    /// Loads the encoder in `encoder_dir` and pairs it with `head`; `origin` names the head
    /// in errors.
    pub fn with_head(encoder_dir: &Path, head: SentimentHead, origin: &Path) -> Result<Self> {
        let encoder = Encoder::load(encoder_dir)?;
        head.check_encoder(encoder.identity(), origin, encoder_dir)?;
        Ok(Self { encoder, head })
    }

    /// The lab's own model in [`ModelsDir::lab_sentiment_dir`] when that folder has a
    /// `head.json`; otherwise the installed encoder, checked against the manifest, with the
    /// head shipped in `assets/sentiment/head.json`.
    pub fn installed(models: &ModelsDir) -> Result<Self> {
        let own = models.lab_sentiment_dir();
        let own_head = own.join("head.json");
        if own_head.is_file() {
            return Self::load(&own, &own_head);
        }
        for file in ["config.json", "model.safetensors", "tokenizer.json"] {
            tamer_models::manifest::check_file(models, &models.encoder_dir().join(file)).map_err(
                |d| SentimentError::ModelCorrupt {
                    path: d.path,
                    reason: d.reason,
                },
            )?;
        }
        Self::with_head(
            &models.encoder_dir(),
            SentimentHead::bundled()?,
            Path::new(SentimentHead::BUNDLED_PATH),
        )
    }

    /// Runs the encoder on `threads` threads.
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        self.encoder.set_threads(threads)
    }

    /// The feedback value of one utterance, clamped to [-2, 2].
    pub fn score(&self, text: &str) -> Result<f64> {
        let pooled = self.encoder.embed(text, self.head.pooling)?;
        Ok(self.head.score(&pooled))
    }

    /// Whether the text has any word the model can read ([`Encoder::known_tokens`]): an
    /// empty text, or one of emoji or symbols only, gives no verdict.
    pub fn has_words(&self, text: &str) -> Result<bool> {
        Ok(self.encoder.known_tokens(text)? > 0)
    }

    /// Feedback values of several utterances in one encoder call.
    pub fn score_batch(&self, texts: &[&str]) -> Result<Vec<f64>> {
        let pooled = self.encoder.embed_batch(texts, self.head.pooling)?;
        Ok(pooled
            .iter()
            .map(|vector| self.head.score(vector))
            .collect())
    }

    /// The head in use.
    pub fn head(&self) -> &SentimentHead {
        &self.head
    }

    /// The encoder in use.
    pub fn encoder(&self) -> &Encoder {
        &self.encoder
    }
}
