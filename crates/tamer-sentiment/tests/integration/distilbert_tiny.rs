//! The DistilBERT path (the paper's encoder) on a tiny checkpoint this test writes itself:
//! a `config.json`, a `model.safetensors` laid out as `DistilBertForSequenceClassification`
//! saves it, and a `tokenizer.json` that pads to 16 and truncates at 4 (both must be undone).
use std::collections::HashMap;
use std::path::Path;

use candle_core::{Device, Tensor};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tamer_models::ModelsDir;
use tamer_sentiment::data::{LabelledSet, Sentence, TEACHER_SET};
use tamer_sentiment::head::{Calibration, HEAD_FORMAT, TrainingRecord};
use tamer_sentiment::{Encoder, Pooling, SentimentHead, SentimentScorer, TrainConfig, train};

const DIM: usize = 8;
const HIDDEN: usize = 16;
const LAYERS: usize = 2;
const POSITIONS: usize = 32;
const VOCAB: [&str; 12] = [
    "[PAD]", "[UNK]", "[CLS]", "[SEP]", "good", "job", "no", "wrong", "way", "perfect", "!", ",",
];

fn token(word: &str) -> usize {
    VOCAB.iter().position(|w| *w == word).unwrap()
}

fn tokenizer_json() -> String {
    let vocab: serde_json::Map<String, serde_json::Value> = VOCAB
        .iter()
        .enumerate()
        .map(|(i, w)| (w.to_string(), serde_json::json!(i)))
        .collect();
    serde_json::json!({
        "version": "1.0",
        "truncation": {"direction": "Right", "max_length": 4, "strategy": "LongestFirst", "stride": 0},
        "padding": {"strategy": {"Fixed": 16}, "direction": "Right", "pad_to_multiple_of": null,
                    "pad_id": 0, "pad_type_id": 0, "pad_token": "[PAD]"},
        "added_tokens": [],
        "normalizer": {"type": "BertNormalizer", "clean_text": true, "handle_chinese_chars": true,
                       "strip_accents": null, "lowercase": true},
        "pre_tokenizer": {"type": "BertPreTokenizer"},
        "post_processor": {"type": "TemplateProcessing",
            "single": [{"SpecialToken": {"id": "[CLS]", "type_id": 0}},
                       {"Sequence": {"id": "A", "type_id": 0}},
                       {"SpecialToken": {"id": "[SEP]", "type_id": 0}}],
            "pair": [{"SpecialToken": {"id": "[CLS]", "type_id": 0}},
                     {"Sequence": {"id": "A", "type_id": 0}},
                     {"SpecialToken": {"id": "[SEP]", "type_id": 0}},
                     {"Sequence": {"id": "B", "type_id": 1}},
                     {"SpecialToken": {"id": "[SEP]", "type_id": 1}}],
            "special_tokens": {
                "[CLS]": {"id": "[CLS]", "ids": [2], "tokens": ["[CLS]"]},
                "[SEP]": {"id": "[SEP]", "ids": [3], "tokens": ["[SEP]"]}}},
        "decoder": {"type": "WordPiece", "prefix": "##", "cleanup": true},
        "model": {"type": "WordPiece", "unk_token": "[UNK]", "continuing_subword_prefix": "##",
                  "max_input_chars_per_word": 100, "vocab": vocab}
    })
    .to_string()
}

/// Values of one tensor: seeded uniform in [-scale, scale], or a constant.
enum Fill {
    Random(f32),
    Constant(f32),
}

