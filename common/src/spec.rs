//! The names every process and config agree on: which algorithm trains and what the agent sees.
use std::fmt;
use std::str::FromStr;

/// The learning algorithm (thesis §3.3–3.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Algo {
    /// Twin Delayed DDPG: twin critics, delayed actor, target policy smoothing.
    #[default]
    Td3,
    /// Deep Deterministic Policy Gradient: one critic, actor every update.
    Ddpg,
    /// Double Deep Q-Network over the discrete actions of the thesis's Appendix A.
    Ddqn,
}

/// What the agent observes (thesis §3.2); each mode has a fixed observation layout
/// ([`ObsMode::fields`], in [`crate::layout`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum ObsMode {
    /// θ, ω, Δx, s.
    Nonvisual,
    /// θ, ω, Δx, s and κ (the surface-to-volume ratio): the thesis's headline model.
    #[default]
    NonvisualKappa,
    /// Non-visual state plus the wrist depth camera (Cam1, 16×16).
    Cam1,
    /// Non-visual state plus the side cross-section camera (Cam2, 7 sections).
    Cam2,
    /// Non-visual state plus both cameras.
    Cam1Cam2,
    /// The structural encoding: Cam2 plus κ.
    Structural,
    /// The requested-amount task (issue 35): the non-visual state, the request R, the box's and
    /// the cup's load sensors (in objects, scaled), and κ; the agent steers Δω too
    /// (`[env.amount]`).
    Amount,
}

/// A name that is not one of the known values.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} {given:?}; expected one of: {expected}")]
pub struct UnknownName {
    kind: &'static str,
    given: String,
    expected: String,
}

macro_rules! named_enum {
    ($ty:ident, $kind:literal, [$($variant:ident => $name:literal),+ $(,)?]) => {
        impl $ty {
            /// Every value, in declaration order.
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];

            /// The name used on the command line, in configs and on the wire.
            pub fn name(self) -> &'static str {
                match self {
                    $($ty::$variant => $name),+
                }
            }
        }

        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }

        impl FromStr for $ty {
            type Err = UnknownName;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                $ty::ALL
                    .iter()
                    .copied()
                    .find(|v| v.name() == s)
                    .ok_or_else(|| UnknownName {
                        kind: $kind,
                        given: s.to_owned(),
                        expected: $ty::ALL.iter().map(|v| v.name()).collect::<Vec<_>>().join(", "),
                    })
            }
        }
    };
}

named_enum!(Algo, "algorithm", [Td3 => "td3", Ddpg => "ddpg", Ddqn => "ddqn"]);
named_enum!(ObsMode, "observation mode", [
    Nonvisual => "nonvisual",
    NonvisualKappa => "nonvisual-kappa",
    Cam1 => "cam1",
    Cam2 => "cam2",
    Cam1Cam2 => "cam1-cam2",
    Structural => "structural",
    Amount => "amount",
]);

impl ObsMode {
    /// Whether the mode also controls Δω: the camera modes (thesis §3.3 vs §3.4) and the
    /// requested-amount task, which must turn the cup back to stop a flow.
    pub const fn visual(self) -> bool {
        !matches!(self, ObsMode::Nonvisual | ObsMode::NonvisualKappa)
    }

    /// Continuous action dimension: (Δy, Δz) or (Δy, Δz, Δω).
    pub const fn action_dim(self) -> usize {
        if self.visual() { 3 } else { 2 }
    }

    /// Discrete actions of Double-DQN (Appendix A): 9 or 27.
    pub fn discrete_actions(self) -> usize {
        if self.visual() { 27 } else { 9 }
    }

    /// Index of the discrete action that neither moves the cup nor changes ω, in the thesis's
    /// order (Appendix A.1): 5 of the 9, 13 of the 27. The actor's action tables are checked
    /// against it.
    pub fn discrete_still_action(self) -> usize {
        if self.visual() { 13 } else { 5 }
    }
}

impl Algo {
    /// Whether the algorithm acts on the discrete action tables (Double-DQN).
    pub fn discrete(self) -> bool {
        matches!(self, Algo::Ddqn)
    }

    /// Width of an action as stored in a transition: the continuous dimension, or 1 (the
    /// discrete index as f32).
    pub fn stored_action_dim(self, obs: ObsMode) -> usize {
        if self.discrete() { 1 } else { obs.action_dim() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_list_the_choices() {
        for a in Algo::ALL {
            assert_eq!(a.name().parse::<Algo>(), Ok(*a));
        }
        for m in ObsMode::ALL {
            assert_eq!(m.to_string().parse::<ObsMode>(), Ok(*m));
        }
        let err = "td4".parse::<Algo>().unwrap_err().to_string();
        assert!(
            err.contains("td4") && err.contains("td3, ddpg, ddqn"),
            "{err}"
        );
        assert!(
            "Cam1".parse::<ObsMode>().is_err(),
            "names are case-sensitive"
        );
    }

    #[test]
    fn action_dimensions_follow_the_mode_and_algorithm() {
        assert_eq!(Algo::Ddqn.stored_action_dim(ObsMode::Cam2), 1);
        assert_eq!(Algo::Td3.stored_action_dim(ObsMode::Cam2), 3);
        assert_eq!(ObsMode::NonvisualKappa.discrete_actions(), 9);
    }
}
