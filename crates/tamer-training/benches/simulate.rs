//! One simulated MountainCar seed, as `tamer-lab simulate` runs it: 10 practice episodes
//! (which fit the credit window to the teacher), 20 training episodes of the nlp condition
//! with the expert speaking, 100 greedy evaluation episodes; the phrases scored by the
//! installed sentiment model (`tamer-lab models install`), each distinct phrase once.
use criterion::{Criterion, criterion_group, criterion_main};
use std::collections::HashMap;
use tamer_env::EnvKind;
use tamer_learner::Condition;
use tamer_models::ModelsDir;
use tamer_teacher::{PersonModel, SentimentScorer, oracle_for};
use tamer_training::simulation::{SimulationConfig, run_seed};
use tamer_training::{ModelledSpeech, SpeechSeam, SpeechTiming};

/// The sentiment model, remembering each phrase's score.
struct Model(tamer_sentiment::SentimentScorer, HashMap<String, f64>);

impl SentimentScorer for Model {
    fn score(&mut self, text: &str) -> Result<f64, String> {
        if let Some(&s) = self.1.get(text) {
            return Ok(s);
        }
        let s = self.0.score(text).map_err(|e| e.to_string())?;
        self.1.insert(text.to_owned(), s);
        Ok(s)
    }
}

fn bench(c: &mut Criterion) {
    // What `tamer-lab` does first thing in `main`, before any other thread starts.
    // SAFETY: criterion has started no thread yet.
    unsafe { tamer_learner::prepare_process_for_small_networks(1) };
    let oracle = oracle_for(EnvKind::MountainCar);
    let config =
        SimulationConfig::preset(EnvKind::MountainCar, Condition::Nlp, PersonModel::expert());
    let models = ModelsDir::resolve(None);
    let timing = SpeechTiming {
        onset_report_seconds: 0.1,
        close_seconds: 0.5,
        pause_report_seconds: Some(0.1),
        scoring_seconds: 0.2,
        turn_end_seconds: Some(0.3),
    };
    let mut seam = || -> Result<Box<dyn SpeechSeam + Send>, String> {
        let scorer = tamer_sentiment::SentimentScorer::installed(&models)
            .map_err(|e| format!("{e} (run `tamer-lab models install`)"))?;
        Ok(Box::new(ModelledSpeech::new(
            Model(scorer, HashMap::new()),
            timing,
        )))
    };
    let mut group = c.benchmark_group("simulate");
    group.sample_size(10);
    group.bench_function(
        "mountain-car nlp expert, sentiment model: 10 practice + 20 train + 100 eval episodes",
        |b| b.iter(|| run_seed(&config, oracle.clone(), 0, &mut seam, &mut || {}).unwrap()),
    );
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
