//! MountainCar steps per second on one core (target: at least 50 million/s;
//! Gymnasium's Python implementation manages about 77 thousand here).
//!
//! One environment is latency-bound: each step's `cos(3 * position)` needs the previous
//! step's position, so a single trajectory cannot go faster than the chain of libm `cos`
//! plus a few adds (about 25 ns on this 2 GHz EPYC). Independent trajectories (a sweep over
//! seeds, the oracle's value-iteration grid) overlap in the CPU; `independent_x8` measures
//! that case: eight cars stepped side by side, each bit-identical to its own single run.
//!
//! `cargo bench -p tamer-env --bench env_steps`
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use tamer_env::{Environment, MountainCar, MountainCarState};

const STEPS: u64 = 10_000;
/// Independent cars per step of `independent_x8`.
const LANES: usize = 8;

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
    let mut lanes = [MountainCarState {
        position: -0.5,
        velocity: 0.0,
    }; LANES];
    for (i, lane) in lanes.iter_mut().enumerate() {
        lane.position = -0.6 + 0.02 * i as f64;
    }
    group.bench_function("independent_x8", |b| {
        b.iter(|| {
            for i in 0..STEPS / LANES as u64 {
                for (lane, state) in lanes.iter_mut().enumerate() {
                    (*state, _) = state.next(black_box((i as usize + lane) % 3));
                }
                black_box(&lanes);
            }
        })
    });
    group.finish();
}

criterion_group!(benches, mountain_car);
criterion_main!(benches);
