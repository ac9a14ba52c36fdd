//! The frozen sentence encoder: a BERT or DistilBERT checkpoint read from one directory.
//!
//! A checkpoint directory holds `config.json`, `model.safetensors` and `tokenizer.json`, the
//! layout the Hugging Face libraries write. `config.json`'s `model_type` picks the network:
//! `"distilbert"` is the paper's model (Section III-a), `"bert"` is what `tamer-lab models
//! install` provides (all-MiniLM-L6-v2, the only encoder any package registry ships).
//!
//! The encoder is never trained here; [`Encoder::embed_batch`] turns sentences into pooled
//! vectors that the linear head in [`crate::head`] maps to a score.
use std::path::{Path, PathBuf};

use candle_core::{D, DType, Device, IndexOp, Tensor};
use candle_nn::VarBuilder;
use candle_transformers::models::{bert, distilbert};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use tokenizers::{Tokenizer, TruncationParams};

use crate::error::{Result, SentimentError, io_error};

/// The checkpoint's configuration file inside an encoder directory.
pub const CONFIG_FILE: &str = "config.json";
/// The checkpoint's weights inside an encoder directory.
pub const WEIGHTS_FILE: &str = "model.safetensors";
/// The checkpoint's tokenizer inside an encoder directory.
pub const TOKENIZER_FILE: &str = "tokenizer.json";
/// sentence-transformers' pooling config, used when present to pick the checkpoint's pooling.
pub const POOLING_CONFIG_FILE: &str = "1_Pooling/config.json";

/// How token vectors become one sentence vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Pooling {
    /// Average of the token vectors over the real (unpadded) tokens, `[CLS]` and `[SEP]`
    /// included, as sentence-transformers does.
    Mean,
    /// The first (`[CLS]`) token's vector, as `DistilBertForSequenceClassification` uses.
    Cls,
}

/// What a head must match: the network kind, its width and the exact weights.
///
/// The sha256 of `model.safetensors` is what makes a head refuse another checkpoint of the
/// same shape (a fine-tuned variant would give different embeddings).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EncoderIdentity {
    /// `config.json`'s `model_type`: `bert` or `distilbert`.
    pub model_type: String,
    /// Width of the pooled vector.
    pub hidden_size: usize,
    /// sha256 of `model.safetensors`, lower-case hex.
    pub weights_sha256: String,
}

impl std::fmt::Display for EncoderIdentity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} (hidden size {}, {WEIGHTS_FILE} sha256 {})",
            self.model_type, self.hidden_size, self.weights_sha256
        )
    }
}

/// The fields every supported `config.json` must have, read before the model-specific config.
#[derive(Debug, Deserialize)]
struct ConfigProbe {
    model_type: String,
    /// BERT's width.
    hidden_size: Option<usize>,
    /// DistilBERT's width.
    dim: Option<usize>,
    max_position_embeddings: usize,
    #[serde(default)]
    pad_token_id: u32,
}

/// sentence-transformers' `1_Pooling/config.json` (only the fields we use).
#[derive(Debug, Deserialize)]
struct PoolingConfig {
    #[serde(default)]
    pooling_mode_cls_token: bool,
    #[serde(default)]
    pooling_mode_mean_tokens: bool,
}

enum Network {
    Bert(bert::BertModel),
    DistilBert(distilbert::DistilBertModel),
}

/// A loaded encoder with its tokenizer and the thread pool its matrix products run on.
pub struct Encoder {
    network: Network,
    tokenizer: Tokenizer,
    identity: EncoderIdentity,
    checkpoint_pooling: Pooling,
    pad_id: u32,
    device: Device,
    pool: rayon::ThreadPool,
    threads: usize,
}

impl std::fmt::Debug for Encoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Encoder")
            .field("identity", &self.identity)
            .field("checkpoint_pooling", &self.checkpoint_pooling)
            .field("threads", &self.threads)
            .finish_non_exhaustive()
    }
}

