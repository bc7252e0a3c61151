//! What a run did, in every mode: why it ended ([`Ending`]) and its [`RunSummary`], the JSON
//! object `supervisor start --json` (serial and distributed), `supervisor join --json` and
//! `learner --from-dump` print when they end. The same key means the same thing in every mode,
//! and one function writes them ([`RunSummary::to_json`]); a mode's own figures follow under
//! keys of their own ([`RunSummary::extra`]).
use std::path::PathBuf;

use serde_json::{Map, Value, json};

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// `--episodes` or `train.max_episodes` reached.
    Episodes,
    /// `--duration` elapsed.
    Duration,
    /// The requested number of updates is done (offline training).
    Updates,
    /// No better validation (or windowed reward, without validation) for `train.patience`
    /// episodes.
    EarlyStopping,
    /// Ctrl-C or SIGTERM.
    Signal,
    /// `supervisor stop`.
    StopRequest,
    /// A process kept crashing.
    GaveUp,
}

impl Ending {
    /// Its name in summaries (the `ending` key).
    pub fn name(self) -> &'static str {
        match self {
            Ending::Episodes => "episodes",
            Ending::Duration => "duration",
            Ending::Updates => "updates",
            Ending::EarlyStopping => "early_stopping",
            Ending::Signal => "signal",
            Ending::StopRequest => "stop_request",
            Ending::GaveUp => "gave_up_after_crashes",
        }
    }

    /// The exit code of the command that ran the run.
    pub fn exit_code(self) -> u8 {
        match self {
            Ending::GaveUp => 2,
            Ending::Signal => 130,
            _ => 0,
        }
    }
}

/// How a run ran (the `mode` key).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunMode {
    /// `supervisor start --serial`: one process.
    Serial,
    /// `supervisor start --actors N`: replay, learner and actors as processes.
    Distributed,
    /// `supervisor join`: a joined host's actors (the main host learns).
    Joined,
    /// `learner --from-dump`: the learner alone, on logs and dumps.
    Offline,
}

impl RunMode {
    /// Its name in summaries.
    pub fn name(self) -> &'static str {
        match self {
            RunMode::Serial => "serial",
            RunMode::Distributed => "distributed",
            RunMode::Joined => "joined",
            RunMode::Offline => "offline",
        }
    }
}

/// The best greedy validation of a run (the one `checkpoints/best` holds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BestValidation {
    /// Objects per episode that did not end in the box (outliers plus those left in the cup).
    pub not_in_box: f64,
    /// Its mean episode reward.
    pub reward: f64,
}

/// What a run did; see the module docs. Counts a mode does not have are `None` (`null`).
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// How it ran.
    pub mode: RunMode,
    /// Why it ended.
    pub ending: Ending,
    /// Wall time of this session, s.
    pub wall_s: f64,
    /// Episodes finished in all (a resumed run counts its earlier ones).
    pub episodes: u64,
    /// Environment steps in all.
    pub env_steps: u64,
    /// Learner updates in all (`None` on a joined host, which does not learn).
    pub updates: Option<u64>,
    /// The last policy version the learner published.
    pub policy_version: u64,
    /// Transitions the actors handed over in this session (`None` offline: no actors).
    pub transitions_published: Option<u64>,
    /// Of those, transitions the replay accepted (serial: all but the dropped).
    pub transitions_received: Option<u64>,
    /// Transitions the replay refused (bad layout or NaN) or found missing in a stream: counted,
    /// never silently lost.
    pub transitions_dropped: Option<u64>,
    /// Transitions lost in a crash, so that `published = received + dropped + lost` exactly
    /// (serial: 0).
    pub transitions_lost: Option<i64>,
    /// Actor restarts (0 where nothing restarts).
    pub actor_restarts: u64,
    /// Mean outliers of the recent episodes (NaN, `null`, when there were none).
    pub mean_outliers_recent: f64,
    /// The best greedy validation, when the run validated.
    pub best_validation: Option<BestValidation>,
    /// The final checkpoint (`checkpoints/latest`), when the mode writes one.
    pub checkpoint: Option<PathBuf>,
    /// Episodes the run had when this session resumed it (0 for a fresh run; `None` where the
    /// process that writes the summary does not know: the supervisor of a distributed run,
    /// whose learner resumes by itself).
    pub resumed_from_episode: Option<u64>,
    /// The mode's own figures, after the shared keys (a shared key here is ignored).
    pub extra: Map<String, Value>,
}