/// Writes the checkpoint. With `attention_and_ffn_zero`, every attention and feed-forward
/// weight and bias is zero, so each block reduces to two layer norms of its input and the
/// output can be computed by hand.
fn write_checkpoint(
    dir: &Path,
    seed: u64,
    attention_and_ffn_zero: bool,
) -> HashMap<String, Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut tensors: Vec<(String, Vec<usize>, Fill)> = vec![
        (
            "embeddings.word_embeddings.weight".into(),
            vec![VOCAB.len(), DIM],
            Fill::Random(1.0),
        ),
        (
            "embeddings.position_embeddings.weight".into(),
            vec![POSITIONS, DIM],
            Fill::Random(1.0),
        ),
        (
            "embeddings.LayerNorm.weight".into(),
            vec![DIM],
            Fill::Constant(1.0),
        ),
        (
            "embeddings.LayerNorm.bias".into(),
            vec![DIM],
            Fill::Constant(0.0),
        ),
    ];
    let inner: fn() -> Fill = if attention_and_ffn_zero {
        || Fill::Constant(0.0)
    } else {
        || Fill::Random(0.5)
    };
    for layer in 0..LAYERS {
        let p = format!("transformer.layer.{layer}");
        for lin in ["q_lin", "k_lin", "v_lin", "out_lin"] {
            tensors.push((
                format!("{p}.attention.{lin}.weight"),
                vec![DIM, DIM],
                inner(),
            ));
            tensors.push((format!("{p}.attention.{lin}.bias"), vec![DIM], inner()));
        }
        tensors.push((format!("{p}.ffn.lin1.weight"), vec![HIDDEN, DIM], inner()));
        tensors.push((format!("{p}.ffn.lin1.bias"), vec![HIDDEN], inner()));
        tensors.push((format!("{p}.ffn.lin2.weight"), vec![DIM, HIDDEN], inner()));
        tensors.push((format!("{p}.ffn.lin2.bias"), vec![DIM], inner()));
        for norm in ["sa_layer_norm", "output_layer_norm"] {
            tensors.push((format!("{p}.{norm}.weight"), vec![DIM], Fill::Constant(1.0)));
            tensors.push((format!("{p}.{norm}.bias"), vec![DIM], Fill::Constant(0.0)));
        }
    }
    let mut values = HashMap::new();
    let mut saved = HashMap::new();
    for (name, shape, fill) in tensors {
        let n: usize = shape.iter().product();
        let data: Vec<f32> = match fill {
            Fill::Random(scale) => (0..n).map(|_| rng.random_range(-scale..scale)).collect(),
            Fill::Constant(value) => vec![value; n],
        };
        let tensor = Tensor::from_vec(data.clone(), shape, &Device::Cpu).unwrap();
        // Saved the way DistilBertForSequenceClassification is, under `distilbert.`.
        saved.insert(format!("distilbert.{name}"), tensor);
        values.insert(name, data);
    }
    // The classification layers a fine-tuned checkpoint carries; the encoder must ignore them.
    saved.insert(
        "pre_classifier.weight".into(),
        Tensor::zeros((DIM, DIM), candle_core::DType::F32, &Device::Cpu).unwrap(),
    );
    saved.insert(
        "classifier.weight".into(),
        Tensor::zeros((2, DIM), candle_core::DType::F32, &Device::Cpu).unwrap(),
    );
    candle_core::safetensors::save(&saved, dir.join("model.safetensors")).unwrap();
    let config = serde_json::json!({
        "model_type": "distilbert", "architectures": ["DistilBertForSequenceClassification"],
        "vocab_size": VOCAB.len(), "dim": DIM, "n_layers": LAYERS, "n_heads": 2,
        "hidden_dim": HIDDEN, "activation": "gelu", "max_position_embeddings": POSITIONS,
        "initializer_range": 0.02, "pad_token_id": 0, "dropout": 0.1
    });
    std::fs::write(dir.join("config.json"), config.to_string()).unwrap();
    std::fs::write(dir.join("tokenizer.json"), tokenizer_json()).unwrap();
    values
}

fn layer_norm(x: &[f64]) -> Vec<f64> {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    x.iter()
        .map(|v| (v - mean) / (var + 1e-12).sqrt())
        .collect()
}

#[test]
fn pooled_vectors_match_a_hand_computed_forward_pass() {
    let dir = tempfile::tempdir().unwrap();
    let values = write_checkpoint(dir.path(), 1, true);
    let encoder = Encoder::load(dir.path()).unwrap();
    assert_eq!(encoder.identity().model_type, "distilbert");
    assert_eq!(encoder.identity().hidden_size, DIM);
    assert_eq!(encoder.checkpoint_pooling(), Pooling::Cls);

    // Seven tokens: longer than the file's truncation (4), shorter than its padding (16).
    let text = "Good job, no wrong way!";
    let ids = [
        "[CLS]", "good", "job", ",", "no", "wrong", "way", "!", "[SEP]",
    ]
    .map(token);
    let word = &values["embeddings.word_embeddings.weight"];
    let position = &values["embeddings.position_embeddings.weight"];
    // Zero attention and feed-forward leave x -> LN(LN(x)) per block, and LN is idempotent:
    // each token's output is LN(word + position).
    let tokens: Vec<Vec<f64>> = ids
        .iter()
        .enumerate()
        .map(|(p, &t)| {
            let sum: Vec<f64> = (0..DIM)
                .map(|d| f64::from(word[t * DIM + d]) + f64::from(position[p * DIM + d]))
                .collect();
            layer_norm(&sum)
        })
        .collect();
    let mean: Vec<f64> = (0..DIM)
        .map(|d| tokens.iter().map(|v| v[d]).sum::<f64>() / tokens.len() as f64)
        .collect();

    let got_mean = encoder.embed(text, Pooling::Mean).unwrap();
    let got_cls = encoder.embed(text, Pooling::Cls).unwrap();
    for (d, (got, want)) in got_mean.iter().zip(&mean).enumerate() {
        assert!(
            (f64::from(*got) - want).abs() < 1e-4,
            "mean dim {d}: {got_mean:?} vs {mean:?}"
        );
    }
    for (d, (got, want)) in got_cls.iter().zip(&tokens[0]).enumerate() {
        assert!((f64::from(*got) - want).abs() < 1e-4, "cls dim {d}");
    }
}

