//! The readers under test, each with valid inputs of its own making.
use std::path::{Path, PathBuf};

use pour_common::config::ReplayConfig;
use pour_common::iox::StatsRecord;
use pour_common::iox::run::{self, BatchHeader};
use pour_common::wire::EpisodeRecord;
use pour_common::wire::TransitionRecord;
use pour_common::{Algo, Batch, ObsMode, RunConfig, Transition, Weights};
use pour_replay::buffer::ReplayBuffer;
use pour_replay::log::{self, LogMeta, LogWriter};

use crate::Target;

/// Every target, its inputs made in `work` (a scratch directory it keeps using).
pub fn all_targets(work: &Path) -> anyhow::Result<Vec<Box<dyn Target>>> {
    Ok(vec![
        Box::new(LogTarget::new(work)?),
        Box::new(ConfigTarget::new()),
        Box::new(CheckpointTarget::new(work)?),
        Box::new(TransitionTarget::new()),
        Box::new(BatchTarget::new()),
        Box::new(EpisodeTarget::new()),
        Box::new(PriorityTarget::new()?),
        Box::new(WeightsTarget::new()?),
        Box::new(StatsTarget::new()),
        Box::new(BridgeTarget::new()),
    ])
}

/// The bytes of a plain-data wire record.
fn pod_bytes<T: Copy>(v: &T) -> Vec<u8> {
    // SAFETY: `T` is one of the `#[repr(C)]` wire records, plain numbers with explicit padding
    // fields, so every byte of it is initialised.
    unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), size_of::<T>()) }.to_vec()
}

/// A wire record read from `data` over `base` (as many bytes as there are).
fn pod_from<T: Copy>(mut base: T, data: &[u8]) -> T {
    let n = data.len().min(size_of::<T>());
    // SAFETY: the wire records are `#[repr(C)]` plain numbers (integers, floats, arrays of
    // them): every bit pattern is a valid value, as it is for what shared memory hands over.
    unsafe { std::ptr::copy_nonoverlapping(data.as_ptr(), (&mut base as *mut T).cast::<u8>(), n) };
    base
}

fn transition(i: u32, obs_dim: usize, action_dim: usize) -> Transition {
    Transition {
        obs: (0..obs_dim).map(|k| 0.01 * (k as f32 + i as f32)).collect(),
        action: (0..action_dim).map(|k| 0.001 * k as f32).collect(),
        reward: -0.5 + i as f32,
        next_obs: (0..obs_dim).map(|k| 0.02 * k as f32).collect(),
        terminated: i % 7 == 6,
        truncated: false,
        actor: i % 3,
        episode: (i / 7) as u64,
        step: i % 7,
        policy_version: i as u64,
    }
}

fn meta(kind: &str) -> LogMeta {
    let c = RunConfig::default();
    LogMeta {
        kind: kind.into(),
        obs_mode: c.agent.obs.name().into(),
        algo: c.agent.algo.name().into(),
        obs_dim: c.agent.obs.layout().dim(),
        action_dim: c.agent.algo.stored_action_dim(c.agent.obs),
        config: c.to_toml(),
    }
}

/// Transition logs and replay dumps (`pour_replay::log::read_bytes`, cut-off files allowed
/// and not).
struct LogTarget {
    seeds: Vec<Vec<u8>>,
    path: PathBuf,
}

impl LogTarget {
    fn new(work: &Path) -> anyhow::Result<LogTarget> {
        let m = meta("log");
        let log_path = work.join("seed-log.mcap");
        // Small chunks, so the file has several.
        let mut w = LogWriter::create(&log_path, &m, 2048)?;
        for i in 0..40 {
            w.transition(&transition(i, m.obs_dim, m.action_dim))?;
            if i % 7 == 6 {
                w.episode(&pour_common::Episode {
                    actor: i % 3,
                    episode: (i / 7) as u64,
                    seed: 9,
                    setting: pour_common::config::Setting::Training,
                    objects: 30,
                    side: 0.02,
                    in_box: 28,
                    in_cup: 1,
                    outliers: 1,
                    reward: 120.0,
                    steps: 7,
                    policy_version: i as u64,
                    ..Default::default()
                })?;
            }
        }
        w.finish()?;
        let mut buffer = ReplayBuffer::new(&ReplayConfig::default(), m.obs_dim, m.action_dim)?;
        for i in 0..20 {
            buffer.push(&transition(i, m.obs_dim, m.action_dim))?;
        }
        let dump_path = work.join("seed-dump.mcap");
        log::dump(&buffer, &dump_path, &meta("dump"))?;
        Ok(LogTarget {
            seeds: vec![std::fs::read(&log_path)?, std::fs::read(&dump_path)?],
            path: work.join("fuzzed.mcap"),
        })
    }
}

