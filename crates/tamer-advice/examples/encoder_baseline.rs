//! The alternative the grammar was chosen over, measured: read advice with the installed
//! sentence encoder instead, by the nearest labelled prototype (cosine similarity of mean-pooled
//! embeddings). Prototypes: each action's synonyms from `assets/advice/<env>.json`, and as
//! "no advice" its judging phrases and the simulated teacher's verdicts. Prints the held-out
//! accuracy of both readers and how alike the encoder finds "go left" and "go right".
//!
//! `cargo run --release -p tamer-advice --example encoder_baseline` (needs `tamer-lab models install`)
use std::path::Path;
use tamer_advice::{AdviceVocabulary, read_labelled, score_labelled};
use tamer_env::EnvKind;
use tamer_models::ModelsDir;
use tamer_sentiment::{Encoder, Pooling};

fn cosine(a: &[f32], b: &[f32]) -> f32 {
    let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let norm = |v: &[f32]| v.iter().map(|x| x * x).sum::<f32>().sqrt();
    dot / (norm(a) * norm(b))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let encoder = Encoder::load(&ModelsDir::resolve(None).encoder_dir())?;
    let pair = encoder.embed_batch(&["go left", "go right"], Pooling::Mean)?;
    println!(
        "cosine(\"go left\", \"go right\") = {:.3}",
        cosine(&pair[0], &pair[1])
    );
    let bank: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
        repo.join("crates/tamer-teacher/phrases.json"),
    )?)?;
    let verdicts: Vec<String> = (bank["phrases"].as_array().unwrap().iter())
        .filter(|p| p.get("advice").is_none())
        .map(|p| p["text"].as_str().unwrap().to_owned())
        .collect();
    println!("env           reader    advice understood    no advice read as none");
    for env in EnvKind::ALL {
        let file: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
            repo.join(format!("assets/advice/{env}.json")),
        )?)?;
        let mut prototypes: Vec<(String, Option<String>)> = Vec::new();
        for action in file["actions"].as_array().unwrap() {
            let name = action["action"].as_str().unwrap();
            for list in ["synonyms", "weak"] {
                for s in action[list].as_array().unwrap() {
                    prototypes.push((s.as_str().unwrap().to_owned(), Some(name.to_owned())));
                }
            }
        }
        for s in file["not_advice"].as_array().unwrap() {
            prototypes.push((s.as_str().unwrap().to_owned(), None));
        }
        prototypes.extend(verdicts.iter().map(|v| (v.clone(), None)));
        let texts: Vec<&str> = prototypes.iter().map(|(t, _)| t.as_str()).collect();
        let vectors = encoder.embed_batch(&texts, Pooling::Mean)?;
        let set = read_labelled(&repo.join(format!("assets/advice/heldout/{env}.tsv")))?;
        let (mut advice, mut none) = ((0, 0), (0, 0));
        for phrase in &set {
            let v = encoder.embed(&phrase.text, Pooling::Mean)?;
            let nearest = (vectors.iter().enumerate())
                .max_by(|a, b| cosine(a.1, &v).total_cmp(&cosine(b.1, &v)))
                .map(|(i, _)| &prototypes[i].1)
                .unwrap();
            let counts = if phrase.action.is_some() {
                &mut advice
            } else {
                &mut none
            };
            counts.0 += 1;
            counts.1 += usize::from(*nearest == phrase.action);
        }
        let share =
            |(n, k): (usize, usize)| format!("{k}/{n} ({:.1}%)", 100.0 * k as f64 / n as f64);
        println!(
            "{:<13} encoder   {:<20} {}",
            env.id(),
            share(advice),
            share(none)
        );
        let grammar = score_labelled(&AdviceVocabulary::builtin(env), &set)?;
        println!(
            "{:<13} grammar   {:<20} {}",
            env.id(),
            share((grammar.advice.0, grammar.advice.1)),
            share((grammar.none.0, grammar.none.1))
        );
    }
    Ok(())
}
