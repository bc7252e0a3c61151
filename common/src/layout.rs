//! The observation layout (thesis §3.2), defined once: for each [`ObsMode`], the ordered list of
//! named fields the environment writes ([`ObsMode::fields`]). Every size is derived from it: a
//! mode's dimension, the per-value names, the networks' split ([`ObsLayout`]) and the wire's
//! [`MAX_OBS`](crate::wire::MAX_OBS).
use crate::spec::ObsMode;

/// Cells per side of Cam1's pooled depth image (thesis §3.3.1.1: 128×128 pooled to 16×16).
pub const CAM1_POOLED: usize = 16;
/// Cam1's values in an observation: the pooled image, row-major.
pub const CAM1_DIM: usize = CAM1_POOLED * CAM1_POOLED;
/// Cam2's sections across the box (thesis §3.2: 7).
pub const CAM2_SECTIONS: usize = 7;
/// Cam2's values in an observation: one per section.
pub const CAM2_DIM: usize = CAM2_SECTIONS;

/// One named field of an observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObsField {
    /// Rotation angle θ of the cup, rad (≤ 0).
    Theta,
    /// Angular velocity ω, rad/s.
    Omega,
    /// Cup centre minus the box's top centre along y, m.
    Dy,
    /// Cup centre minus the box's top centre along z, m.
    Dz,
    /// Distance s of the cup centre to the box's top centre, √(Δy² + Δz²), m.
    Distance,
    /// Cam1's pooled depths, `CAM1_POOLED × CAM1_POOLED` row-major, 0..1.
    Cam1,
    /// Cam2's sections, `CAM2_SECTIONS` values.
    Cam2,
    /// κ, the pile's surface-to-volume ratio, scaled (`EnvConfig::kappa_scale`).
    Kappa,
    /// The requested amount R, objects ÷ `[env.amount] count_scale` (the amount task).
    Request,
    /// The box's load sensor: objects in the box ÷ `[env.amount] count_scale` (the amount
    /// task).
    Load,
    /// The cup's load (the wrist's force sensor): objects in the cup ÷ `[env.amount]
    /// count_scale` (the amount task). With the box's, it tells what is in flight.
    CupLoad,
}

/// The non-visual state every mode starts with: θ, ω, Δy, Δz, s.
pub const STATE_FIELDS: [ObsField; 5] = [
    ObsField::Theta,
    ObsField::Omega,
    ObsField::Dy,
    ObsField::Dz,
    ObsField::Distance,
];

/// Non-visual state length (θ, ω, Δy, Δz, s).
pub const STATE_DIM: usize = dim_of(&STATE_FIELDS);

impl ObsField {
    /// Number of values the field takes.
    pub const fn dim(self) -> usize {
        match self {
            ObsField::Cam1 => CAM1_DIM,
            ObsField::Cam2 => CAM2_DIM,
            _ => 1,
        }
    }

    /// Whether the field is part of the non-visual state ([`STATE_FIELDS`]).
    pub const fn is_state(self) -> bool {
        matches!(
            self,
            ObsField::Theta | ObsField::Omega | ObsField::Dy | ObsField::Dz | ObsField::Distance
        )
    }

    /// Whether the field is one of the amount task's counts (R, the box's and the cup's loads),
    /// which the state branch reads after the state.
    pub const fn is_task(self) -> bool {
        matches!(self, ObsField::Request | ObsField::Load | ObsField::CupLoad)
    }

    /// The field's name (and the name of its value, for one-value fields).
    pub const fn name(self) -> &'static str {
        match self {
            ObsField::Theta => "theta",
            ObsField::Omega => "omega",
            ObsField::Dy => "dy",
            ObsField::Dz => "dz",
            ObsField::Distance => "s",
            ObsField::Cam1 => "cam1",
            ObsField::Cam2 => "cam2",
            ObsField::Kappa => "kappa",
            ObsField::Request => "request",
            ObsField::Load => "load",
            ObsField::CupLoad => "cup_load",
        }
    }

    /// Names of the field's values in order: the field's name, or `cam1_{row}_{col}` and
    /// `cam2_{k}`.
    pub fn value_names(self) -> Vec<String> {
        match self {
            ObsField::Cam1 => (0..CAM1_POOLED)
                .flat_map(|r| (0..CAM1_POOLED).map(move |c| format!("cam1_{r}_{c}")))
                .collect(),
            ObsField::Cam2 => (0..CAM2_SECTIONS).map(|k| format!("cam2_{k}")).collect(),
            _ => vec![self.name().to_owned()],
        }
    }
}

