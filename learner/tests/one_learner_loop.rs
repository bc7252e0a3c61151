//! The one learner loop's contract, on a small agent and hand-made data: it steps on a batch
//! source and sends priorities back, publishes a new weights version every `weights_every`
//! updates, writes one `metrics.csv` row per episode, keeps `checkpoints/best` at the best
//! windowed reward, stops early after `patience` episodes without improvement, and resumes
//! from `checkpoints/latest` with its counters.
use std::path::Path;

use pour_common::{Batch, EpisodeReport, RunConfig, Transition, WeightSink, Weights};
use pour_learner::checkpoint;
use pour_learner::trainer::{BatchSource, BoxError, StopReason, Trainer};

/// A source that serves the same small batch `left` times and records priority updates.
struct Fixed {
    batch: Batch,
    left: usize,
    priorities: Vec<usize>,
}

impl BatchSource for Fixed {
    fn next_batch(&mut self, batch: &mut Batch, _size: usize) -> Result<bool, BoxError> {
        if self.left == 0 {
            return Ok(false);
        }
        self.left -= 1;
        batch.clone_from(&self.batch);
        Ok(true)
    }

    fn update_priorities(&mut self, batch: &Batch, td: &[f32]) -> Result<(), BoxError> {
        assert_eq!(batch.size, td.len());
        self.priorities.push(td.len());
        Ok(())
    }
}

#[derive(Default)]
struct Collect(Vec<u64>);

impl WeightSink for Collect {
    type Error = std::convert::Infallible;
    fn publish(&mut self, w: Weights) -> Result<(), Self::Error> {
        self.0.push(w.version);
        Ok(())
    }
}

fn config() -> RunConfig {
    let mut c = RunConfig::default();
    c.agent.net.hidden = [16, 12];
    c.agent.batch_size = 8;
    c.train.learning_starts = 8;
    c.train.weights_every = 2;
    c.train.score_window = 2;
    c.train.patience = 2;
    c.replay.prioritized = true;
    c
}

fn source(c: &RunConfig, left: usize) -> Fixed {
    let d = c.agent.obs.layout().dim();
    let a = c.agent.algo.stored_action_dim(c.agent.obs);
    let mut batch = Batch::with_capacity(c.agent.batch_size, d, a);
    for r in 0..c.agent.batch_size {
        let t = Transition {
            obs: vec![0.1 * r as f32; d],
            action: vec![0.01; a],
            reward: -(r as f32),
            next_obs: vec![0.2; d],
            ..Default::default()
        };
        batch.push(&t, r as u64).unwrap();
    }
    Fixed {
        batch,
        left,
        priorities: Vec::new(),
    }
}

fn episode(reward: f32) -> EpisodeReport {
    EpisodeReport {
        objects: 30,
        outliers: 3,
        reward,
        steps: 10,
        ..Default::default()
    }
}

fn rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .unwrap()
        .lines()
        .count()
        - 1
}

#[test]
fn the_loop_learns_publishes_scores_and_stops_early() {
    let dir = tempfile::tempdir().unwrap();
    let c = config();
    let mut t = Trainer::open(&c, dir.path()).unwrap();
    let mut sink = Collect::default();
    t.publish_next(&mut sink).unwrap();
    let mut src = source(&c, 5);
    let mut updates = 0;
    while t.learn(&mut src, &mut sink).unwrap() {
        updates += 1;
    }
    assert_eq!(
        updates, 5,
        "one update per batch, none once the source is dry"
    );
    assert_eq!(
        src.priorities,
        vec![8; 5],
        "every batch's priorities go back"
    );
    assert_eq!(
        sink.0,
        [1, 2, 3],
        "version 1 at start, then every second update"
    );
    assert_eq!(t.agent().updates(), 5);

    // Rewards -10, -5 (window full: best -7.5), 0 (-2.5: better), -20, -20: no improvement
    // for two episodes → early stopping.
    let mut stops = Vec::new();
    for r in [-10.0, -5.0, 0.0, -20.0, -20.0] {
        stops.push(t.end_episode(&episode(r)).unwrap());
    }
    assert_eq!(
        stops,
        [None, None, None, None, Some(StopReason::EarlyStopping)]
    );
    assert_eq!(t.state().best_score, Some(-2.5));
    let best = checkpoint::load_state(&dir.path().join("checkpoints/best")).unwrap();
    assert_eq!((best.episodes, best.best_score), (3, Some(-2.5)));
    t.add_env_steps(50);
    let latest = t.finish().unwrap();
    assert_eq!(rows(dir.path()), 5);

    // Resuming continues the counters and the metrics.
    let state = checkpoint::load_state(&latest).unwrap();
    assert_eq!(
        (state.episodes, state.updates, state.policy_version),
        (5, 5, 3)
    );
    assert_eq!(state.env_steps, 50);
    let mut again = Trainer::open(&c, dir.path()).unwrap();
    assert_eq!(again.resumed_from(), 5);
    assert_eq!(again.agent().updates(), 5);
    let mut src = source(&c, 1);
    assert!(again.learn(&mut src, &mut sink).unwrap());
    assert_eq!(
        sink.0.last(),
        Some(&4),
        "versions never go back after a resume"
    );
    again.end_episode(&episode(1.0)).unwrap();
    assert_eq!(rows(dir.path()), 6);
    let recorded = std::fs::read_to_string(latest.join("run.toml")).unwrap();
    assert_eq!(
        RunConfig::parse(&recorded, Path::new("run.toml")).unwrap(),
        c
    );

    // Another agent in the same directory is refused.
    let mut other = config();
    other.agent.gamma = 0.5;
    assert!(Trainer::open(&other, dir.path()).is_err());
}
