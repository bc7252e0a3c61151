//! Every network's output shape and bounds per observation mode, TD3's actor delay, Double-DQN's
//! target refresh, and checkpoint save → load → identical outputs.
use pour_common::{Algo, Batch, ObsMode, Transition, Weights};
use pour_learner::algo::{self, td3::Td3};
use pour_learner::{AgentConfig, Decision, Policy, checkpoint, params};
use tch::{Device, Tensor};

/// A small config so the tests run fast; the architecture is the same at any size.
fn small(algo: Algo, obs: ObsMode) -> AgentConfig {
    let mut c = AgentConfig::thesis(algo, obs);
    c.net.hidden = [32, 24];
    c.batch_size = 8;
    c
}

/// Observations of `mode` that vary over a wide range (κ, sections, depths included).
fn observations(mode: ObsMode, rows: usize) -> Vec<f32> {
    let d = mode.layout().dim();
    (0..rows * d)
        .map(|i| ((i * 7919 % 1000) as f32 / 100.0) - 5.0)
        .collect()
}

fn batch(config: &AgentConfig, rows: usize) -> Batch {
    let d = config.obs.layout().dim();
    let a = config.algo.stored_action_dim(config.obs);
    let obs = observations(config.obs, rows);
    let mut b = Batch::with_capacity(rows, d, a);
    for r in 0..rows {
        let action = if config.algo.discrete() {
            vec![(r % config.n_actions()) as f32]
        } else {
            (0..a)
                .map(|k| 0.05 * ((r + k) as f32 % 3.0 - 1.0))
                .collect()
        };
        let t = Transition {
            obs: obs[r * d..(r + 1) * d].to_vec(),
            action,
            reward: -(r as f32),
            next_obs: obs[((r + 1) % rows) * d..((r + 1) % rows + 1) * d].to_vec(),
            terminated: r % 4 == 0,
            ..Default::default()
        };
        b.push(&t, r as u64).unwrap();
    }
    b
}

#[test]
fn every_policy_has_its_modes_shape_and_stays_within_bounds() {
    for &obs in ObsMode::ALL {
        for &algo in Algo::ALL {
            let c = small(algo, obs);
            let policy = Policy::new(&c).unwrap();
            let x = observations(obs, 5);
            let d = obs.layout().dim();
            for row in x.chunks(d) {
                match policy.act(row).unwrap() {
                    Decision::Continuous(a) => {
                        assert!(!algo.discrete());
                        assert_eq!(a.len(), obs.action_dim(), "{algo} {obs}");
                        for (v, b) in a.iter().zip(c.bounds()) {
                            assert!(v.abs() <= b, "{algo} {obs}: {v} beyond ±{b}");
                        }
                    }
                    Decision::Discrete { index, q } => {
                        assert!(algo.discrete());
                        assert_eq!(q.len(), obs.discrete_actions(), "{obs}");
                        assert!(index < q.len());
                        assert!(q.iter().all(|v| *v <= q[index]));
                    }
                }
            }
            let err = policy.act(&vec![0.0; d + 1]).unwrap_err().to_string();
            assert!(err.contains(&format!("{}", d + 1)), "{err}");
            assert!(policy.act(&vec![f32::NAN; d]).is_err());
        }
    }
}

#[test]
fn saturated_actor_output_is_exactly_the_bound() {
    // Huge inputs saturate tanh: the action must sit at the bound, never beyond it.
    let c = small(Algo::Td3, ObsMode::Cam1Cam2);
    let agent = Td3::new(c.clone(), Device::Cpu);
    let d = c.obs.layout().dim() as i64;
    let x = Tensor::full([4, d], 1e4, (tch::Kind::Float, Device::Cpu));
    let a = agent.act(&x);
    let max = a.abs().max().double_value(&[]) as f32;
    assert!(max <= 0.1 + 1e-6, "{max}");
}

#[test]
fn the_policy_starts_from_the_agents_initial_weights_and_takes_published_ones() {
    for algo in [Algo::Td3, Algo::Ddpg, Algo::Ddqn] {
        let c = small(algo, ObsMode::NonvisualKappa);
        let mut agent = algo::build(&c, Device::Cpu).unwrap();
        let mut policy = Policy::new(&c).unwrap();
        assert_eq!(policy.flat(), params::flatten(agent.policy()), "{algo}");
        for _ in 0..3 {
            agent.update(&batch(&c, 8)).unwrap();
        }
        let w = Weights {
            version: 7,
            algo,
            obs: c.obs,
            data: params::flatten(agent.policy()),
        };
        assert_ne!(policy.flat(), w.data, "{algo}: updates changed the policy");
        policy.load_weights(&w).unwrap();
        assert_eq!((policy.flat(), policy.version()), (w.data.clone(), 7));
        let wrong = Weights {
            obs: ObsMode::Cam2,
            ..w
        };
        assert!(policy.load_weights(&wrong).is_err());
    }
}

