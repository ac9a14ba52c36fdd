//! The reach arm end to end, through the public interface only: a scripted policy
//! reaches every goal, random play keeps the arm sane, seeds repeat bit for bit,
//! bad input is refused.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tamer_env::{EnvError, Environment, PartShape, ReachArm, ReachConfig, ReachReward, Snapshot};

const HOLD: usize = 6;

/// Move along the axis with the largest gripper-to-goal error; hold within the radius.
fn greedy(observation: &[f64], radius: f64) -> usize {
    let error: Vec<f64> = (0..3)
        .map(|i| observation[6 + i] - observation[i])
        .collect();
    if error.iter().map(|e| e * e).sum::<f64>().sqrt() <= radius {
        return HOLD;
    }
    let axis = (0..3)
        .max_by(|&a, &b| error[a].abs().total_cmp(&error[b].abs()))
        .expect("three axes");
    2 * axis + usize::from(error[axis] < 0.0)
}

#[test]
fn a_greedy_policy_reaches_every_goal_of_100_seeded_episodes() {
    let mut env = ReachArm::default();
    let radius = env.config().success_radius;
    let mut worst = (0, 0);
    for seed in 0..100 {
        let mut observation = env.reset(seed, None).unwrap();
        let mut reached = None;
        for step in 1..=env.spec().max_episode_steps {
            let result = env.step(greedy(&observation, radius)).unwrap();
            observation = result.observation;
            if result.reward == 0.0 {
                reached = Some(step);
                break;
            }
        }
        let step = reached.unwrap_or_else(|| {
            panic!(
                "seed {seed}: goal {:?} not reached in 50 steps, gripper ended at {:?}",
                env.goal(),
                env.gripper()
            )
        });
        if step > worst.1 {
            worst = (seed, step);
        }
    }
    println!(
        "greedy policy: worst episode seed {} reached the goal at step {}",
        worst.0, worst.1
    );
    // The goal is at most 0.15 m from the start per axis, 3 steps of 0.05 m each:
    // 9 steps put the target on the farthest goal; one more for the arm to follow.
    assert!(worst.1 <= 10, "worst step count {}", worst.1);
}

#[test]
fn every_corner_of_the_goal_cube_is_reached() {
    // Each corner is 3 steps of 0.05 m along each axis from the start; the target
    // lands on it exactly and the physical gripper must settle within 1 cm.
    let mut env = ReachArm::default();
    let (low, high) = env.goal_cube();
    for corner in 0..8 {
        let goal: Vec<f64> = (0..3)
            .map(|i| {
                if corner >> i & 1 == 1 {
                    high[i]
                } else {
                    low[i]
                }
            })
            .collect();
        env.reset(0, Some(&goal)).unwrap();
        for axis in 0..3 {
            for _ in 0..3 {
                env.step(2 * axis + usize::from(corner >> axis & 1 == 0))
                    .unwrap();
            }
        }
        for _ in 0..10 {
            env.step(HOLD).unwrap();
        }
        let target = env.target();
        for i in 0..3 {
            assert!((target[i] - goal[i]).abs() < 1e-12, "corner {goal:?}");
        }
        assert!(
            env.distance() < 0.01,
            "corner {goal:?}: gripper settled at {:?}, {} m away",
            env.gripper(),
            env.distance()
        );
    }
}