impl Encoder {
    /// Loads the checkpoint in `dir` on the CPU, running on one thread (the fastest setting
    /// measured on a 2-core machine; change it with [`Encoder::set_threads`]).
    ///
    /// Every missing file is reported as [`SentimentError::ModelMissing`] and every unreadable
    /// one as [`SentimentError::ModelCorrupt`], both with the install hint.
    pub fn load(dir: &Path) -> Result<Self> {
        let config_path = existing(dir.join(CONFIG_FILE))?;
        let weights_path = existing(dir.join(WEIGHTS_FILE))?;
        let tokenizer_path = existing(dir.join(TOKENIZER_FILE))?;

        let config_text = std::fs::read_to_string(&config_path).map_err(io_error(&config_path))?;
        let probe: ConfigProbe =
            serde_json::from_str(&config_text).map_err(|e| corrupt(&config_path, e))?;

        let weights = std::fs::read(&weights_path).map_err(io_error(&weights_path))?;
        let weights_sha256 = hex(&Sha256::digest(&weights));
        let device = Device::Cpu;
        let vb = VarBuilder::from_buffered_safetensors(weights, DType::F32, &device)
            .map_err(|e| corrupt(&weights_path, e))?;

        let (network, hidden_size, default_pooling) = match probe.model_type.as_str() {
            "bert" => {
                let config: bert::Config =
                    serde_json::from_str(&config_text).map_err(|e| corrupt(&config_path, e))?;
                let model =
                    bert::BertModel::load(vb, &config).map_err(|e| corrupt(&weights_path, e))?;
                (Network::Bert(model), probe.hidden_size, Pooling::Mean)
            }
            "distilbert" => {
                let config: distilbert::Config =
                    serde_json::from_str(&config_text).map_err(|e| corrupt(&config_path, e))?;
                let model = distilbert::DistilBertModel::load(vb, &config)
                    .map_err(|e| corrupt(&weights_path, e))?;
                (Network::DistilBert(model), probe.dim, Pooling::Cls)
            }
            other => {
                return Err(corrupt(
                    &config_path,
                    format!("model_type {other:?} is neither \"bert\" nor \"distilbert\""),
                ));
            }
        };
        let hidden_size = hidden_size
            .ok_or_else(|| corrupt(&config_path, "the width (hidden_size or dim) is missing"))?;
        let checkpoint_pooling = read_pooling_config(dir)?.unwrap_or(default_pooling);

        let mut tokenizer =
            Tokenizer::from_file(&tokenizer_path).map_err(|e| corrupt(&tokenizer_path, e))?;
        // The shipped tokenizer.json pads every sentence to 128 tokens and cuts at 128; padding
        // would waste most of the time on short feedback, so both are replaced: no padding,
        // and truncation only at the checkpoint's position limit.
        tokenizer.with_padding(None);
        tokenizer
            .with_truncation(Some(TruncationParams {
                max_length: probe.max_position_embeddings,
                ..Default::default()
            }))
            .map_err(|e| corrupt(&tokenizer_path, e))?;

        Ok(Self {
            network,
            tokenizer,
            identity: EncoderIdentity {
                model_type: probe.model_type,
                hidden_size,
                weights_sha256,
            },
            checkpoint_pooling,
            pad_id: probe.pad_token_id,
            device,
            pool: thread_pool(1)?,
            threads: 1,
        })
    }

