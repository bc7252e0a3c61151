//! The one learner loop's contract, on a small agent and hand-made data: it steps on a batch
//! source and sends priorities back, publishes a new weights version every `weights_every`
//! updates, writes one `metrics.csv` row per episode, keeps `checkpoints/best` at the best
//! windowed reward, stops early after `patience` episodes without improvement, and resumes
//! from `checkpoints/latest` with its counters.
use std::path::Path;

use pour_common::Ending;
use pour_common::{Batch, Episode, RunConfig, Transition, WeightSink, Weights};
use pour_learner::checkpoint;
use pour_learner::trainer::{BatchSource, BoxError, Trainer, Validation, Validator};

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
    // Early stopping from the first episode (the default waits for 300).
    c.train.min_episodes = 0;
    c.replay.prioritized = true;
    // Early stopping and `checkpoints/best` on the training reward (the thesis's rule).
    c.train.validate_every = 0;
    c.train.validate_every_s = 0.0;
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

fn episode(reward: f32) -> Episode {
    Episode {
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
    assert_eq!(stops, [None, None, None, None, Some(Ending::EarlyStopping)]);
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
    // A session that finished gave back the rest of the block it reserved (it published
    // nothing past its checkpoint's version 3): the resumed one goes on right after.
    assert_eq!(sink.0.last(), Some(&4), "versions go on after a clean stop");
    again.end_episode(&episode(1.0)).unwrap();
    assert_eq!(rows(dir.path()), 6);
    again.save_latest().unwrap();
    // Versions never go back after a crash: the session reserved 4..=3 + VERSION_BLOCK before
    // publishing (a crash could have published any of them), so the next one goes on after.
    drop(again);
    let mut after_crash = Trainer::open(&c, dir.path()).unwrap();
    let published = sink.0.len();
    // Weights go out every `train.weights_every` updates: learn until the next one does.
    for _ in 0..c.train.weights_every.max(1) {
        let mut src = source(&c, 1);
        assert!(after_crash.learn(&mut src, &mut sink).unwrap());
    }
    assert!(sink.0.len() > published);
    assert_eq!(
        sink.0.last(),
        Some(&(3 + pour_learner::trainer::VERSION_BLOCK + 1)),
        "versions never go back after a crash"
    );
    drop(after_crash);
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

/// A validator that replays scripted results, one per call, and records the `beat` each call
/// was given; `cut` lists the calls (from 0) that stop after 3 of their 10 episodes.
struct Scripted(Vec<(f64, f64, f64)>, Vec<Option<[f64; 2]>>, Vec<usize>);

impl Scripted {
    fn new(results: Vec<(f64, f64, f64)>) -> Scripted {
        Scripted(results, Vec::new(), Vec::new())
    }
}

impl Validator for Scripted {
    fn validate(&mut self, w: &Weights, beat: Option<[f64; 2]>) -> Result<Validation, BoxError> {
        let cut = self.2.contains(&self.1.len());
        self.1.push(beat);
        let (mean_outliers, mean_in_cup, mean_reward) = self.0.remove(0);
        Ok(Validation {
            episodes: if cut { 3 } else { 10 },
            planned: 10,
            mean_outliers,
            mean_in_cup,
            mean_abs_error: None,
            mean_reward,
            acceptable: 0,
            policy_version: w.version,
        })
    }
}

/// A trainer in `dir` that validates every 2 episodes with patience 5, its first weights
/// published.
fn validating_trainer(dir: &Path) -> (RunConfig, Trainer, Collect) {
    validating_trainer_from(dir, 0)
}

/// [`validating_trainer`] whose early stopping waits for `min_episodes`.
fn validating_trainer_from(dir: &Path, min_episodes: u64) -> (RunConfig, Trainer, Collect) {
    let mut c = config();
    c.train.validate_every = 2;
    c.train.patience = 5;
    c.train.min_episodes = min_episodes;
    let mut t = Trainer::open(&c, dir).unwrap();
    let mut sink = Collect::default();
    t.publish_next(&mut sink).unwrap();
    (c, t, sink)
}

#[test]
fn validation_decides_the_best_checkpoint_and_early_stopping() {
    let dir = tempfile::tempdir().unwrap();
    let (c, mut t, mut sink) = validating_trainer(dir.path());
    // No validation before the first update.
    assert!(!t.validation_due());
    let mut src = source(&c, 3);
    while t.learn(&mut src, &mut sink).unwrap() {}
    // (outliers, left in cup, reward): 2 then a cup that never pours (0 outliers, 30 left:
    // worse), then 1 outlier (better), then a tie on objects outside the box with a lower
    // reward (not better).
    let mut v = Scripted::new(vec![
        (2.0, 0.0, 100.0),
        (0.0, 30.0, -200.0),
        (1.0, 0.0, 300.0),
        (0.5, 0.5, 250.0),
        (3.0, 0.0, 0.0),
    ]);
    let mut stops = Vec::new();
    let mut best_versions = Vec::new();
    for e in 0..20 {
        if t.validation_due() {
            t.validate(&mut v).unwrap();
            best_versions.push(t.state().best_validation);
        }
        // Training rewards rise all along: without validation each would be a new best.
        let stop = t.end_episode(&episode(e as f32)).unwrap();
        stops.push(stop);
        if stop.is_some() {
            break;
        }
        t.learn(&mut source(&c, 1), &mut sink).unwrap();
    }
    assert_eq!(t.state().validations, 5);
    let (two, one) = (Some([2.0, 100.0]), Some([1.0, 300.0]));
    assert_eq!(best_versions, [two, two, one, one, one]);
    // The best came at the 3rd validation (before episode 6); five episodes later, at
    // episode 10, early stopping ends the run.
    assert_eq!(stops.len(), 10);
    assert_eq!(stops[9], Some(Ending::EarlyStopping));
    assert!(stops[..9].iter().all(Option::is_none));
    let best = checkpoint::load_state(&dir.path().join("checkpoints/best")).unwrap();
    assert_eq!(best.episodes, 5, "saved before episode 6 was counted");
    assert_eq!(best.best_validation, Some([1.0, 300.0]));
    // The validation columns are on the rows of the episodes they preceded.
    let text = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].ends_with("val_outliers,val_in_cup,val_reward,val_episodes"));
    assert!(
        lines[2].ends_with("2.0000,0.0000,100.0000,10"),
        "{}",
        lines[2]
    );
    assert!(lines[1].ends_with(",,,,"), "{}", lines[1]);
    // Each validation was told the best so far (objects not in the box, reward), to stop once
    // it cannot beat it: none before the first.
    assert_eq!(v.1, [None, two, two, one, one]);
}