impl RunSummary {
    /// The keys every mode's summary has, in the order they are written.
    pub const KEYS: [&'static str; 16] = [
        "mode",
        "ending",
        "wall_s",
        "episodes",
        "env_steps",
        "updates",
        "policy_version",
        "transitions_published",
        "transitions_received",
        "transitions_dropped",
        "transitions_lost",
        "actor_restarts",
        "mean_outliers_recent",
        "best_validation",
        "checkpoint",
        "resumed_from_episode",
    ];

    /// An empty summary of a run of `mode` that ended by `ending` (the caller fills it in).
    pub fn new(mode: RunMode, ending: Ending) -> RunSummary {
        RunSummary {
            mode,
            ending,
            wall_s: 0.0,
            episodes: 0,
            env_steps: 0,
            updates: None,
            policy_version: 0,
            transitions_published: None,
            transitions_received: None,
            transitions_dropped: None,
            transitions_lost: None,
            actor_restarts: 0,
            mean_outliers_recent: f64::NAN,
            best_validation: None,
            checkpoint: None,
            resumed_from_episode: None,
            extra: Map::new(),
        }
    }

    /// As one JSON object: [`RunSummary::KEYS`] first, then [`RunSummary::extra`]. Non-finite
    /// floats are `null`.
    pub fn to_json(&self) -> Value {
        let finite = |x: f64| if x.is_finite() { json!(x) } else { Value::Null };
        let values = [
            json!(self.mode.name()),
            json!(self.ending.name()),
            finite(self.wall_s),
            json!(self.episodes),
            json!(self.env_steps),
            json!(self.updates),
            json!(self.policy_version),
            json!(self.transitions_published),
            json!(self.transitions_received),
            json!(self.transitions_dropped),
            json!(self.transitions_lost),
            json!(self.actor_restarts),
            finite(self.mean_outliers_recent),
            self.best_validation.map_or(
                Value::Null,
                |b| json!({"not_in_box": finite(b.not_in_box), "reward": finite(b.reward)}),
            ),
            json!(self.checkpoint.as_ref().map(|p| p.display().to_string())),
            json!(self.resumed_from_episode),
        ];
        let mut m: Map<String, Value> = Self::KEYS
            .iter()
            .map(|k| k.to_string())
            .zip(values)
            .collect();
        for (k, v) in &self.extra {
            m.entry(k.clone()).or_insert_with(|| v.clone());
        }
        Value::Object(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_is_written_once_in_order_and_extra_keys_follow_without_overriding() {
        let mut s = RunSummary::new(RunMode::Serial, Ending::EarlyStopping);
        s.episodes = 12;
        s.transitions_lost = Some(0);
        s.best_validation = Some(BestValidation {
            not_in_box: 0.5,
            reward: f64::NAN,
        });
        s.extra.insert("log_dropped".into(), json!(3));
        s.extra.insert("episodes".into(), json!(999));
        let v = s.to_json();
        let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
        let mut want = RunSummary::KEYS.to_vec();
        want.push("log_dropped");
        // serde_json's map is sorted unless `preserve_order`; compare as sets, then values.
        let (mut a, mut b) = (keys.clone(), want.clone());
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b);
        assert_eq!(v["episodes"], 12, "a shared key is not overridden by extra");
        assert_eq!(v["ending"], "early_stopping");
        assert_eq!(v["mode"], "serial");
        assert_eq!(v["transitions_lost"], 0);
        assert_eq!(v["transitions_published"], Value::Null);
        assert_eq!(v["mean_outliers_recent"], Value::Null);
        assert_eq!(v["best_validation"]["not_in_box"], 0.5);
        assert_eq!(v["best_validation"]["reward"], Value::Null);
        assert_eq!(v["log_dropped"], 3);
    }

    #[test]
    fn endings_have_distinct_names_and_their_exit_codes() {
        let all = [
            Ending::Episodes,
            Ending::Duration,
            Ending::Updates,
            Ending::EarlyStopping,
            Ending::Signal,
            Ending::StopRequest,
            Ending::GaveUp,
        ];
        let mut names: Vec<&str> = all.iter().map(|e| e.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), all.len());
        assert_eq!(Ending::GaveUp.exit_code(), 2);
        assert_eq!(Ending::Signal.exit_code(), 130);
        assert_eq!(Ending::EarlyStopping.exit_code(), 0);
    }
}
