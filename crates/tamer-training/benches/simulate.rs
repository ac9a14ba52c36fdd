//! One seed of `tamer-lab simulate` for MountainCar: 10 practice episodes (which fit the
//! credit window to the teacher), 20 training episodes with the expert teacher (nlp
//! learner, spoken feedback) plus 100 greedy evaluation episodes. The target
//! is under 10 s per seed. Before timing, it prints each seed's outcome for 10 seeds.
use criterion::{Criterion, criterion_group, criterion_main};
use tamer_env::EnvKind;
use tamer_learner::Condition;
use tamer_teacher::PersonModel;
use tamer_teacher::simulation::{Modality, SimulationConfig, oracle_for, run_seed};

fn bench(c: &mut Criterion) {
    let oracle = oracle_for(EnvKind::MountainCar).unwrap();
    let config = SimulationConfig {
        env: EnvKind::MountainCar,
        learner: Condition::Nlp.learner_preset(EnvKind::MountainCar),
        person: PersonModel::expert(),
        modality: Modality::Speech,
        practice_episodes: 10,
        train_episodes: 20,
        eval_episodes: 100,
        curve_episodes: 0,
        step_seconds: 0.1,
        seconds_per_word: 0.35,
        pauses: None,
    };
    let mut solved = 0;
    for seed in 0..10 {
        let r = run_seed(&config, oracle.clone(), seed, &mut || {}).unwrap();
        solved += usize::from(r.solved);
        eprintln!(
            "seed {seed}: eval mean {:.1} +- {:.1}, feedback events {}, solved {}, {:.2} s",
            r.eval.mean_return, r.eval.std_return, r.feedback_events, r.solved, r.wall_seconds
        );
    }
    eprintln!("solved {solved}/10");
    let mut group = c.benchmark_group("simulate");
    group.sample_size(10);
    group.bench_function(
        "mountain-car nlp expert: 20 train + 100 eval episodes",
        |b| b.iter(|| run_seed(&config, oracle.clone(), 0, &mut || {}).unwrap()),
    );
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