/// Total length of `fields`.
const fn dim_of(fields: &[ObsField]) -> usize {
    let mut n = 0;
    let mut i = 0;
    while i < fields.len() {
        n += fields[i].dim();
        i += 1;
    }
    n
}

/// A mode's field list: the state, then `$extra`.
macro_rules! state_then {
    ($($extra:ident),*) => {
        &[
            ObsField::Theta,
            ObsField::Omega,
            ObsField::Dy,
            ObsField::Dz,
            ObsField::Distance,
            $(ObsField::$extra),*
        ]
    };
}

impl ObsMode {
    /// The fields of this mode's observation, in the order the environment writes them.
    pub const fn fields(self) -> &'static [ObsField] {
        match self {
            ObsMode::Nonvisual => state_then!(),
            ObsMode::NonvisualKappa => state_then!(Kappa),
            ObsMode::Cam1 => state_then!(Cam1),
            ObsMode::Cam2 => state_then!(Cam2),
            ObsMode::Cam1Cam2 => state_then!(Cam1, Cam2),
            ObsMode::Structural => state_then!(Cam2, Kappa),
            // The task's two counts join the state branch (they come before the cameras and κ).
            ObsMode::Amount => state_then!(Request, Load, CupLoad, Kappa),
        }
    }

    /// The observation's dimension (sum of its fields' lengths).
    pub const fn obs_dim(self) -> usize {
        dim_of(self.fields())
    }

    /// Names of the observation's values, in order (one per value).
    pub fn observation_names(self) -> Vec<String> {
        self.fields().iter().flat_map(|f| f.value_names()).collect()
    }

    /// The observation layout of this mode, summarised for the networks.
    pub const fn layout(self) -> ObsLayout {
        let fields = self.fields();
        let mut l = ObsLayout {
            state: 0,
            cam1: 0,
            cam2: 0,
            kappa: false,
            fields,
        };
        let mut i = 0;
        while i < fields.len() {
            match fields[i] {
                ObsField::Cam1 => l.cam1 += ObsField::Cam1.dim(),
                ObsField::Cam2 => l.cam2 += ObsField::Cam2.dim(),
                ObsField::Kappa => l.kappa = true,
                f => l.state += f.dim(),
            }
            i += 1;
        }
        l
    }
}

/// Largest observation of any mode (cam1-cam2: 268).
pub const fn max_obs_dim() -> usize {
    let mut max = 0;
    let mut i = 0;
    while i < ObsMode::ALL.len() {
        let d = ObsMode::ALL[i].obs_dim();
        if d > max {
            max = d;
        }
        i += 1;
    }
    max
}

/// Largest continuous action of any mode ((Δy, Δz, Δω): 3).
pub const fn max_action_dim() -> usize {
    let mut max = 0;
    let mut i = 0;
    while i < ObsMode::ALL.len() {
        let d = ObsMode::ALL[i].action_dim();
        if d > max {
            max = d;
        }
        i += 1;
    }
    max
}

/// Where each part of a mode's observation sits, as the networks split it: the non-visual state
/// (with the amount task's R and load) first, then Cam1's pooled depths, Cam2's sections, κ, each where [`ObsMode::fields`] puts it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ObsLayout {
    /// Length of the state branch's input: [`STATE_DIM`], plus 3 in the amount task (R and the
    /// two loads).
    pub state: usize,
    /// Cam1 values (0 or [`CAM1_DIM`]).
    pub cam1: usize,
    /// Cam2 sections (0 or [`CAM2_DIM`]).
    pub cam2: usize,
    /// Whether κ is in the observation.
    pub kappa: bool,
    fields: &'static [ObsField],
}