#[test]
fn ten_thousand_random_steps_stay_finite_within_limits_and_in_the_workspace() {
    const LIMIT_TOLERANCE: f64 = 0.01; // rad past a joint limit (rapier's limits are soft)
    let mut env = ReachArm::default();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let (low, high) = ReachArm::workspace();
    let limits = ReachArm::joint_limits();
    let spec = env.spec().clone();
    let mut seed = 0;
    env.reset(seed, None).unwrap();
    let (mut worst_limit, mut top_speed) = (f64::NEG_INFINITY, 0.0_f64);
    for step in 0..10_000 {
        let result = env.step(rng.random_range(0..7)).unwrap();
        let observation = result.observation;
        assert!(
            observation.iter().all(|v| v.is_finite()),
            "step {step}: {observation:?}"
        );
        for i in 0..3 {
            assert!(
                (low[i]..=high[i]).contains(&observation[i]),
                "step {step}: gripper {:?} left the workspace",
                &observation[..3]
            );
        }
        for (i, (v, dim)) in observation.iter().zip(&spec.observation).enumerate() {
            assert!(
                (dim.min..=dim.max).contains(v),
                "step {step}: observation {i} ({}) = {v} outside [{}, {}]",
                dim.name,
                dim.min,
                dim.max
            );
        }
        top_speed = top_speed.max(observation[3..6].iter().fold(0.0, |m, v| m.max(v.abs())));
        for (q, [min, max]) in env.joint_angles().iter().zip(limits) {
            worst_limit = worst_limit.max(min - q).max(q - max);
        }
        if result.done() {
            seed += 1;
            env.reset(seed, None).unwrap();
        }
    }
    println!(
        "random play: worst joint-limit excess {worst_limit:.5} rad, top velocity component \
         {top_speed:.3} m/s, {seed} episodes"
    );
    assert!(worst_limit <= LIMIT_TOLERANCE, "limit excess {worst_limit}");
}

fn trajectory(env: &mut ReachArm, seed: u64, actions: &[usize]) -> Vec<u64> {
    let mut bits: Vec<u64> = env
        .reset(seed, None)
        .unwrap()
        .iter()
        .map(|v| v.to_bits())
        .collect();
    for &action in actions {
        let step = env.step(action).unwrap();
        bits.extend(step.observation.iter().map(|v| v.to_bits()));
        bits.push(step.reward.to_bits());
    }
    bits.extend(env.joint_angles().map(f64::to_bits));
    bits
}

#[test]
fn the_same_seed_and_actions_give_a_bit_identical_trajectory() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let actions: Vec<usize> = (0..50).map(|_| rng.random_range(0..7)).collect();
    let mut env = ReachArm::default();
    let first = trajectory(&mut env, 7, &actions);
    let other = trajectory(&mut env, 8, &actions);
    let again = trajectory(&mut env, 7, &actions);
    let fresh = trajectory(&mut ReachArm::default(), 7, &actions);
    assert_eq!(first, again, "a reset in between changed the trajectory");
    assert_eq!(first, fresh, "a new environment gave another trajectory");
    assert_ne!(first, other, "another seed gave the same trajectory");
}

#[test]
fn seeded_goals_fill_the_goal_cube_and_repeat() {
    let mut env = ReachArm::default();
    let (low, high) = env.goal_cube();
    let (mut seen_low, mut seen_high) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for seed in 0..200 {
        let observation = env.reset(seed, None).unwrap();
        let goal = env.goal();
        assert_eq!(&observation[6..9], &goal[..]);
        let gripper = env.gripper();
        for i in 0..3 {
            assert_eq!(observation[9 + i], goal[i] - gripper[i], "offset {i}");
            assert!(
                (low[i]..=high[i]).contains(&goal[i]),
                "seed {seed}: {goal:?}"
            );
            seen_low[i] = seen_low[i].min(goal[i]);
            seen_high[i] = seen_high[i].max(goal[i]);
        }
        env.reset(seed + 1000, None).unwrap();
        env.reset(seed, None).unwrap();
        assert_eq!(env.goal(), goal, "seed {seed} did not repeat");
    }
    // 200 uniform draws cover each axis of the 0.30 m cube to within 2 cm of its faces.
    for i in 0..3 {
        assert!(seen_low[i] < low[i] + 0.02 && seen_high[i] > high[i] - 0.02);
    }
}