impl Target for LogTarget {
    fn name(&self) -> &'static str {
        "log"
    }
    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }
    fn run(&mut self, data: &[u8]) {
        let _ = log::read_bytes(data, &self.path, true);
        let _ = log::read_bytes(data, &self.path, false);
    }
}

/// Run configs (`RunConfig::parse`, then its checks), from the shipped presets.
struct ConfigTarget {
    seeds: Vec<Vec<u8>>,
}

impl ConfigTarget {
    fn new() -> ConfigTarget {
        ConfigTarget {
            seeds: vec![
                include_bytes!("../../deploy/pour.toml").to_vec(),
                include_bytes!("../../deploy/thesis.toml").to_vec(),
            ],
        }
    }
}

impl Target for ConfigTarget {
    fn name(&self) -> &'static str {
        "config"
    }
    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }
    fn run(&mut self, data: &[u8]) {
        let text = String::from_utf8_lossy(data);
        if let Ok(c) = RunConfig::parse(&text, Path::new("fuzzed.toml")) {
            let _ = c.validate();
            let _ = c.to_toml();
        }
    }
}

/// Checkpoints: one file of a real (small) TD3 checkpoint replaced by the input (its first
/// byte picks which), then loaded as `actor eval` does (the policy) and as a resuming learner
/// does (every network and the optimisers' state).
struct CheckpointTarget {
    seeds: Vec<Vec<u8>>,
    dir: PathBuf,
    files: Vec<(String, Vec<u8>)>,
}

impl CheckpointTarget {
    fn new(work: &Path) -> anyhow::Result<CheckpointTarget> {
        let mut config = RunConfig::default();
        config.agent.net.hidden = [16, 8];
        config.agent.net.kappa_hidden = 4;
        let dir = work.join("checkpoint");
        let agent = pour_learner::algo::build(&config.agent, tch::Device::Cpu)?;
        pour_learner::checkpoint::save(
            &dir,
            agent.as_ref(),
            &pour_agent::TrainState::default(),
            &config.to_toml(),
        )?;
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)?
            .flatten()
            .map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                std::fs::read(e.path()).map(|b| (name, b))
            })
            .collect::<Result<_, _>>()?;
        files.sort();
        let seeds = files
            .iter()
            .enumerate()
            .map(|(i, (_, b))| {
                let mut s = vec![i as u8];
                s.extend_from_slice(b);
                s
            })
            .collect();
        Ok(CheckpointTarget { seeds, dir, files })
    }
}

impl Target for CheckpointTarget {
    fn name(&self) -> &'static str {
        "checkpoint"
    }
    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }
    fn run(&mut self, data: &[u8]) {
        let Some((&which, content)) = data.split_first() else {
            return;
        };
        let (name, original) = &self.files[which as usize % self.files.len()];
        let path = self.dir.join(name);
        if std::fs::write(&path, content).is_err() {
            return;
        }
        let _ = pour_agent::checkpoint::load_policy(&self.dir);
        let _ = pour_learner::checkpoint::load_agent(&self.dir, tch::Device::Cpu);
        let _ = std::fs::write(&path, original);
    }
}

/// Transition records off shared memory (`TransitionRecord::decode`), then into the buffer.
struct TransitionTarget {
    seeds: Vec<Vec<u8>>,
    buffer: ReplayBuffer,
}

impl TransitionTarget {
    fn new() -> TransitionTarget {
        let m = meta("log");
        let seeds = (0..4)
            .map(|i| {
                let r = TransitionRecord::encode(&transition(i, m.obs_dim, m.action_dim), i as u64)
                    .expect("a valid transition encodes");
                pod_bytes(&r)
            })
            .collect();
        let config = ReplayConfig {
            capacity: 64,
            ..ReplayConfig::default()
        };
        TransitionTarget {
            seeds,
            buffer: ReplayBuffer::new(&config, m.obs_dim, m.action_dim).expect("a small buffer"),
        }
    }
}