#[test]
fn batched_rows_equal_single_sentences() {
    // Random attention weights: a padded batch only matches single runs if the padding is
    // hidden from attention, i.e. if the mask reaches candle's DistilBERT as 1 = hide.
    let dir = tempfile::tempdir().unwrap();
    write_checkpoint(dir.path(), 2, false);
    let encoder = Encoder::load(dir.path()).unwrap();
    let texts = [
        "perfect!",
        "no, wrong way",
        "good job, good job, perfect",
        "no",
    ];
    for pooling in [Pooling::Mean, Pooling::Cls] {
        let batch = encoder.embed_batch(&texts, pooling).unwrap();
        for (text, row) in texts.iter().zip(&batch) {
            let single = encoder.embed(text, pooling).unwrap();
            assert!(single.iter().all(|v| v.is_finite()), "{text}: {single:?}");
            let gap = single
                .iter()
                .zip(row)
                .map(|(a, b)| (a - b).abs())
                .fold(0f32, f32::max);
            assert!(
                gap < 1e-5,
                "{pooling:?} {text}: batch differs from single by {gap}"
            );
        }
        // Different sentences give different vectors (the model is not degenerate).
        assert!((batch[0][0] - batch[1][0]).abs() > 1e-4);
    }
}

#[test]
fn scorer_applies_the_head_and_refuses_one_for_another_encoder() {
    let dir = tempfile::tempdir().unwrap();
    write_checkpoint(dir.path(), 3, false);
    let encoder = Encoder::load(dir.path()).unwrap();
    let weights: Vec<f64> = (0..DIM).map(|d| d as f64 / 4.0 - 1.0).collect();
    let head = SentimentHead {
        format: HEAD_FORMAT,
        encoder: encoder.identity().clone(),
        pooling: Pooling::Cls,
        l2_normalize: true,
        weights: weights.clone(),
        bias: 0.1,
        calibration: Calibration {
            scale: 1.5,
            offset: -0.2,
        },
        training: TrainingRecord {
            command: "hand-made".into(),
            ridge_lambda: 0.0,
            teacher_weight: 0.0,
            seed: 0,
            test_fraction: 0.0,
            max_per_set: None,
            evaluation: Vec::new(),
        },
    };
    let head_path = dir.path().join("head.json");
    head.write(&head_path).unwrap();
    let scorer = SentimentScorer::load(dir.path(), &head_path).unwrap();

    let pooled = encoder.embed("good job", Pooling::Cls).unwrap();
    let norm = pooled
        .iter()
        .map(|v| f64::from(*v).powi(2))
        .sum::<f64>()
        .sqrt();
    let raw: f64 = 0.1
        + weights
            .iter()
            .zip(&pooled)
            .map(|(w, v)| w * f64::from(*v) / norm)
            .sum::<f64>();
    let expected = (1.5 * raw - 0.2).clamp(-2.0, 2.0);
    let got = scorer.score("good job").unwrap();
    assert!((got - expected).abs() < 1e-5, "{got} vs {expected}");
    let batch = scorer.score_batch(&["good job", "no, wrong way"]).unwrap();
    assert!((batch[0] - got).abs() < 1e-5);

    // Same shapes, different weights: the head must refuse this checkpoint.
    let other = tempfile::tempdir().unwrap();
    write_checkpoint(other.path(), 4, false);
    let error = SentimentScorer::load(other.path(), &head_path)
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("was trained for encoder distilbert"),
        "{error}"
    );
}

