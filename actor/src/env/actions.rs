//! The action spaces (thesis §3.1, §3.3.1, §3.4.1 and Appendix A).

/// Bound of the continuous per-step displacements Δy, Δz, m (thesis §3.1: [-0.1, 0.1]).
pub const MAX_DISPLACEMENT: f32 = 0.1;
/// Bound of the continuous per-step change of angular velocity Δω, rad/s (thesis §3.1; the
/// amount task's is `[env.amount] delta_omega_max`: [`Action::continuous_within`]).
pub const MAX_DELTA_OMEGA: f32 = pour_common::config::THESIS_DELTA_OMEGA_MAX;

/// One action, already in physical units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Action {
    /// Horizontal displacement of the cup's target this step, m (+ toward the box).
    pub dy: f32,
    /// Vertical displacement of the cup's target this step, m.
    pub dz: f32,
    /// Change of the pouring angular velocity this step, rad/s (visual models only; 0 otherwise).
    pub domega: f32,
}

impl Action {
    /// A continuous action from the policy's output, clipped to the thesis's bounds. `v` holds
    /// (Δy, Δz) or (Δy, Δz, Δω); NaN components become 0 (never move on garbage).
    pub fn continuous(v: &[f32]) -> Action {
        Action::continuous_within(v, MAX_DELTA_OMEGA)
    }

    /// [`Action::continuous`] with Δω clipped to ±`domega_max` rad/s instead (the amount
    /// task's bound, [`pour_common::config::EnvConfig::delta_omega_max`]).
    pub fn continuous_within(v: &[f32], domega_max: f32) -> Action {
        let clip = |x: Option<&f32>, bound: f32| match x {
            Some(x) if x.is_finite() => x.clamp(-bound, bound),
            _ => 0.0,
        };
        Action {
            dy: clip(v.first(), MAX_DISPLACEMENT),
            dz: clip(v.get(1), MAX_DISPLACEMENT),
            domega: clip(v.get(2), domega_max),
        }
    }
}

/// The 9 discrete (Δy, Δz) actions of the non-visual Double-DQN, in the thesis's order
/// (Appendix A.1).
pub const DISCRETE_NONVISUAL: [[f32; 2]; 9] = [
    [-0.02, 0.02],
    [-0.02, -0.02],
    [-0.02, 0.0],
    [0.0, 0.02],
    [0.0, -0.02],
    [0.0, 0.0],
    [0.02, 0.02],
    [0.02, -0.02],
    [0.02, 0.0],
];

/// The 27 discrete (Δy, Δz, Δω) actions of the visual Double-DQN, in the thesis's order
/// (Appendix A.1): every combination of {-0.02, 0, 0.02}² × {-0.05, 0, 0.05}, Δω fastest.
pub const DISCRETE_VISUAL: [[f32; 3]; 27] = {
    let steps = [-0.02f32, 0.0, 0.02];
    let omegas = [-0.05f32, 0.0, 0.05];
    let mut table = [[0.0f32; 3]; 27];
    let mut i = 0;
    while i < 27 {
        table[i] = [steps[i / 9], steps[(i / 3) % 3], omegas[i % 3]];
        i += 1;
    }
    table
};

/// The action of discrete index `index` (9 for non-visual, 27 for visual), or `None` when out of
/// range.
pub fn discrete(index: usize, visual: bool) -> Option<Action> {
    if visual {
        DISCRETE_VISUAL.get(index).map(|a| Action {
            dy: a[0],
            dz: a[1],
            domega: a[2],
        })
    } else {
        DISCRETE_NONVISUAL.get(index).map(|a| Action {
            dy: a[0],
            dz: a[1],
            domega: 0.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrete_tables_match_appendix_a() {
        assert_eq!(DISCRETE_NONVISUAL.len(), 9);
        assert_eq!(DISCRETE_NONVISUAL[0], [-0.02, 0.02]);
        assert_eq!(DISCRETE_NONVISUAL[5], [0.0, 0.0]);
        assert_eq!(DISCRETE_NONVISUAL[8], [0.02, 0.0]);
        // Appendix A.1 lists the visual actions in this order.
        assert_eq!(DISCRETE_VISUAL[0], [-0.02, -0.02, -0.05]);
        assert_eq!(DISCRETE_VISUAL[1], [-0.02, -0.02, 0.0]);
        assert_eq!(DISCRETE_VISUAL[5], [-0.02, 0.0, 0.05]);
        assert_eq!(DISCRETE_VISUAL[13], [0.0, 0.0, 0.0]);
        assert_eq!(DISCRETE_VISUAL[26], [0.02, 0.02, 0.05]);
        // all distinct
        for (i, a) in DISCRETE_VISUAL.iter().enumerate() {
            assert!(!DISCRETE_VISUAL[..i].contains(a), "{a:?} twice");
        }
        for (i, a) in DISCRETE_NONVISUAL.iter().enumerate() {
            assert!(!DISCRETE_NONVISUAL[..i].contains(a), "{a:?} twice");
        }
        assert!(discrete(9, false).is_none() && discrete(27, true).is_none());
        assert_eq!(discrete(3, false).unwrap().dz, 0.02);
    }

    #[test]
    fn the_still_action_of_the_config_is_the_zero_action() {
        // Double-DQN's `still_bias` names its action by index (pour_common, which cannot see
        // these tables); the index must be the one that neither moves nor turns.
        for mode in [
            pour_common::ObsMode::NonvisualKappa,
            pour_common::ObsMode::Structural,
        ] {
            let a = discrete(mode.discrete_still_action(), mode.visual()).unwrap();
            assert_eq!(a, Action::default(), "{mode:?}");
        }
    }

    #[test]
    fn continuous_actions_are_clipped_and_nan_is_ignored() {
        let a = Action::continuous(&[0.5, -0.03, f32::NAN]);
        assert_eq!(
            a,
            Action {
                dy: 0.1,
                dz: -0.03,
                domega: 0.0
            }
        );
        let a = Action::continuous(&[0.0, 0.0, -1.0]);
        assert_eq!(a.domega, -0.1);
    }
}