    /// Runs the encoder on `threads` threads from now on.
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        self.pool = thread_pool(threads)?;
        self.threads = threads.max(1);
        Ok(())
    }

    /// The number of threads the encoder runs on.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Which checkpoint this is, for matching heads against it.
    pub fn identity(&self) -> &EncoderIdentity {
        &self.identity
    }

    /// The pooling the checkpoint was built for: `1_Pooling/config.json` when the directory
    /// has one (sentence-transformers), else mean pooling for BERT (all-MiniLM-L6-v2 was
    /// trained with it; CLS regressed worse on it) and CLS for DistilBERT (the paper's
    /// classifier reads the first token, as `DistilBertForSequenceClassification` does).
    pub fn checkpoint_pooling(&self) -> Pooling {
        self.checkpoint_pooling
    }

    /// Embeds one sentence.
    pub fn embed(&self, text: &str, pooling: Pooling) -> Result<Vec<f32>> {
        let mut rows = self.embed_batch(&[text], pooling)?;
        Ok(rows.pop().expect("one row per sentence"))
    }

    /// How many of the text's tokens the vocabulary knows: neither special tokens nor the
    /// unknown token (`[UNK]`, what emoji and most symbols become). A text with none has
    /// nothing the model can read, and its score would be the head's bias, not a verdict.
    pub fn known_tokens(&self, text: &str) -> Result<usize> {
        let encoding = self.encode(text)?;
        let unknown = self.tokenizer.token_to_id("[UNK]");
        Ok(encoding
            .get_ids()
            .iter()
            .zip(encoding.get_special_tokens_mask())
            .filter(|&(&id, &special)| special == 0 && Some(id) != unknown)
            .count())
    }

    /// Embeds sentences together, padding them to the longest; padded positions are masked
    /// out of attention and pooling, so each row equals that sentence's [`Encoder::embed`].
    pub fn embed_batch(&self, texts: &[&str], pooling: Pooling) -> Result<Vec<Vec<f32>>> {
        if texts.is_empty() {
            return Ok(Vec::new());
        }
        self.pool.install(|| self.embed_batch_here(texts, pooling))
    }

    fn embed_batch_here(&self, texts: &[&str], pooling: Pooling) -> Result<Vec<Vec<f32>>> {
        let mut token_rows = Vec::with_capacity(texts.len());
        for text in texts {
            token_rows.push(self.encode(text)?.get_ids().to_vec());
        }
        let batch = texts.len();
        let width = token_rows.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let mut ids = Vec::with_capacity(batch * width);
        let mut attend = Vec::with_capacity(batch * width);
        for row in &token_rows {
            ids.extend_from_slice(row);
            ids.extend(std::iter::repeat_n(self.pad_id, width - row.len()));
            attend.extend(std::iter::repeat_n(1u8, row.len()));
            attend.extend(std::iter::repeat_n(0u8, width - row.len()));
        }
        let ids = Tensor::from_vec(ids, (batch, width), &self.device)?;
        let attend = Tensor::from_vec(attend, (batch, width), &self.device)?;

        let hidden = match &self.network {
            // candle's BERT takes Hugging Face's attention mask: 1 = attend.
            Network::Bert(model) => model.forward(&ids, &ids.zeros_like()?, Some(&attend))?,
            // candle's DistilBERT fills scores with -inf where its mask is non-zero: 1 = hide.
            Network::DistilBert(model) => {
                let hide = attend.ones_like()?.sub(&attend)?;
                model.forward(&ids, &hide.reshape((batch, 1, 1, width))?)?
            }
        };
        let pooled = match pooling {
            Pooling::Cls => hidden.i((.., 0, ..))?,
            Pooling::Mean => {
                let weights = attend.to_dtype(DType::F32)?.unsqueeze(D::Minus1)?;
                let sums = hidden.broadcast_mul(&weights)?.sum(1)?;
                sums.broadcast_div(&weights.sum(1)?)?
            }
        };
        Ok(pooled.to_vec2::<f32>()?)
    }

    /// The tokenizer's encoding of `text`, special tokens included.
    fn encode(&self, text: &str) -> Result<tokenizers::Encoding> {
        self.tokenizer
            .encode(text, true)
            .map_err(|e| SentimentError::Tokenize {
                text: text.to_owned(),
                reason: e.to_string(),
            })
    }

    /// Number of tokens a text becomes (special tokens included), for batching by length.
    pub fn token_count(&self, text: &str) -> Result<usize> {
        let encoding = self.encode(text)?;
        Ok(encoding.len())
    }
}

fn existing(path: PathBuf) -> Result<PathBuf> {
    if path.is_file() {
        Ok(path)
    } else {
        Err(SentimentError::ModelMissing { path })
    }
}

fn corrupt(path: &Path, reason: impl std::fmt::Display) -> SentimentError {
    SentimentError::ModelCorrupt {
        path: path.to_owned(),
        reason: reason.to_string(),
    }
}

fn read_pooling_config(dir: &Path) -> Result<Option<Pooling>> {
    let path = dir.join(POOLING_CONFIG_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(io_error(&path))?;
    let config: PoolingConfig = serde_json::from_str(&text).map_err(|e| corrupt(&path, e))?;
    match (
        config.pooling_mode_mean_tokens,
        config.pooling_mode_cls_token,
    ) {
        (true, false) => Ok(Some(Pooling::Mean)),
        (false, true) => Ok(Some(Pooling::Cls)),
        _ => Err(corrupt(
            &path,
            "exactly one of pooling_mode_mean_tokens and pooling_mode_cls_token must be true",
        )),
    }
}

fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .thread_name(|index| format!("sentiment-{index}"))
        .build()
        .map_err(|e| SentimentError::Threads {
            threads,
            reason: e.to_string(),
        })
}

/// Lower-case hex of a digest.
pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