/// Sentences over the tiny vocabulary, labelled by their positive minus negative words.
fn labelled(name: &str, phrases: &[&str]) -> LabelledSet {
    let sentences = phrases
        .iter()
        .map(|text| {
            let words: Vec<&str> = text.split_whitespace().collect();
            let positive = words
                .iter()
                .filter(|w| ["good", "perfect"].contains(w))
                .count();
            let negative = words.iter().filter(|w| ["no", "wrong"].contains(w)).count();
            Sentence {
                text: (*text).to_owned(),
                label: (positive as f64 - negative as f64).clamp(-2.0, 2.0),
            }
        })
        .collect();
    LabelledSet {
        name: name.to_owned(),
        sentences,
    }
}

#[test]
fn a_head_trained_on_a_distilbert_checkpoint_is_what_every_command_scores_with() {
    // The layout a lab with the paper's DistilBERT uses: checkpoint and head in
    // <models>/sentiment, no installed encoder at all.
    let models = tempfile::tempdir().unwrap();
    let dir = ModelsDir::at(models.path());
    let own = dir.lab_sentiment_dir();
    std::fs::create_dir_all(&own).unwrap();
    write_checkpoint(&own, 5, false);
    let encoder = Encoder::load(&own).unwrap();
    let words = ["good", "job", "no", "wrong", "way", "perfect", "!", ","];
    let phrases: Vec<String> = (0..words.len())
        .flat_map(|i| (0..words.len()).map(move |j| format!("{} {}", words[i], words[j])))
        .collect();
    let phrases: Vec<&str> = phrases.iter().map(String::as_str).collect();
    let sets = [
        labelled("rated", &phrases),
        labelled(TEACHER_SET, &phrases[..24]),
    ];
    let config = TrainConfig {
        lambdas: vec![1e-3, 1e-1],
        progress: false,
        command: "test".into(),
        ..TrainConfig::default()
    };
    let head = train(&encoder, &sets, &config).unwrap();
    assert_eq!(&head.encoder, encoder.identity());
    assert_eq!(
        head.pooling,
        Pooling::Cls,
        "DistilBERT pools its [CLS] token"
    );
    assert!(config.lambdas.contains(&head.training.ridge_lambda));
    let measured: Vec<&str> = head
        .training
        .evaluation
        .iter()
        .map(|m| m.set.as_str())
        .collect();
    assert!(
        measured.contains(&"rated") && measured.contains(&TEACHER_SET),
        "{measured:?}"
    );
    // Ridge with an unpenalised bias never fits its weighted training rows worse than
    // their weighted mean: the encoder's vectors carry the labels through the head.
    let mut rows = Vec::new();
    for set in &sets {
        let weight = if set.name == TEACHER_SET {
            config.teacher_weight
        } else {
            1.0
        };
        let split =
            tamer_sentiment::data::split(set.sentences.len(), config.test_fraction, config.seed);
        for &i in &split.train {
            let sentence = &set.sentences[i];
            let raw = head.raw(&encoder.embed(&sentence.text, Pooling::Cls).unwrap());
            rows.push((weight, sentence.label, raw));
        }
    }
    let total: f64 = rows.iter().map(|r| r.0).sum();
    let mean = rows.iter().map(|r| r.0 * r.1).sum::<f64>() / total;
    let fitted: f64 = rows.iter().map(|(w, y, raw)| w * (raw - y).powi(2)).sum();
    let flat: f64 = rows.iter().map(|(w, y, _)| w * (mean - y).powi(2)).sum();
    assert!(fitted < flat, "fitted {fitted} vs mean {flat}");

    head.write(&own.join("head.json")).unwrap();
    let scorer = SentimentScorer::installed(&dir).unwrap();
    for text in ["good job", "no , wrong way", "perfect !"] {
        let want = head.score(&encoder.embed(text, Pooling::Cls).unwrap());
        let got = scorer.score(text).unwrap();
        assert!((got - want).abs() < 1e-6, "{text}: {got} vs {want}");
    }
}

#[test]
fn missing_or_corrupt_checkpoints_say_how_to_fix_them() {
    let dir = tempfile::tempdir().unwrap();
    let error = Encoder::load(dir.path()).unwrap_err().to_string();
    assert!(error.contains("config.json is missing"), "{error}");
    assert!(error.contains("tamer-lab models install"), "{error}");

    write_checkpoint(dir.path(), 5, false);
    let weights = dir.path().join("model.safetensors");
    let bytes = std::fs::read(&weights).unwrap();
    std::fs::write(&weights, &bytes[..bytes.len() / 2]).unwrap();
    let error = Encoder::load(dir.path()).unwrap_err().to_string();
    assert!(
        error.contains("model.safetensors is unreadable or corrupt"),
        "{error}"
    );
    assert!(error.contains("tamer-lab models install"), "{error}");
}
