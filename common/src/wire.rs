//! Records that cross process boundaries through iceoryx2 shared memory.
//!
//! Every type here is `#[repr(C)]`, holds no pointers, derives `ZeroCopySend` and carries a stable
//! `type_name`, so two processes built from the same sources agree on its layout and iceoryx2
//! refuses to connect ports whose payload types differ.
use iceoryx2::prelude::ZeroCopySend;

use crate::config::Setting;

/// A self-checking record used to prove a transport end to end (the wiring test and
/// `supervisor selfcheck`): it carries its sequence number, its sender and a payload derived from
/// both, so the receiver can tell a lost, reordered or corrupted record from a good one.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::ProbeRecord.v1")]
#[repr(C)]
pub struct ProbeRecord {
    /// Position of this record in the sender's stream, from 0.
    pub seq: u64,
    /// Process id of the sender.
    pub sender_pid: u32,
    /// Explicit padding so the layout has no implicit holes.
    pub _pad: u32,
    /// Payload: `values[i] = seq as f32 * 0.5 + i as f32`.
    pub values: [f32; 8],
    /// FNV-1a hash of `seq`, `sender_pid` and the payload bits.
    pub checksum: u64,
}

impl ProbeRecord {
    /// The record a sender with `sender_pid` publishes at position `seq`.
    pub fn new(seq: u64, sender_pid: u32) -> Self {
        let mut values = [0.0f32; 8];
        for (i, v) in values.iter_mut().enumerate() {
            *v = seq as f32 * 0.5 + i as f32;
        }
        let mut r = Self {
            seq,
            sender_pid,
            _pad: 0,
            values,
            checksum: 0,
        };
        r.checksum = r.compute_checksum();
        r
    }

    /// The checksum the record's fields imply.
    pub fn compute_checksum(&self) -> u64 {
        let mut h = Fnv1a::new();
        h.write(&self.seq.to_le_bytes());
        h.write(&self.sender_pid.to_le_bytes());
        for v in &self.values {
            h.write(&v.to_bits().to_le_bytes());
        }
        h.finish()
    }

    /// Whether the record is the one [`ProbeRecord::new`] makes for its `seq` and sender.
    pub fn is_intact(&self) -> bool {
        *self == Self::new(self.seq, self.sender_pid)
    }
}

/// Largest observation a transition record carries: the largest mode's (cam1-cam2: 268).
pub const MAX_OBS: usize = crate::layout::max_obs_dim();
/// Largest stored action: the largest continuous one (Δy, Δz, Δω).
pub const MAX_ACTION: usize = crate::layout::max_action_dim();

/// A transition on the wire (actor → replay): fixed size, so one publisher serves every
/// observation mode; `obs_dim` and `action_dim` say how much of each array is used. The rest is
/// zero.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::TransitionRecord.v2")]
#[repr(C)]
pub struct TransitionRecord {
    /// The actor's id.
    pub actor: u32,
    /// Step within the episode.
    pub step: u32,
    /// The actor's episode counter.
    pub episode: u64,
    /// Policy version that chose the action.
    pub policy_version: u64,
    /// Position in the actor's stream since it started (the replay checks for gaps).
    pub seq: u64,
    /// Used length of `obs` and `next_obs`.
    pub obs_dim: u16,
    /// Used length of `action`.
    pub action_dim: u16,
    /// Bit 0: terminated; bit 1: truncated.
    pub flags: u32,
    /// Reward of the step.
    pub reward: f32,
    /// The action (physical units, or the discrete index).
    pub action: [f32; MAX_ACTION],
    /// Observation before the step.
    pub obs: [f32; MAX_OBS],
    /// Observation after the step.
    pub next_obs: [f32; MAX_OBS],
}

// The record has no padding at all (every byte is a field's), so its bytes are all
// initialised and its size is the sum of its fields': 44 bytes of fixed fields, the action,
// two observations.
const _: () = assert!(
    size_of::<TransitionRecord>() == 44 + 4 * MAX_ACTION + 8 * MAX_OBS,
    "TransitionRecord gained padding: reorder its fields"
);

/// A wire record that does not decode.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    /// A length field is beyond the record's arrays.
    #[error("record claims {field} = {value}, more than the {max} it can carry")]
    Length {
        /// Which field.
        field: &'static str,
        /// Its value.
        value: usize,
        /// The array's size.
        max: usize,
    },
    /// Unknown flag bits.
    #[error("record has unknown flag bits {0:#x}")]
    Flags(u32),
    /// A field that holds one of a few values holds another.
    #[error("record has {field} = {value}, which names nothing")]
    Value {
        /// Which field.
        field: &'static str,
        /// Its value.
        value: u32,
    },
}

impl TransitionRecord {
    /// Encodes a transition; refuses one too large for the record.
    pub fn encode(t: &crate::Transition, seq: u64) -> Result<TransitionRecord, WireError> {
        let mut r = TransitionRecord::zeroed();
        r.write(t, seq)?;
        Ok(r)
    }