#[test]
fn a_validation_cut_short_is_never_the_best() {
    // Its means cover the episodes it played: here a tie on objects with a higher reward,
    // which a whole validation would have won.
    let dir = tempfile::tempdir().unwrap();
    let (c, mut t, mut sink) = validating_trainer(dir.path());
    let mut src = source(&c, 3);
    while t.learn(&mut src, &mut sink).unwrap() {}
    let mut v = Scripted::new(vec![
        (0.0, 0.0, 300.0),
        (0.0, 0.0, 450.0),
        (0.0, 0.0, 400.0),
    ]);
    v.2 = vec![1];
    for _ in 0..3 {
        t.validate(&mut v).unwrap();
    }
    assert_eq!(t.state().best_validation, Some([0.0, 400.0]));
    assert_eq!(t.state().validations_since_best, 0);
    assert_eq!(v.1, [None, Some([0.0, 300.0]), Some([0.0, 300.0])]);
}

#[test]
fn without_the_cutoff_and_the_screen_validations_are_told_no_best() {
    // (screen, episodes): a screen of 0, or as long as the validation, is none.
    for (screen, told) in [(0, false), (40, false), (20, true)] {
        let dir = tempfile::tempdir().unwrap();
        let mut c = config();
        c.train.validate_every = 2;
        c.train.validation_cutoff = false;
        c.train.validation_episodes = 40;
        c.train.validation_screen = screen;
        let mut t = Trainer::open(&c, dir.path()).unwrap();
        let mut sink = Collect::default();
        t.publish_next(&mut sink).unwrap();
        let mut src = source(&c, 3);
        while t.learn(&mut src, &mut sink).unwrap() {}
        let mut v = Scripted::new(vec![(2.0, 0.0, 100.0), (1.0, 0.0, 100.0)]);
        t.validate(&mut v).unwrap();
        t.validate(&mut v).unwrap();
        assert_eq!(t.state().best_validation, Some([1.0, 100.0]));
        let second = told.then_some([2.0, 100.0]);
        assert_eq!(v.1, [None, second], "screen {screen}");
    }
}

