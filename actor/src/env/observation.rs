//! The observation (thesis §3.2): written field by field in the order of the mode's layout
//! ([`ObsMode::fields`], defined once in `pour_common::layout`), each field checked against its
//! length, so what the environment writes cannot drift from what the networks read.
use pour_common::{ObsField, ObsMode};

use super::arm::PlanePose;
use super::scene::Scene;
use super::sensors;
use super::settings::Pile;

/// What an observation is computed from.
#[derive(Clone, Copy)]
pub(super) struct ObsSource<'a> {
    /// The cup's pose in the movement plane.
    pub pose: PlanePose,
    /// Angular velocity ω, rad/s.
    pub omega: f32,
    /// The box's top centre (x, y, z), world, m: the point Δy, Δz are measured to.
    pub target: [f32; 3],
    /// The episode's scene (none before the first reset: the cameras read empty).
    pub scene: Option<&'a Scene>,
    /// The episode's pile (none before the first reset: κ reads 0).
    pub pile: Option<Pile>,
    /// Factor applied to κ.
    pub kappa_scale: f32,
    /// Cam1's placement.
    pub cam1: &'a super::sensors::cam1::Cam1Config,
    /// Cam2's placement.
    pub cam2: &'a super::sensors::cam2::Cam2Config,
    /// Cam2's reading over the last step, when its exposure is a step's (else Cam2 reads the
    /// scene now).
    pub cam2_exposure: Option<&'a [f32; super::sensors::cam2::SECTIONS]>,
    /// The amount task's request and load sensors (`None` in other modes, and before the
    /// first reset: all read 0).
    pub amount: Option<AmountReading>,
    /// Divides the three counts (`[env.amount] count_scale`).
    pub count_scale: f32,
}

/// What the amount task's observation reads, objects: the request and the two load sensors
/// after the last step (the counts the step already took).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(super) struct AmountReading {
    /// The request R.
    pub request: u32,
    /// Objects in the box.
    pub in_box: u32,
    /// Objects in the cup.
    pub in_cup: u32,
}

/// The observation of `mode`: each of the mode's fields in layout order.
pub(super) fn observe(mode: ObsMode, src: &ObsSource<'_>) -> Vec<f32> {
    let dy = src.pose.y as f32 - src.target[1];
    let dz = src.pose.z as f32 - src.target[2];
    let mut obs = Vec::with_capacity(mode.obs_dim());
    for &field in mode.fields() {
        let start = obs.len();
        match field {
            ObsField::Theta => obs.push(src.pose.theta as f32),
            ObsField::Omega => obs.push(src.omega),
            ObsField::Dy => obs.push(dy),
            ObsField::Dz => obs.push(dz),
            ObsField::Distance => obs.push((dy * dy + dz * dz).sqrt()),
            ObsField::Cam1 => match src.scene {
                Some(s) => obs.extend_from_slice(&sensors::cam1::pooled_depth(s, src.cam1)),
                None => obs.extend(std::iter::repeat_n(
                    1.0,
                    sensors::cam1::POOLED * sensors::cam1::POOLED,
                )),
            },
            ObsField::Cam2 => match (src.cam2_exposure, src.scene) {
                (Some(e), _) => obs.extend_from_slice(e),
                (None, Some(s)) => obs.extend_from_slice(&sensors::cam2::sections(s, src.cam2)),
                (None, None) => obs.extend([0.0; sensors::cam2::SECTIONS]),
            },
            ObsField::Kappa => obs.push(src.pile.map_or(0.0, |p| p.kappa()) * src.kappa_scale),
            ObsField::Request => {
                obs.push(src.amount.map_or(0.0, |a| a.request as f32) / src.count_scale)
            }
            ObsField::Load => {
                obs.push(src.amount.map_or(0.0, |a| a.in_box as f32) / src.count_scale)
            }
            ObsField::CupLoad => {
                obs.push(src.amount.map_or(0.0, |a| a.in_cup as f32) / src.count_scale)
            }
        }
        // The sensors' sizes are the layout's constants; a mismatch is a bug, not bad input.
        assert_eq!(
            obs.len() - start,
            field.dim(),
            "observation field {field:?} has the wrong length"
        );
    }
    obs
}