    /// An all-zero record.
    pub fn zeroed() -> TransitionRecord {
        TransitionRecord {
            actor: 0,
            step: 0,
            episode: 0,
            policy_version: 0,
            seq: 0,
            obs_dim: 0,
            action_dim: 0,
            flags: 0,
            reward: 0.0,
            action: [0.0; MAX_ACTION],
            obs: [0.0; MAX_OBS],
            next_obs: [0.0; MAX_OBS],
        }
    }

    /// Overwrites this record in place with `t` (used on loaned shared memory: no copy of the
    /// whole record through the stack).
    pub fn write(&mut self, t: &crate::Transition, seq: u64) -> Result<(), WireError> {
        let check = |field, value: usize, max| {
            if value > max {
                Err(WireError::Length { field, value, max })
            } else {
                Ok(())
            }
        };
        check("obs_dim", t.obs.len(), MAX_OBS)?;
        check("next_obs", t.next_obs.len(), MAX_OBS)?;
        check("action_dim", t.action.len(), MAX_ACTION)?;
        if t.next_obs.len() != t.obs.len() {
            return Err(WireError::Length {
                field: "next_obs",
                value: t.next_obs.len(),
                max: t.obs.len(),
            });
        }
        let d = t.obs.len();
        self.actor = t.actor;
        self.step = t.step;
        self.episode = t.episode;
        self.policy_version = t.policy_version;
        self.seq = seq;
        self.obs_dim = d as u16;
        self.action_dim = t.action.len() as u16;
        self.flags = u32::from(t.terminated) | (u32::from(t.truncated) << 1);
        self.reward = t.reward;
        self.action = [0.0; MAX_ACTION];
        self.action[..t.action.len()].copy_from_slice(&t.action);
        self.obs[..d].copy_from_slice(&t.obs);
        self.obs[d..].fill(0.0);
        self.next_obs[..d].copy_from_slice(&t.next_obs);
        self.next_obs[d..].fill(0.0);
        Ok(())
    }

    /// Decodes; refuses lengths beyond the arrays and unknown flags (wire data is never
    /// trusted).
    pub fn decode(&self) -> Result<crate::Transition, WireError> {
        let (d, a) = (self.obs_dim as usize, self.action_dim as usize);
        if d > MAX_OBS {
            return Err(WireError::Length {
                field: "obs_dim",
                value: d,
                max: MAX_OBS,
            });
        }
        if a > MAX_ACTION {
            return Err(WireError::Length {
                field: "action_dim",
                value: a,
                max: MAX_ACTION,
            });
        }
        if self.flags & !0b11 != 0 {
            return Err(WireError::Flags(self.flags));
        }
        Ok(crate::Transition {
            obs: self.obs[..d].to_vec(),
            action: self.action[..a].to_vec(),
            reward: self.reward,
            next_obs: self.next_obs[..d].to_vec(),
            terminated: self.flags & 1 != 0,
            truncated: self.flags & 2 != 0,
            actor: self.actor,
            episode: self.episode,
            step: self.step,
            policy_version: self.policy_version,
        })
    }
}

/// A finished episode on the wire (actor → replay, for the log's `/pour/episodes` topic): the
/// `#[repr(C)]` shape of [`crate::Episode`], converted by [`EpisodeRecord::new`] and
/// [`EpisodeRecord::episode`].
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::EpisodeRecord.v4")]
#[repr(C)]
pub struct EpisodeRecord {
    /// The actor.
    pub actor: u32,
    /// Objects of the episode.
    pub objects: u32,
    /// The actor's episode counter.
    pub episode: u64,
    /// Reset seed.
    pub seed: u64,
    /// Policy version at its end.
    pub policy_version: u64,
    /// Objects in the box.
    pub in_box: u32,
    /// Objects left in the cup.
    pub in_cup: u32,
    /// Outliers.
    pub outliers: u32,
    /// Steps.
    pub steps: u32,
    /// Object size, m.
    pub side: f32,
    /// Sum of rewards.
    pub reward: f32,
    /// 0 training, 1 testing.
    pub setting: u32,
    /// 1 when it ended by timeout.
    pub truncated: u32,
    /// Where the cup centre ended (y, z), m.
    pub end: [f32; 2],
    /// ω at the end, rad/s.
    pub end_omega: f32,
    /// The amount task's request R; 0: none (a request is at least 1).
    pub request: u32,
}

// No implicit padding (the bridge sends the record as its bytes).
const _: () = assert!(size_of::<EpisodeRecord>() == 4 * 2 + 8 * 3 + 4 * 8 + 4 * 4);

impl EpisodeRecord {
    /// The record of `e`.
    pub fn new(e: &crate::Episode) -> EpisodeRecord {
        EpisodeRecord {
            actor: e.actor,
            objects: e.objects,
            episode: e.episode,
            seed: e.seed,
            policy_version: e.policy_version,
            in_box: e.in_box,
            in_cup: e.in_cup,
            outliers: e.outliers,
            steps: e.steps,
            side: e.side,
            reward: e.reward,
            setting: u32::from(e.setting == Setting::Testing),
            truncated: u32::from(e.truncated),
            end: e.end,
            end_omega: e.end_omega,
            request: e.request.unwrap_or(0),
        }
    }