#[test]
fn td3_updates_its_actor_every_second_update_only() {
    let c = small(Algo::Td3, ObsMode::NonvisualKappa);
    let mut agent = algo::build(&c, Device::Cpu).unwrap();
    let b = batch(&c, 8);
    let mut before = params::flatten(agent.policy());
    for u in 1..=6 {
        let losses = agent.update(&b).unwrap();
        let after = params::flatten(agent.policy());
        let moved = after != before;
        assert_eq!(moved, u % 2 == 0, "update {u}: actor moved = {moved}");
        assert_eq!(losses.actor.is_some(), u % 2 == 0);
        assert_eq!(losses.td_errors.len(), 8);
        before = after;
    }
}

#[test]
fn ddpg_updates_its_actor_every_time_and_ddqn_copies_its_target_every_second() {
    let c = small(Algo::Ddpg, ObsMode::Structural);
    let mut agent = algo::build(&c, Device::Cpu).unwrap();
    let b = batch(&c, 8);
    for _ in 0..3 {
        let before = params::flatten(agent.policy());
        assert!(agent.update(&b).unwrap().actor.is_some());
        assert_ne!(before, params::flatten(agent.policy()));
    }

    let c = small(Algo::Ddqn, ObsMode::Nonvisual);
    let mut agent = algo::build(&c, Device::Cpu).unwrap();
    let b = batch(&c, 8);
    let target = |a: &dyn pour_learner::Agent| params::flatten(a.stores()[1].1);
    for u in 1..=4 {
        agent.update(&b).unwrap();
        let same = target(agent.as_ref()) == params::flatten(agent.policy());
        assert_eq!(
            same,
            u % 2 == 0,
            "update {u}: target equals online = {same}"
        );
    }
    for index in [9.0, -1.0, f32::NAN] {
        let mut bad = batch(&c, 8);
        bad.actions[0] = index;
        let err = agent.update(&bad).unwrap_err().to_string();
        assert!(err.contains("outside 0..9"), "{index}: {err}");
    }
}

#[test]
fn a_checkpoint_loads_back_with_identical_outputs_and_counters() {
    let dir = tempfile::tempdir().unwrap();
    for algo in [Algo::Td3, Algo::Ddpg, Algo::Ddqn] {
        let c = small(algo, ObsMode::Structural);
        let mut agent = algo::build(&c, Device::Cpu).unwrap();
        let b = batch(&c, 8);
        for _ in 0..5 {
            agent.update(&b).unwrap();
        }
        let path = dir.path().join(algo.name());
        let state = checkpoint::TrainState {
            episodes: 3,
            env_steps: 90,
            policy_version: 5,
            ..Default::default()
        };
        checkpoint::save(&path, agent.as_ref(), &state, "[train]\nseed = 1\n").unwrap();
        // Saving again over it replaces it whole.
        checkpoint::save(&path, agent.as_ref(), &state, "[train]\nseed = 2\n").unwrap();

        let (mut loaded, st, _) = checkpoint::load_agent(&path, Device::Cpu).unwrap();
        assert_eq!((st.updates, st.episodes, st.policy_version), (5, 3, 5));
        assert_eq!(loaded.updates(), 5);
        for ((_, a), (_, b)) in agent.stores().iter().zip(loaded.stores()) {
            assert_eq!(params::flatten(a), params::flatten(b), "{algo}");
        }
        let policy = checkpoint::load_policy(&path).unwrap();
        let fresh = Policy::new(&c).unwrap();
        let x = observations(c.obs, 1);
        assert_eq!(policy.flat(), params::flatten(agent.policy()));
        assert_ne!(policy.act(&x).unwrap(), fresh.act(&x).unwrap());
        // The same batch gives the same update on both.
        let l1 = agent.update(&b).unwrap();
        let l2 = loaded.update(&b).unwrap();
        assert_eq!(l1.q_mean, l2.q_mean, "{algo}");
    }
    let missing = checkpoint::load_policy(&dir.path().join("nope"))
        .err()
        .unwrap();
    assert!(missing.to_string().contains("agent.toml"), "{missing}");
}

#[test]
fn batches_of_the_wrong_layout_are_refused() {
    let c = small(Algo::Td3, ObsMode::NonvisualKappa);
    let mut agent = algo::build(&c, Device::Cpu).unwrap();
    let other = small(Algo::Td3, ObsMode::Cam2);
    let err = agent.update(&batch(&other, 8)).unwrap_err().to_string();
    assert!(
        err.contains("obs 12") && err.contains("needs obs 6"),
        "{err}"
    );
}