impl Target for TransitionTarget {
    fn name(&self) -> &'static str {
        "transition_record"
    }
    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }
    fn run(&mut self, data: &[u8]) {
        let r = pod_from(TransitionRecord::zeroed(), data);
        if let Ok(t) = r.decode() {
            let _ = self.buffer.push(&t);
        }
    }
}

/// Batches the learner takes (`run::decode_batch`): a header, then the payload.
struct BatchTarget {
    seeds: Vec<Vec<u8>>,
    batch: Batch,
}

impl BatchTarget {
    fn new() -> BatchTarget {
        let m = meta("log");
        let mut buffer =
            ReplayBuffer::new(&ReplayConfig::default(), m.obs_dim, m.action_dim).expect("buffer");
        for i in 0..16 {
            buffer
                .push(&transition(i, m.obs_dim, m.action_dim))
                .expect("push");
        }
        let mut batch = Batch::default();
        let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(1);
        buffer.sample_into(&mut batch, 8, &mut rng).expect("sample");
        let mut payload = Vec::new();
        run::encode_batch(&batch, &mut payload);
        let header = BatchHeader {
            seq: 0,
            inserted: 16,
            size: 8,
            obs_dim: m.obs_dim as u32,
            action_dim: m.action_dim as u32,
            _pad: 0,
        };
        let mut seed = pod_bytes(&header);
        seed.extend(payload.iter().flat_map(|x| x.to_le_bytes()));
        BatchTarget {
            seeds: vec![seed],
            batch: Batch::default(),
        }
    }
}

impl Target for BatchTarget {
    fn name(&self) -> &'static str {
        "batch"
    }
    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }
    fn run(&mut self, data: &[u8]) {
        let n = size_of::<BatchHeader>().min(data.len());
        let header = pod_from(BatchHeader::default(), &data[..n]);
        let payload: Vec<f32> = data[n..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let _ = run::decode_batch(&header, &payload, &mut self.batch);
    }
}

/// Episode records (actor → replay and learner) as the log and the learner read them.
struct EpisodeTarget {
    seeds: Vec<Vec<u8>>,
}

impl EpisodeTarget {
    fn new() -> EpisodeTarget {
        let r = EpisodeRecord {
            actor: 1,
            objects: 30,
            episode: 4,
            seed: 77,
            policy_version: 12,
            in_box: 29,
            in_cup: 0,
            outliers: 1,
            steps: 31,
            side: 0.02,
            reward: 310.0,
            setting: 0,
            truncated: 0,
            end: [0.05, -0.2],
            end_omega: -0.4,
            request: 12,
        };
        EpisodeTarget {
            seeds: vec![pod_bytes(&r)],
        }
    }
}

impl Target for EpisodeTarget {
    fn name(&self) -> &'static str {
        "episode_record"
    }
    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }
    fn run(&mut self, data: &[u8]) {
        let r = pod_from(EpisodeRecord::default(), data);
        // Refused (a flag field names nothing) or logged as JSON: never a panic.
        if let Ok(e) = r.episode() {
            let _ = serde_json::to_vec(&e);
        }
    }
}

/// Priority updates (learner → replay): the slots and TD errors the replay applies.
struct PriorityTarget {
    seeds: Vec<Vec<u8>>,
    buffer: ReplayBuffer,
}

impl PriorityTarget {
    fn new() -> anyhow::Result<PriorityTarget> {
        let m = meta("log");
        let config = ReplayConfig {
            capacity: 32,
            prioritized: true,
            ..ReplayConfig::default()
        };
        let mut buffer = ReplayBuffer::new(&config, m.obs_dim, m.action_dim)?;
        for i in 0..32 {
            buffer.push(&transition(i, m.obs_dim, m.action_dim))?;
        }
        // count, then `count` slots (u32 bits in f32s), then `count` TD errors.
        let mut seed = 4u32.to_le_bytes().to_vec();
        for s in [0u32, 5, 9, 31] {
            seed.extend(f32::from_bits(s).to_le_bytes());
        }
        for e in [0.5f32, 1.0, 2.0, 0.01] {
            seed.extend(e.to_le_bytes());
        }
        Ok(PriorityTarget {
            seeds: vec![seed],
            buffer,
        })
    }
}

