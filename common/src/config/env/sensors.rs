//! Where the two simulated cameras sit (`[env.cam1]`, `[env.cam2]`; thesis §3.2, §3.3.1).
use serde::{Deserialize, Serialize};

/// Where Cam1 sits and what it sees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Cam1Config {
    /// Height of the camera above the cup's rim, on its axis, m (thesis §3.2: 35 cm).
    pub above_rim: f32,
    /// Half the field of view, rad: the rim's outer edge just fits the image (ours).
    pub half_fov: f32,
    /// Distance that maps to depth 1, m: a little past the cup's bottom (ours).
    pub far: f32,
}

impl Default for Cam1Config {
    fn default() -> Self {
        Self {
            above_rim: 0.35,
            half_fov: (0.08f32 / 0.35).atan(),
            far: 0.60,
        }
    }
}

/// Where Cam2 looks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Cam2Config {
    /// Height of the band's centre above the box's centre, m (thesis §3.2: the camera is 12.5 cm
    /// higher).
    pub height_above_box: f32,
    /// Width of the view, m: 7 sections of 75 mm, each holding up to 3 cubes of 25 mm side by
    /// side (thesis: "each section can contain at most 3 horizontally-placed cuboids").
    pub width: f32,
    /// Image size in pixels (256×32); the band's height is `width · 32 / 256`.
    pub pixels: [u32; 2],
    /// What one observation's sections cover in time (thesis: one image per step).
    pub exposure: Cam2Exposure,
}

/// What one Cam2 observation covers in time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Cam2Exposure {
    /// The band as it is when the step ends (the thesis: one image per step).
    #[default]
    Instant,
    /// Each section's largest value over every physics step of the agent's step (a 1/6 s
    /// exposure; deviation). An object falls through the 66 mm band in ~30 ms, a fifth of a
    /// step, so an instant image sees a scripted pour's stream in 1–5 of its 31 observations
    /// (`cargo run --release -p pour-actor --example pour_timing`).
    Step,
}

impl Default for Cam2Config {
    fn default() -> Self {
        Self {
            height_above_box: 0.125,
            width: 7.0 * 3.0 * 0.025,
            pixels: [256, 32],
            exposure: Cam2Exposure::Instant,
        }
    }
}
