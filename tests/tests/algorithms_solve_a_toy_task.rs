//! Each algorithm learns a tiny deterministic control task, independent of physics: move a point
//! in a plane to the origin. The observation uses the non-visual layout (the point's offset
//! sits where Δy, Δz go); the reward is minus the distance after each step. TD3 and DDPG move the
//! point continuously (±0.1 per axis per step); Double-DQN picks one of 9 moves of 0.1 per axis
//! in Appendix A's order. The actor side is the real component ([`Chooser`]: policy from flat
//! weights, exploration), and the replay is the real ring buffer: only the environment is a toy.
//!
//! Learning rates and γ differ from the thesis's (config values): this checks the algorithms
//! learn at all within a few thousand updates, not the thesis's tuning.
use pour_actor::explore::Exploration;
use pour_actor::worker::Chooser;
use pour_common::config::{AgentConfig, ExploreConfig, NoiseConfig};
use pour_common::{Algo, Batch, ObsMode, Transition, Weights};
use pour_learner::{Decision, Policy, algo, params};
use pour_replay::buffer::{ReplayBuffer, ReplayConfig};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use tch::Device;

const STEPS: usize = 15;
const MOVE: f32 = 0.1;
/// Appendix A's order of the 9 (Δy, Δz) moves, in units of MOVE.
const MOVES: [[f32; 2]; 9] = [
    [-1.0, 1.0],
    [-1.0, -1.0],
    [-1.0, 0.0],
    [0.0, 1.0],
    [0.0, -1.0],
    [0.0, 0.0],
    [1.0, 1.0],
    [1.0, -1.0],
    [1.0, 0.0],
];

fn observe(p: [f32; 2]) -> Vec<f32> {
    vec![0.0, 0.0, p[0], p[1], p[0].hypot(p[1])]
}

fn apply(p: [f32; 2], stored: &[f32], discrete: bool) -> [f32; 2] {
    let d = if discrete {
        let m = MOVES[stored[0] as usize];
        [m[0] * MOVE, m[1] * MOVE]
    } else {
        [stored[0], stored[1]]
    };
    [
        (p[0] + d[0]).clamp(-1.0, 1.0),
        (p[1] + d[1]).clamp(-1.0, 1.0),
    ]
}

fn config(algo: Algo) -> AgentConfig {
    let mut c = AgentConfig::thesis(algo, ObsMode::Nonvisual);
    c.net.hidden = [64, 64];
    c.gamma = 0.9;
    // The toy's rewards are already of order one.
    c.reward_scale = 1.0;
    c.action_bound = MOVE;
    c.td3.actor_lr = 1e-3;
    c.td3.critic_lr = 1e-3;
    c.td3.tau = 0.05;
    c.ddpg.actor_lr = 1e-3;
    c.ddpg.critic_lr = 1e-3;
    c.ddpg.tau = 0.05;
    c.ddqn.lr = 1e-3;
    c.ddqn.target_update_every = 50;
    c.seed = 7;
    c
}

/// Gaussian exploration on the toy's scale.
fn explore() -> ExploreConfig {
    ExploreConfig {
        noise: NoiseConfig::Gaussian {
            sigma: 0.05,
            clip: 0.1,
        },
        ..ExploreConfig::default()
    }
}

/// Mean final distance of the greedy policy from fixed starts.
fn greedy_final_distance(policy: &Policy, discrete: bool) -> f32 {
    let starts = [
        [0.5, 0.5],
        [-0.5, 0.4],
        [0.3, -0.6],
        [-0.6, -0.2],
        [0.0, 0.7],
        [0.7, 0.0],
    ];
    let mut sum = 0.0;
    for s in starts {
        let mut p = s;
        for _ in 0..STEPS {
            let stored = match policy.act(&observe(p)).unwrap() {
                Decision::Continuous(a) => a,
                Decision::Discrete { index, .. } => vec![index as f32],
            };
            p = apply(p, &stored, discrete);
        }
        sum += p[0].hypot(p[1]);
    }
    sum / starts.len() as f32
}

fn learns(algo: Algo, updates: usize) -> (f32, f32) {
    let c = config(algo);
    let discrete = algo.discrete();
    let mut agent = algo::build(&c, Device::Cpu).unwrap();
    let mut chooser = Chooser::training(&c, &explore(), 11).unwrap();
    if discrete {
        let mut d = explore();
        d.epsilon_decay = 1.0 / (updates as f32 * 0.5);
        chooser.exploration = Exploration::epsilon_greedy(d);
    }
    let replay_config = ReplayConfig {
        capacity: 20_000,
        ..Default::default()
    };
    let mut replay = ReplayBuffer::new(&replay_config, 5, c.algo.stored_action_dim(c.obs)).unwrap();
    let mut rng = StdRng::seed_from_u64(3);
    let before = greedy_final_distance(&chooser.policy, discrete);
    let mut batch = Batch::default();
    let mut step = 0u64;
    let mut version = 0;
    while (agent.updates() as usize) < updates {
        let mut p = [rng.random_range(-0.7..0.7), rng.random_range(-0.7..0.7)];
        for t in 0..STEPS {
            let obs = observe(p);
            let (_, stored) = chooser.choose(&obs, step).unwrap();
            step += 1;
            p = apply(p, &stored, discrete);
            let tr = Transition {
                obs,
                action: stored,
                reward: -p[0].hypot(p[1]),
                next_obs: observe(p),
                terminated: false,
                truncated: t + 1 == STEPS,
                ..Default::default()
            };
            replay.push(&tr).unwrap();
            if replay.len() >= 256 {
                replay.sample_into(&mut batch, 64, &mut rng).unwrap();
                agent.update(&batch).unwrap();
                version += 1;
                chooser
                    .policy
                    .load_weights(&Weights {
                        version,
                        algo,
                        obs: c.obs,
                        data: params::flatten(agent.policy()),
                    })
                    .unwrap();
            }
        }
    }
    (before, greedy_final_distance(&chooser.policy, discrete))
}

fn check(algo: Algo, updates: usize) {
    let (before, after) = learns(algo, updates);
    eprintln!("{algo}: mean final distance {before:.3} → {after:.3} after {updates} updates");
    assert!(
        after < 0.1 && after < before / 3.0,
        "{algo} did not learn to reach the goal: final distance {before:.3} → {after:.3}"
    );
}

#[test]
fn td3_moves_the_point_to_the_goal() {
    check(Algo::Td3, 3000);
}

#[test]
fn ddpg_moves_the_point_to_the_goal() {
    check(Algo::Ddpg, 3000);
}

#[test]
fn double_dqn_moves_the_point_to_the_goal() {
    check(Algo::Ddqn, 3000);
}
