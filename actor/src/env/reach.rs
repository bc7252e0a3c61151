//! Where the cup may go without touching the scene: the movement square minus the positions
//! from which the tilting cup would cut into the box, its walls or the floor.
//!
//! The cup is a kinematic body, so rapier moves it through fixed bodies without a contact. A
//! pour from just above the box's near wall would then score well *because* the cup's rim passes
//! through the wall. A real arm stops there, so the environment clips such targets the way it
//! clips targets outside the square (counted in β, thesis §3.3.1) — a deviation of ours; the
//! thesis's scene never needed it because its square lay well above the box.
//!
//! The rule works per step, as a collision-aware controller would. A step first moves the cup at
//! its current tilt, then turns the wrist about its axis, which stays put, at the step's ω. So a
//! target is allowed when, with the wrist axis where the target puts it, the cup clears every
//! fixed collider at every tilt between the current one and the one the step ends at (ω times
//! the step's duration further); the episode's end holds the cup at that last tilt. A target
//! below that is raised to the lowest allowed height. Clearance only grows with height
//! (everything fixed lies below the task region), so for each tilt the allowed set is everything
//! above a floor curve `z_axis ≥ floor(y_axis)`, found by bisection on a grid of `y` and tilts
//! and stored as a table.
use rapier3d::parry::bounding_volume::{Aabb, BoundingVolume};
use rapier3d::parry::shape::Shape;
use rapier3d::prelude::*;

use super::arm::PlanePose;
use super::physics::to_rapier;
use super::scene::Scene;

/// Spacing of the floor table along y (m).
const STEP_Y: f32 = 0.0025;
/// Bisection stops when the interval is this short (m).
const TOLERANCE_Z: f32 = 0.0005;
/// Spacing of the tilts checked (rad, 2°): the cup's outermost point moves ≤ 6 mm between two
/// samples and the lowest point's depth is flat near its extreme, well inside [`MARGIN`].
const STEP_TILT: f32 = 2.0 * std::f32::consts::PI / 180.0;
/// Clearance added above the floor found (m).
pub const MARGIN: f32 = 0.002;

/// The cup's colliders against the scene's fixed ones, with bounding boxes to skip far pairs.
pub struct Clearance<'a> {
    cup: Vec<(Pose, &'a dyn Shape)>,
    fixed: Vec<(Pose, &'a dyn Shape, Aabb)>,
}

impl<'a> Clearance<'a> {
    /// The cup and the fixed colliders of `scene`.
    pub fn of(scene: &'a Scene) -> Clearance<'a> {
        let world = &scene.world;
        let cup = world.bodies[scene.cup]
            .colliders()
            .iter()
            .map(|h| {
                let c = &world.colliders[*h];
                (
                    c.position_wrt_parent().copied().unwrap_or_default(),
                    c.shape(),
                )
            })
            .collect();
        let fixed = world
            .colliders
            .iter()
            .filter(|(_, c)| {
                c.parent()
                    .is_some_and(|b| world.bodies[b].body_type() == RigidBodyType::Fixed)
            })
            .map(|(_, c)| (*c.position(), c.shape(), c.compute_aabb()))
            .collect();
        Clearance { cup, fixed }
    }

    /// Whether the cup, placed at `cup_pose`, overlaps a fixed collider.
    pub fn overlaps(&self, cup_pose: Pose) -> bool {
        self.cup.iter().any(|(local, shape)| {
            let pose = cup_pose * *local;
            let aabb = shape.compute_aabb(&pose);
            self.fixed
                .iter()
                .any(|(fixed_pose, fixed_shape, fixed_aabb)| {
                    aabb.intersects(fixed_aabb)
                        && rapier3d::parry::query::intersection_test(
                            &pose,
                            *shape,
                            fixed_pose,
                            *fixed_shape,
                        )
                        .is_ok_and(|hit| hit.intersecting)
                })
        })
    }
}

/// The grasp point (where the wrist axis pierces the movement plane) of a cup pose, relative to
/// the cup centre, (y, z), m.
pub fn grasp_offset(grasp: [f64; 3], theta: f32) -> [f32; 2] {
    let pose = PlanePose {
        y: 0.0,
        z: 0.0,
        theta: theta as f64,
    }
    .to_pose();
    let g = pose * nalgebra::Point3::from(grasp);
    [g.y as f32, g.z as f32]
}

/// The floor of the allowed region: for each tilt of a 2° grid, a table over the wrist axis's y.
#[derive(Debug, Clone, PartialEq)]
pub struct Reach {
    y0: f32,
    /// Tilt of row `j`: −`j`·[`STEP_TILT`].
    floor: Vec<Vec<f32>>,
    grasp: [f64; 3],
}

/// Why the allowed region could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReachError {
    /// Even at `z_top` the cup, tilted by `theta`, overlaps the scene at this y.
    #[error(
        "the cup tilted by {theta:.2} rad overlaps the scene at every height up to z = {z_top:.3} m (wrist axis y = {y:.3} m)"
    )]
    NoClearance {
        /// The wrist axis's y, m.
        y: f32,
        /// The highest height tried, m.
        z_top: f32,
        /// The tilt, rad.
        theta: f32,
    },
}