impl Target for PriorityTarget {
    fn name(&self) -> &'static str {
        "priorities"
    }
    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }
    fn run(&mut self, data: &[u8]) {
        if data.len() < 4 {
            return;
        }
        let count = u32::from_le_bytes([data[0], data[1], data[2], data[3]]) as usize;
        let values: Vec<f32> = data[4..]
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        // What the replay service does with a priorities message.
        if values.len() != 2 * count {
            return;
        }
        let slots: Vec<u64> = values[..count].iter().map(|x| x.to_bits() as u64).collect();
        let _ = self.buffer.update_priorities(&slots, &values[count..]);
    }
}

/// Weights (learner → actors), loaded into the policy as an actor does.
struct WeightsTarget {
    seeds: Vec<Vec<u8>>,
    policy: pour_agent::Policy,
}

impl WeightsTarget {
    fn new() -> anyhow::Result<WeightsTarget> {
        let mut config = RunConfig::default().agent;
        config.net.hidden = [16, 8];
        config.net.kappa_hidden = 4;
        let policy = pour_agent::Policy::new(&config)?;
        let mut seed = vec![0u8, 1u8];
        seed.extend(7u64.to_le_bytes());
        seed.extend(policy.flat().iter().flat_map(|x| x.to_le_bytes()));
        Ok(WeightsTarget {
            seeds: vec![seed],
            policy,
        })
    }
}

impl Target for WeightsTarget {
    fn name(&self) -> &'static str {
        "weights"
    }
    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }
    fn run(&mut self, data: &[u8]) {
        if data.len() < 10 {
            return;
        }
        let algo = [Algo::Td3, Algo::Ddpg, Algo::Ddqn][data[0] as usize % 3];
        let obs = [
            ObsMode::Nonvisual,
            ObsMode::NonvisualKappa,
            ObsMode::Structural,
        ][data[1] as usize % 3];
        let version = u64::from_le_bytes(data[2..10].try_into().expect("8 bytes"));
        let w = Weights {
            version,
            algo,
            obs,
            data: data[10..]
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        };
        if self.policy.load_weights(&w).is_ok() {
            let _ = self
                .policy
                .act(&vec![0.1; self.policy.config().obs.layout().dim()]);
        }
    }
}

/// Stats records (every process → supervisor): role and state of wire values.
struct StatsTarget {
    seeds: Vec<Vec<u8>>,
}

impl StatsTarget {
    fn new() -> StatsTarget {
        let r = StatsRecord {
            episodes: 3,
            ..StatsRecord::new(
                pour_common::iox::Role::Actor,
                2,
                pour_common::iox::ProcessState::Running,
            )
        };
        StatsTarget {
            seeds: vec![pod_bytes(&r)],
        }
    }
}

impl Target for StatsTarget {
    fn name(&self) -> &'static str {
        "stats_record"
    }
    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }
    fn run(&mut self, data: &[u8]) {
        let r = pod_from(StatsRecord::default(), data);
        let _ = (r.role(), r.state());
    }
}

/// A joined host's messages to the bridge hub (`Frame::read_all`, then the hub's admission of
/// each frame, `bridge::admit`): whatever a host sends, the hub refuses it or takes it, never
/// panics.
struct BridgeTarget {
    seeds: Vec<Vec<u8>>,
}

impl BridgeTarget {
    fn new() -> BridgeTarget {
        use pour_deploy::bridge::wire::Frame;
        let m = meta("log");
        let mut message = Vec::new();
        Frame::Hello(7).write(&mut message);
        for i in 0..3 {
            let r = TransitionRecord::encode(&transition(i, m.obs_dim, m.action_dim), i as u64)
                .expect("a valid transition encodes");
            Frame::Transition(u128::from(i) + 1, Box::new(r)).write(&mut message);
        }
        let totals: std::collections::BTreeMap<u32, pour_deploy::bridge::ActorTotals> =
            [(1, Default::default())].into();
        Frame::Totals(serde_json::to_vec(&totals).expect("totals serialise")).write(&mut message);
        Frame::Stopped.write(&mut message);
        BridgeTarget {
            seeds: vec![message],
        }
    }
}

impl Target for BridgeTarget {
    fn name(&self) -> &'static str {
        "bridge_message"
    }
    fn seeds(&self) -> &[Vec<u8>] {
        &self.seeds
    }
    fn run(&mut self, data: &[u8]) {
        use pour_deploy::bridge::{admit, wire::Frame};
        let m = meta("log");
        if admit::message(data.len()).is_ok()
            && let Ok(frames) = Frame::read_all(data)
        {
            for f in &frames {
                let _ = admit::frame(f, Some(0..4), m.obs_dim, m.action_dim);
            }
        }
    }
}