#[test]
fn actions_move_the_target_by_one_step_and_the_box_clamps_it() {
    let mut env = ReachArm::default();
    env.reset(0, None).unwrap();
    let start = env.target();
    for action in 0..7 {
        env.reset(0, None).unwrap();
        env.step(action).unwrap();
        let direction = ReachArm::action_direction(action).unwrap();
        let norm: f64 = direction.iter().map(|d| d * d).sum::<f64>().sqrt();
        assert_eq!(norm, if action == HOLD { 0.0 } else { 1.0 });
        for i in 0..3 {
            assert!((env.target()[i] - (start[i] + 0.05 * direction[i])).abs() < 1e-12);
        }
    }
    assert_eq!(ReachArm::action_direction(7), None);
    // Twenty steps up from z = 0.25 stop at the target box's top, 0.50.
    env.reset(0, None).unwrap();
    for _ in 0..20 {
        env.step(4).unwrap();
    }
    assert!((env.target()[2] - 0.50).abs() < 1e-12, "{:?}", env.target());
    assert!(env.gripper()[2] < 0.55, "{:?}", env.gripper());
}

#[test]
fn the_spec_follows_the_shared_contract() {
    let env = ReachArm::default();
    let spec = env.spec();
    let names: Vec<_> = spec.actions.iter().map(|a| a.name).collect();
    assert_eq!(
        names,
        [
            "move_x_pos",
            "move_x_neg",
            "move_y_pos",
            "move_y_neg",
            "move_z_pos",
            "move_z_neg",
            "hold"
        ]
    );
    let dims: Vec<_> = spec.observation.iter().map(|d| d.name).collect();
    assert_eq!(
        dims,
        [
            "gripper_x",
            "gripper_y",
            "gripper_z",
            "gripper_vx",
            "gripper_vy",
            "gripper_vz",
            "goal_x",
            "goal_y",
            "goal_z",
            "goal_dx",
            "goal_dy",
            "goal_dz"
        ]
    );
    assert_eq!(spec.max_episode_steps, 50);
    let (cube_low, cube_high) = env.goal_cube();
    for i in 0..3 {
        assert!(spec.observation[6 + i].min <= cube_low[i]);
        assert!(spec.observation[6 + i].max >= cube_high[i]);
    }
    let fields: Vec<_> = env.state_fields().iter().map(|f| f.0).collect();
    for name in [
        "gripper_x",
        "gripper_vz",
        "goal_z",
        "distance",
        "joint_0",
        "joint_3",
    ] {
        assert!(
            fields.contains(&name),
            "state field {name} missing: {fields:?}"
        );
    }
}

