//! One finished episode, the one type every component uses for it: the actor that played it,
//! the learner loop that scores it (its row of `metrics.csv`, its early-stopping score), the
//! evaluation and the scripted baselines that summarise it, the transition log that keeps it
//! (its JSON on the `/pour/episodes` topic is this type's serde form) and the wire, whose
//! `#[repr(C)]` shape is [`crate::wire::EpisodeRecord`] with its conversion beside it.
//!
//! A new episode field is added here once: the serde form carries it into the log (give it
//! `#[serde(default)]` so older logs still load), and the wire record gets a field and its two
//! lines in [`crate::wire::EpisodeRecord`]'s conversion, whose round-trip test covers it.
use serde::{Deserialize, Serialize};

use crate::config::Setting;

/// One finished episode.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Episode {
    /// The actor that ran it (0 in serial runs, evaluations and baselines).
    pub actor: u32,
    /// The actor's episode counter (from 0); in evaluations, the episode's index.
    pub episode: u64,
    /// The seed it was reset with.
    pub seed: u64,
    /// The object set it drew its pile from.
    #[serde(default)]
    pub setting: Setting,
    /// Objects dropped into the cup.
    pub objects: u32,
    /// Cube side of the pile, m (the equal-volume cube's for other shapes).
    #[serde(default)]
    pub side: f32,
    /// Objects in the box at the end.
    #[serde(default)]
    pub in_box: u32,
    /// Objects left in the cup at the end.
    #[serde(default)]
    pub in_cup: u32,
    /// Objects elsewhere at the end (the thesis's outliers).
    pub outliers: u32,
    /// Sum of the rewards (the log's key is `return`, as in its first format).
    #[serde(rename = "return")]
    pub reward: f32,
    /// Steps taken.
    pub steps: u32,
    /// Whether it ended by timeout (logs written before this field read `false`).
    #[serde(default)]
    pub truncated: bool,
    /// Policy version acting at its end (0: before any weights arrived).
    pub policy_version: u64,
    /// Where the cup centre ended, relative to the box's top centre (y toward the box side, z
    /// up), m: for a policy that holds still while pouring, where it poured. NaN when the
    /// observation did not hold it (written as `null` in the log).
    #[serde(default = "nan2", with = "nan_as_null")]
    pub end: [f32; 2],
    /// The cup's angular velocity ω at the end, rad/s: how fast it poured (ω₀ throughout for
    /// the non-visual models, which do not steer it). NaN when unknown.
    #[serde(default = "nan1", with = "nan_as_null")]
    pub end_omega: f32,
    /// The amount task's request R (`None`, and no key in the log, for pouring everything).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub request: Option<u32>,
}

impl Episode {
    /// The episode as actor `actor`'s episode `episode`, ended with weights `policy_version`
    /// (an environment knows none of the three).
    pub fn by(mut self, actor: u32, episode: u64, policy_version: u64) -> Episode {
        self.actor = actor;
        self.episode = episode;
        self.policy_version = policy_version;
        self
    }

    /// Objects not where they were asked for, what validation ranks policies by: pouring
    /// everything, the outliers and those left in the cup; pouring a request R, the box's
    /// error |in box − R| plus the outliers.
    pub fn lost(&self) -> u32 {
        self.outliers + self.off_target()
    }

    /// What [`Episode::lost`] counts besides the outliers: the objects left in the cup, or,
    /// pouring a request, the box's error |in box − R|.
    pub fn off_target(&self) -> u32 {
        self.abs_error().unwrap_or(self.in_cup)
    }

    /// The amount task's error |in box − R|, objects (`None` without a request).
    pub fn abs_error(&self) -> Option<u32> {
        self.request
            .map(|r| (i64::from(self.in_box) - i64::from(r)).unsigned_abs() as u32)
    }
}

fn nan1() -> f32 {
    f32::NAN
}

fn nan2() -> [f32; 2] {
    [f32::NAN; 2]
}

/// JSON has no NaN: serde_json writes a non-finite float as `null`, and this reads `null`
/// back as NaN.
mod nan_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// The float (or floats) with `null` for NaN.
    pub trait Nullable: Sized {
        type Wire: Serialize + for<'de> Deserialize<'de>;
        fn to_wire(&self) -> Self::Wire;
        fn from_wire(w: Self::Wire) -> Self;
    }

    impl Nullable for f32 {
        type Wire = Option<f32>;
        fn to_wire(&self) -> Option<f32> {
            self.is_finite().then_some(*self)
        }
        fn from_wire(w: Option<f32>) -> f32 {
            w.unwrap_or(f32::NAN)
        }
    }

    impl Nullable for [f32; 2] {
        type Wire = [Option<f32>; 2];
        fn to_wire(&self) -> [Option<f32>; 2] {
            self.map(|x| x.to_wire())
        }
        fn from_wire(w: [Option<f32>; 2]) -> [f32; 2] {
            w.map(f32::from_wire)
        }
    }

    pub fn serialize<T: Nullable, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
        v.to_wire().serialize(s)
    }

    pub fn deserialize<'de, T: Nullable, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
        T::Wire::deserialize(d).map(T::from_wire)
    }
}