impl Reach {
    /// Computes the floor for wrist-axis positions y ∈ `y_range`, searching heights in
    /// `z_range`, at tilts from 0 to −`max_tilt`, for a cup held at `grasp` (cup frame, as
    /// [`super::arm::ArmParams::grasp`]).
    pub fn compute(
        scene: &Scene,
        grasp: [f64; 3],
        y_range: [f32; 2],
        z_range: [f32; 2],
        max_tilt: f32,
    ) -> Result<Reach, ReachError> {
        let clearance = Clearance::of(scene);
        let tilts = (max_tilt / STEP_TILT).ceil() as usize + 1;
        let n = ((y_range[1] - y_range[0]) / STEP_Y).ceil() as usize + 1;
        let mut floor = Vec::with_capacity(tilts);
        for j in 0..tilts {
            let theta = -STEP_TILT * j as f32;
            let off = grasp_offset(grasp, theta);
            // Whether the wrist axis at (y, z) is clear at this tilt.
            let clear = |y: f32, z: f32| {
                let pose = PlanePose {
                    y: (y - off[0]) as f64,
                    z: (z - off[1]) as f64,
                    theta: theta as f64,
                }
                .to_pose();
                !clearance.overlaps(to_rapier(&pose))
            };
            let mut row = Vec::with_capacity(n);
            for i in 0..n {
                let y = y_range[0] + STEP_Y * i as f32;
                let [mut lo, mut hi] = z_range;
                if !clear(y, hi) {
                    return Err(ReachError::NoClearance {
                        y,
                        z_top: hi,
                        theta,
                    });
                }
                if clear(y, lo) {
                    row.push(lo);
                    continue;
                }
                while hi - lo > TOLERANCE_Z {
                    let mid = 0.5 * (lo + hi);
                    if clear(y, mid) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                row.push(hi + MARGIN);
            }
            floor.push(row);
        }
        Ok(Reach {
            y0: y_range[0],
            floor,
            grasp,
        })
    }

    /// The table as text: every value as the hex of its bits (exact), the start y and the
    /// grasp, then a line per tilt row, then `end` ([`super::reach_cache`]).
    pub(super) fn to_text(&self) -> String {
        let hex32 = |v: &f32| format!("{:08x}", v.to_bits());
        let mut t = hex32(&self.y0);
        t.push('\n');
        let grasp: Vec<String> = self
            .grasp
            .iter()
            .map(|g| format!("{:016x}", g.to_bits()))
            .collect();
        t.push_str(&grasp.join(" "));
        t.push('\n');
        for row in &self.floor {
            t.push_str(&row.iter().map(hex32).collect::<Vec<_>>().join(" "));
            t.push('\n');
        }
        t.push_str("end\n");
        t
    }

    /// The table [`Reach::to_text`] wrote, whole, or `None` for anything else (a cut or
    /// damaged file among them: every value has all its digits, and the text its end line).
    pub(super) fn from_text(text: &str) -> Option<Reach> {
        let body = text.strip_suffix("end\n")?;
        let hex = |v: &str, digits: usize| {
            (v.len() == digits)
                .then(|| u64::from_str_radix(v, 16).ok())
                .flatten()
        };
        let f32s = |line: &str| {
            line.split(' ')
                .map(|v| hex(v, 8).map(|b| f32::from_bits(b as u32)))
                .collect::<Option<Vec<f32>>>()
        };
        let mut lines = body.lines();
        let y0 = f32::from_bits(hex(lines.next()?, 8)? as u32);
        let grasp: Vec<f64> = lines
            .next()?
            .split(' ')
            .map(|g| hex(g, 16).map(f64::from_bits))
            .collect::<Option<_>>()?;
        let floor: Vec<Vec<f32>> = lines.map(f32s).collect::<Option<_>>()?;
        let width = floor.first()?.len();
        if floor.iter().any(|row| row.len() != width) {
            return None;
        }
        Some(Reach {
            y0,
            floor,
            grasp: grasp.try_into().ok()?,
        })
    }

    /// The lowest allowed wrist-axis height at wrist-axis position `y` (m) for a cup that takes
    /// every tilt between `theta_a` and `theta_b` (rad, ≤ 0): the highest table entry around
    /// `y` (the two y samples on either side) over the tilt rows that bracket the range.
    /// Beyond the table the nearest entries stand.
    pub fn axis_floor(&self, y: f32, theta_a: f32, theta_b: f32) -> f32 {
        let row = |theta: f32| -theta / STEP_TILT;
        let last_j = self.floor.len() - 1;
        let (a, b) = (row(theta_a.max(theta_b)), row(theta_a.min(theta_b)));
        let j0 = (a.max(0.0).floor() as usize).min(last_j);
        let j1 = (b.max(0.0).ceil() as usize).min(last_j);
        let x = ((y - self.y0) / STEP_Y).max(0.0);
        let last_i = self.floor[0].len() - 1;
        let i0 = (x.floor() as usize).min(last_i);
        let i1 = (x.ceil() as usize).min(last_i);
        self.floor[j0..=j1]
            .iter()
            .map(|r| r[i0].max(r[i1]))
            .fold(f32::NEG_INFINITY, f32::max)
    }

    /// The lowest allowed cup-centre height for a cup centre at `y` tilted by `theta` that
    /// will then turn about the wrist axis to `theta_end`.
    pub fn centre_floor(&self, y: f32, theta: f32, theta_end: f32) -> f32 {
        let off = grasp_offset(self.grasp, theta);
        self.axis_floor(y + off[0], theta, theta_end) - off[1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grasp_offset_turns_with_the_cup() {
        let grasp = [0.0, 0.0, -0.05];
        let [y, z] = grasp_offset(grasp, 0.0);
        assert!(
            y.abs() < 1e-7 && (z + 0.05).abs() < 1e-7,
            "upright: {y} {z}"
        );
        // Turned by −90° the cup's axis points toward the box (+y), so a point below its
        // centre lies on the side away from the box.
        let [y, z] = grasp_offset(grasp, -std::f32::consts::FRAC_PI_2);
        assert!((y + 0.05).abs() < 1e-6 && z.abs() < 1e-6, "tilted: {y} {z}");
    }

    #[test]
    fn the_floor_is_the_highest_entry_around_the_point_and_over_the_turn() {
        // Rows: tilts 0°, −2°, −4°; columns: y = 0, 0.0025, 0.005.
        let reach = Reach {
            y0: 0.0,
            floor: vec![
                vec![0.10, 0.11, 0.12],
                vec![0.10, 0.15, 0.12],
                vec![0.30, 0.30, 0.30],
            ],
            grasp: [0.0; 3],
        };
        // Between two y samples at one tilt: the higher of the two.
        assert_eq!(reach.axis_floor(0.001, 0.0, 0.0), 0.11);
        // A turn from 0° to −1° brackets rows 0 and 1.
        assert_eq!(reach.axis_floor(0.001, 0.0, -STEP_TILT / 2.0), 0.15);
        // Turning the other way round gives the same.
        assert_eq!(reach.axis_floor(0.001, -STEP_TILT / 2.0, 0.0), 0.15);
        // Past the last row or column, the nearest entries stand.
        assert_eq!(reach.axis_floor(1.0, -1.0, -2.0), 0.30);
        assert_eq!(reach.axis_floor(-1.0, 0.0, 0.0), 0.10);
        // With no grasp offset the centre's floor is the axis's.
        assert_eq!(reach.centre_floor(0.001, 0.0, 0.0), 0.11);
    }
}
