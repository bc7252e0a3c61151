//! The scene's dimensions and materials (`[env.scene]`).
use serde::{Deserialize, Serialize};

/// The scene's dimensions and materials. Defaults are the thesis's (§3.1, §3.2) unless a field
/// says otherwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneConfig {
    /// Inner diameter of the cup's rim, m (thesis §3.2: 143 mm).
    pub cup_top_diameter: f32,
    /// Inner diameter of the cup's bottom, m (thesis §3.2: 100 mm).
    pub cup_bottom_diameter: f32,
    /// Height of the cup, m (thesis §3.2: 200 mm).
    pub cup_height: f32,
    /// Thickness of the cup's wall and bottom, m. Not in the thesis ("a cup"). Ours: 10 mm. With
    /// 5 mm, objects slammed against the wall when the arm reverses at full joint speed were
    /// occasionally pushed through it (`shaking_the_cup_sideways_never_pushes_an_object_through_
    /// its_wall`); the inside, which is the thesis's cup, is unchanged.
    pub cup_wall: f32,
    /// Convex segments the cup's wall is made of; 24 keeps the polygonal inner wall within
    /// 0.6 mm of the true cone at the rim.
    pub cup_segments: usize,
    /// Inner side of the target box's square base, m (thesis §3.2: 15 cm).
    pub box_side: f32,
    /// Height of the box's walls, m (thesis §3.2: 8 cm).
    pub box_height: f32,
    /// Thickness of the box's walls and base, m (not in the thesis; 5 mm).
    pub box_wall: f32,
    /// Where the box's centre is, relative to the cup centre's start: horizontal (m, +y) and
    /// vertical (m, below). Thesis §3.2: 21 cm to the side and 41 cm below; "centre" is read as
    /// the centre of the box's volume (4 cm above its base).
    pub box_offset_y: f32,
    /// See [`SceneConfig::box_offset_y`].
    pub box_offset_below: f32,
    /// Half side of the square arena the outer walls bound, m (thesis §3.2: "outer gray walls
    /// bound the entire pouring scene"; the size is ours).
    pub arena_half: f32,
    /// Height of the arena walls, m.
    pub arena_wall_height: f32,
    /// Mass of every object, kg (thesis §3.2: 14.345 g; its code: 14.375 g).
    pub object_mass: f32,
    /// Friction coefficient of the objects (thesis §3.2: 0.06, ice). Objects combine friction
    /// with the `Min` rule, so 0.06 is what acts against every surface (rapier's default
    /// `Average` would make it 0.28 against a 0.5 surface).
    pub object_friction: f32,
    /// Friction of the cup, box, floor and walls (0.5; the `Min` rule makes it irrelevant for
    /// object contacts as long as it is ≥ the object friction).
    pub surface_friction: f32,
}

impl Default for SceneConfig {
    fn default() -> Self {
        Self {
            cup_top_diameter: 0.143,
            cup_bottom_diameter: 0.100,
            cup_height: 0.200,
            cup_wall: 0.010,
            cup_segments: 24,
            box_side: 0.150,
            box_height: 0.080,
            box_wall: 0.005,
            box_offset_y: 0.21,
            box_offset_below: 0.41,
            arena_half: 1.0,
            arena_wall_height: 0.3,
            object_mass: 0.014_345,
            object_friction: 0.06,
            surface_friction: 0.5,
        }
    }
}

impl SceneConfig {
    /// The cup's inner radius at height `z` above its bottom's inner face.
    pub fn cup_radius_at(&self, z: f32) -> f32 {
        let rb = self.cup_bottom_diameter / 2.0;
        let rt = self.cup_top_diameter / 2.0;
        rb + (rt - rb) * (z / self.cup_height).clamp(0.0, 1.0)
    }
}