    /// The episode it carries; refuses unknown values of its flag fields (wire data is never
    /// trusted).
    pub fn episode(&self) -> Result<crate::Episode, WireError> {
        let setting = match self.setting {
            0 => Setting::Training,
            1 => Setting::Testing,
            v => {
                return Err(WireError::Value {
                    field: "setting",
                    value: v,
                });
            }
        };
        if self.truncated > 1 {
            return Err(WireError::Value {
                field: "truncated",
                value: self.truncated,
            });
        }
        Ok(crate::Episode {
            actor: self.actor,
            episode: self.episode,
            seed: self.seed,
            setting,
            objects: self.objects,
            side: self.side,
            in_box: self.in_box,
            in_cup: self.in_cup,
            outliers: self.outliers,
            reward: self.reward,
            steps: self.steps,
            truncated: self.truncated != 0,
            policy_version: self.policy_version,
            end: self.end,
            end_omega: self.end_omega,
            request: (self.request > 0).then_some(self.request),
        })
    }
}

/// A count of refused wire records, reported as it grows (at the 1st, 2nd, 4th, 8th … refusal:
/// never silently, never a flood).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Refusals {
    /// Records refused so far.
    pub count: u64,
}

impl Refusals {
    /// Counts one refusal of `what` by `who` for `err`, and reports it on stderr when the count
    /// reaches a power of two.
    pub fn note(&mut self, who: &str, what: &str, err: &dyn std::fmt::Display) {
        self.count += 1;
        if self.count.is_power_of_two() {
            eprintln!("{who}: refused {what} ({err}); {} so far", self.count);
        }
    }
}

/// FNV-1a, 64 bit: a small, dependency-free checksum for wire records (not cryptographic).
#[derive(Debug, Clone, Copy)]
pub struct Fnv1a(u64);

impl Fnv1a {
    /// A hasher in its initial state.
    pub fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    /// Feeds bytes.
    pub fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// The hash of everything fed so far.
    pub fn finish(&self) -> u64 {
        self.0
    }
}

impl Default for Fnv1a {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_the_published_test_vector() {
        // FNV-1a 64 of "a" is 0xaf63dc4c8601ec8c (reference vectors of the FNV authors).
        let mut h = Fnv1a::new();
        h.write(b"a");
        assert_eq!(h.finish(), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn transitions_round_trip_and_bad_records_are_refused() {
        let t = crate::Transition {
            obs: vec![0.5; 13],
            action: vec![0.01, -0.02, 0.1],
            reward: -2.5,
            next_obs: vec![0.25; 13],
            terminated: false,
            truncated: true,
            actor: 3,
            episode: 9,
            step: 79,
            policy_version: 41,
        };
        let r = TransitionRecord::encode(&t, 5).unwrap();
        assert_eq!((r.seq, r.flags), (5, 2));
        assert_eq!(r.decode().unwrap(), t);
        let mut bad = r;
        bad.obs_dim = 400;
        assert!(
            bad.decode()
                .unwrap_err()
                .to_string()
                .contains("obs_dim = 400")
        );
        let mut bad = r;
        bad.flags = 4;
        assert!(bad.decode().is_err());
        let big = crate::Transition {
            obs: vec![0.0; 300],
            next_obs: vec![0.0; 300],
            ..t
        };
        assert!(TransitionRecord::encode(&big, 0).is_err());
    }

    #[test]
    fn episodes_round_trip_through_the_record_and_bad_flags_are_refused() {
        let e = crate::Episode {
            actor: 2,
            episode: 17,
            seed: 99,
            setting: Setting::Testing,
            objects: 43,
            side: 0.02,
            in_box: 40,
            in_cup: 1,
            outliers: 2,
            reward: -12.5,
            steps: 31,
            truncated: true,
            policy_version: 8,
            end: [0.05, -0.2],
            end_omega: -0.4,
            request: Some(12),
        };
        let r = EpisodeRecord::new(&e);
        assert_eq!(r.episode().unwrap(), e);
        assert_eq!(EpisodeRecord::new(&r.episode().unwrap()), r);
        let train = crate::Episode {
            setting: Setting::Training,
            truncated: false,
            request: None,
            ..e
        };
        assert_eq!(EpisodeRecord::new(&train).episode().unwrap(), train);
        for (setting, truncated) in [(2, 0), (0, 7)] {
            let bad = EpisodeRecord {
                setting,
                truncated,
                ..r
            };
            assert!(matches!(bad.episode(), Err(WireError::Value { .. })));
        }
    }

    #[test]
    fn a_corrupted_probe_is_detected() {
        let good = ProbeRecord::new(7, 42);
        assert!(good.is_intact());
        let mut bad = good;
        bad.values[3] += 1.0;
        assert!(!bad.is_intact());
        let mut bad = good;
        bad.checksum ^= 1;
        assert!(!bad.is_intact());
    }
}