impl ObsLayout {
    /// The fields, in order.
    pub fn fields(&self) -> &'static [ObsField] {
        self.fields
    }

    /// Total dimension.
    pub fn dim(&self) -> usize {
        dim_of(self.fields)
    }

    /// Offset of `field`'s first value, if the observation has it.
    pub fn offset(&self, field: ObsField) -> Option<usize> {
        let i = self.fields.iter().position(|f| *f == field)?;
        Some(dim_of(&self.fields[..i]))
    }

    /// Offset of Cam1's first value (meaningful when `cam1 > 0`; otherwise the dimension).
    pub fn cam1_offset(&self) -> usize {
        self.offset(ObsField::Cam1).unwrap_or(self.dim())
    }

    /// Offset of Cam2's first section (meaningful when `cam2 > 0`; otherwise the dimension).
    pub fn cam2_offset(&self) -> usize {
        self.offset(ObsField::Cam2).unwrap_or(self.dim())
    }

    /// Offset of κ (meaningful when `kappa`; otherwise the dimension).
    pub fn kappa_offset(&self) -> usize {
        self.offset(ObsField::Kappa).unwrap_or(self.dim())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_have_the_documented_dimensions() {
        let dims: Vec<usize> = ObsMode::ALL.iter().map(|m| m.layout().dim()).collect();
        assert_eq!(dims, [5, 6, 261, 12, 268, 13, 9]);
        let a = ObsMode::Amount.layout();
        assert_eq!(
            (a.state, a.offset(ObsField::Request), a.kappa_offset()),
            (8, Some(5), 8)
        );
        let l = ObsMode::Structural.layout();
        assert_eq!((l.cam2_offset(), l.kappa_offset()), (5, 12));
        assert_eq!(ObsMode::Cam1Cam2.layout().cam2_offset(), 261);
        assert_eq!(max_obs_dim(), 268);
        assert_eq!(max_action_dim(), 3);
        assert_eq!((STATE_DIM, CAM1_DIM, CAM2_DIM), (5, 256, 7));
    }

    /// The networks take the state as the observation's prefix; the summary agrees with the
    /// field list in every mode.
    #[test]
    fn every_mode_starts_with_the_state_and_its_summary_matches_its_fields() {
        for &mode in ObsMode::ALL {
            let fields = mode.fields();
            let l = mode.layout();
            assert_eq!(&fields[..STATE_FIELDS.len()], &STATE_FIELDS, "{mode}");
            assert!(fields[STATE_FIELDS.len()..].iter().all(|f| !f.is_state()));
            let task = fields.iter().filter(|f| f.is_task()).count();
            assert_eq!(l.state, STATE_DIM + task, "{mode}");
            // The task's fields follow the state at once: the state branch reads a prefix.
            assert!(
                fields[STATE_FIELDS.len()..STATE_FIELDS.len() + task]
                    .iter()
                    .all(|f| f.is_task()),
                "{mode}"
            );
            assert_eq!(l.dim(), mode.obs_dim());
            assert_eq!(
                l.dim(),
                l.state + l.cam1 + l.cam2 + usize::from(l.kappa),
                "{mode}"
            );
            assert_eq!(l.cam1 > 0, l.offset(ObsField::Cam1).is_some());
            if l.cam1 > 0 {
                assert_eq!(l.cam1_offset(), l.state);
            }
            if l.cam2 > 0 {
                assert_eq!(l.cam2_offset(), l.state + l.cam1);
            }
            if l.kappa {
                assert_eq!(l.kappa_offset(), l.dim() - 1, "κ is last");
            }
        }
    }

    #[test]
    fn names_follow_the_fields() {
        let names = ObsMode::Cam1Cam2.observation_names();
        assert_eq!(names.len(), 268);
        assert_eq!(&names[..6], ["theta", "omega", "dy", "dz", "s", "cam1_0_0"]);
        assert_eq!(names[5 + 17], "cam1_1_1", "row-major");
        assert_eq!(names[261], "cam2_0");
        assert_eq!(names[267], "cam2_6");
        assert_eq!(
            ObsMode::Structural.observation_names().last().unwrap(),
            "kappa"
        );
        for &mode in ObsMode::ALL {
            assert_eq!(mode.observation_names().len(), mode.obs_dim());
        }
    }
}