#[test]
fn the_snapshot_is_plain_data_that_tracks_the_arm() {
    let mut env = ReachArm::default();
    env.reset(3, None).unwrap();
    for _ in 0..5 {
        env.step(0).unwrap();
    }
    let Snapshot::Reach(snapshot) = env.snapshot() else {
        panic!("reach gave another snapshot kind");
    };
    let names: Vec<_> = snapshot.parts.iter().map(|p| p.name).collect();
    assert_eq!(
        names,
        [
            "table",
            "base",
            "turret",
            "upper_arm",
            "forearm",
            "wrist",
            "gripper_palm",
            "gripper_finger_left",
            "gripper_finger_right"
        ]
    );
    for part in &snapshot.parts {
        let norm: f64 = part.rotation.iter().map(|r| r * r).sum();
        assert!(
            (norm - 1.0).abs() < 1e-5,
            "{}: {:?}",
            part.name,
            part.rotation
        );
    }
    // The fingertips reach 2 cm past the tool centre point, so the finger centres
    // (3.5 cm long halves) lie within 5 cm of the gripper position.
    for finger in &snapshot.parts[7..] {
        let d: f64 = (0..3)
            .map(|i| (finger.translation[i] - snapshot.gripper[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(d < 0.05, "{} is {d} m from the gripper", finger.name);
    }
    assert!(matches!(snapshot.parts[0].shape, PartShape::Box { .. }));
    assert!(matches!(snapshot.parts[3].shape, PartShape::Capsule { .. }));
    assert_eq!(snapshot.goal, env.goal());
    assert_eq!(snapshot.success_radius, 0.05);
    let json = serde_json::to_string(&env.snapshot()).unwrap();
    assert!(json.contains("\"kind\":\"reach\"") && json.contains("upper_arm"));
}

#[test]
fn dense_reward_and_termination_on_success_are_options() {
    let mut env = ReachArm::new(ReachConfig {
        reward: ReachReward::Dense,
        terminate_on_success: true,
        ..ReachConfig::default()
    })
    .unwrap();
    let start = env.gripper();
    let goal = [start[0] + 0.1, start[1], start[2]];
    env.reset(0, Some(&goal)).unwrap();
    let step = env.step(0).unwrap();
    assert_eq!(step.reward, -env.distance());
    assert!(!step.terminated);
    let mut terminated = false;
    for _ in 0..10 {
        let step = env
            .step(if env.distance() <= 0.05 { HOLD } else { 0 })
            .unwrap();
        if step.terminated {
            terminated = true;
            assert!(env.distance() <= 0.05);
            break;
        }
    }
    assert!(terminated, "never terminated, {} m away", env.distance());
}

#[test]
fn bad_actions_goals_and_configs_are_errors_not_panics() {
    let mut env = ReachArm::default();
    assert!(matches!(
        env.step(7),
        Err(EnvError::ActionOutOfRange {
            action: 7,
            max: 6,
            ..
        })
    ));
    for goal in [
        vec![0.45, 0.0],
        vec![0.45, 0.0, 0.25, 0.0],
        vec![0.61, 0.0, 0.25],
        vec![0.45, -0.16, 0.25],
        vec![0.45, 0.0, 0.09],
        vec![f64::NAN, 0.0, 0.25],
    ] {
        assert!(
            matches!(
                env.reset(0, Some(&goal)),
                Err(EnvError::InvalidStart { .. })
            ),
            "goal {goal:?} was accepted"
        );
    }
    assert!(env.reset(0, Some(&[0.60, 0.15, 0.10])).is_ok());
    assert!(env.reset(0, Some(&[0.30, -0.15, 0.40])).is_ok());
    let bad_configs: [(&str, ReachConfig); 10] = [
        (
            "max_episode_steps",
            ReachConfig {
                max_episode_steps: 0,
                ..Default::default()
            },
        ),
        (
            "step_size",
            ReachConfig {
                step_size: 0.0,
                ..Default::default()
            },
        ),
        (
            "step_size",
            ReachConfig {
                step_size: f64::NAN,
                ..Default::default()
            },
        ),
        (
            "control_hz",
            ReachConfig {
                control_hz: -25.0,
                ..Default::default()
            },
        ),
        (
            "physics_substeps",
            ReachConfig {
                physics_substeps: 0,
                ..Default::default()
            },
        ),
        (
            "solver_iterations",
            ReachConfig {
                solver_iterations: 0,
                ..Default::default()
            },
        ),
        (
            "servo_stiffness",
            ReachConfig {
                servo_stiffness: 0.0,
                ..Default::default()
            },
        ),
        (
            "servo_damping",
            ReachConfig {
                servo_damping: -1.0,
                ..Default::default()
            },
        ),
        (
            "goal_half_width",
            ReachConfig {
                goal_half_width: 0.25,
                ..Default::default()
            },
        ),
        (
            "success_radius",
            ReachConfig {
                success_radius: 0.0,
                ..Default::default()
            },
        ),
    ];
    for (expected, config) in bad_configs {
        match ReachArm::new(config) {
            Err(EnvError::InvalidConfig { field, .. }) => assert_eq!(field, expected),
            Err(other) => panic!("{expected}: wrong error {other}"),
            Ok(_) => panic!("{expected}: bad config accepted"),
        }
    }
}