#[test]
fn early_stopping_waits_for_the_minimum_episodes() {
    // The sequence of `validation_decides_the_best_checkpoint_and_early_stopping` (best at
    // the 3rd validation, patience spent at episode 10), with at least 14 episodes: the run
    // goes on to episode 14, where patience is still spent.
    let dir = tempfile::tempdir().unwrap();
    let (c, mut t, mut sink) = validating_trainer_from(dir.path(), 14);
    let mut src = source(&c, 3);
    while t.learn(&mut src, &mut sink).unwrap() {}
    let mut v = Scripted::new(vec![
        (2.0, 0.0, 100.0),
        (0.0, 30.0, -200.0),
        (1.0, 0.0, 300.0),
        (1.5, 0.0, 250.0),
        (3.0, 0.0, 0.0),
        (3.0, 0.0, 0.0),
        (3.0, 0.0, 0.0),
    ]);
    let mut stops = Vec::new();
    for e in 0..20 {
        if t.validation_due() {
            t.validate(&mut v).unwrap();
        }
        let stop = t.end_episode(&episode(e as f32)).unwrap();
        stops.push(stop);
        if stop.is_some() {
            break;
        }
        t.learn(&mut source(&c, 1), &mut sink).unwrap();
    }
    assert_eq!(stops.len(), 14);
    assert_eq!(stops[13], Some(Ending::EarlyStopping));
    assert_eq!(t.state().best_validation, Some([1.0, 300.0]));
}

#[test]
fn a_resumed_run_extends_an_older_metrics_file_to_the_new_columns() {
    let dir = tempfile::tempdir().unwrap();
    let c = config();
    let header = pour_learner::trainer::METRICS_HEADER;
    let old = header.strip_suffix(",val_episodes").unwrap();
    let row = format!("1{}", ",".repeat(old.matches(',').count()));
    std::fs::write(dir.path().join("metrics.csv"), format!("{old}\n{row}\n")).unwrap();
    drop(Trainer::open(&c, dir.path()).unwrap());
    let text = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    assert_eq!(text, format!("{header}\n{row},\n"));
    // A header this version cannot extend is an error, and the file is left as it was.
    std::fs::write(dir.path().join("metrics.csv"), "episode,other\n1,2\n").unwrap();
    assert!(Trainer::open(&c, dir.path()).is_err());
    let text = std::fs::read_to_string(dir.path().join("metrics.csv")).unwrap();
    assert_eq!(text, "episode,other\n1,2\n");
}

#[test]
fn early_stopping_waits_for_the_validations_a_lagging_evaluator_owes() {
    // A distributed run's evaluator may fall behind its actors: patience 5 episodes at one
    // validation every 2 is 2 validations without a better one, however many episodes finish.
    let dir = tempfile::tempdir().unwrap();
    let (c, mut t, mut sink) = validating_trainer(dir.path());
    let mut src = source(&c, 3);
    while t.learn(&mut src, &mut sink).unwrap() {}
    let mut v = Scripted::new(vec![(1.0, 0.0, 300.0), (2.0, 0.0, 0.0), (3.0, 0.0, 0.0)]);
    t.validate(&mut v).unwrap();
    // Twelve episodes, no validation result yet: patience in episodes is spent, the run goes on.
    for e in 0..12 {
        assert_eq!(
            t.end_episode(&episode(e as f32)).unwrap(),
            None,
            "episode {e}"
        );
    }
    assert_eq!(t.state().episodes_since_best, 12);
    // One worse validation: still one short.
    t.validate(&mut v).unwrap();
    assert_eq!(t.end_episode(&episode(0.0)).unwrap(), None);
    // The second worse one: the next episode ends the run.
    t.validate(&mut v).unwrap();
    assert_eq!(t.state().validations_since_best, 2);
    assert_eq!(
        t.end_episode(&episode(0.0)).unwrap(),
        Some(Ending::EarlyStopping)
    );
}
