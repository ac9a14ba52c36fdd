//! MountainCar steps per second on one core (target: at least 50 million/s;
//! Gymnasium's Python implementation manages about 77 thousand here).
//!
//! One environment is latency-bound: each step's `cos(3 * position)` needs the previous
//! step's position, so a single trajectory cannot go faster than the chain of libm `cos`
//! plus a few adds (about 30 ns on this 2 GHz EPYC). Independent trajectories (a sweep over
//! seeds or policies) overlap in the CPU: `batch/N` steps a `MountainCarBatch` of N cars,
//! each bit-identical to its own single run, and counts every car's step.
//!
//! `cargo bench -p tamer-env --bench env_steps`
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use tamer_env::{Environment, MountainCar, MountainCarBatch, MountainCarConfig, MountainCarState};

const STEPS: u64 = 10_000;

fn mountain_car(c: &mut Criterion) {
    let mut group = c.benchmark_group("mountain_car");
    group.throughput(Throughput::Elements(STEPS));
    let mut env = MountainCar::default();
    group.bench_function("step_unchecked", |b| {
        b.iter(|| {
            env.reset(0, None).unwrap();
            for i in 0..STEPS {
                black_box(env.step_unchecked(black_box((i % 3) as usize)));
            }
        })
    });
    let mut boxed: Box<dyn Environment> = Box::new(MountainCar::default());
    group.bench_function("step_via_trait_object", |b| {
        b.iter(|| {
            boxed.reset(0, None).unwrap();
            for i in 0..STEPS {
                black_box(boxed.step(black_box((i % 3) as usize)).unwrap());
            }
        })
    });
    let mut state = MountainCarState {
        position: -0.5,
        velocity: 0.0,
    };
    group.bench_function("state_next", |b| {
        b.iter(|| {
            for i in 0..STEPS {
                (state, _) = black_box(state.next(black_box((i % 3) as usize)));
            }
        })
    });
    group.finish();

    let mut group = c.benchmark_group("mountain_car_batch");
    for lanes in [8usize, 64, 1024] {
        group.throughput(Throughput::Elements(STEPS));
        let config = MountainCarConfig {
            max_episode_steps: u32::MAX,
            ..MountainCarConfig::default()
        };
        let mut batch = MountainCarBatch::new(config, lanes).unwrap();
        let patterns: Vec<Vec<usize>> = (0..3)
            .map(|shift| (0..lanes).map(|lane| (lane + shift) % 3).collect())
            .collect();
        group.bench_function(format!("{lanes}_lanes"), |b| {
            b.iter(|| {
                for i in 0..STEPS as usize / lanes {
                    batch.step(black_box(&patterns[i % 3]));
                }
                // Cycling the actions never reaches the flag, so every lane ran every step.
                assert!(batch.status().iter().all(|s| !s.done()));
            })
        });
    }
    group.finish();
    // The floor under every figure above: libm's cos alone on MountainCar's range of 3 * x,
    // 10,240 independent calls per iteration (about 13 ns each here).
    let xs: Vec<f64> = (0..1024).map(|i| -3.6 + 5.4 * i as f64 / 1024.0).collect();
    c.bench_function("libm_cos_x10240", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for _ in 0..10 {
                for &x in black_box(&xs) {
                    acc += x.cos();
                }
            }
            acc
        })
    });
}

criterion_group!(benches, mountain_car);
criterion_main!(benches);
