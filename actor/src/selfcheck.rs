//! A real rapier3d scene that proves the physics is wired: the thesis's ice cube dropped on a
//! fixed floor.
use rapier3d::prelude::*;

use crate::env::physics::World;

/// The thesis's training cube side, m.
pub const CUBE_SIDE: f32 = 0.025;
/// The thesis's object mass, kg (14.345 g).
pub const CUBE_MASS: f32 = 0.014_345;
/// Ice friction (thesis §3.1).
pub const ICE_FRICTION: f32 = 0.06;
/// Height of the cube's centre when released, m above the floor's top.
pub const DROP_HEIGHT: f32 = 0.30;

/// What [`drop_cube`] measured.
#[derive(Debug, Clone, PartialEq)]
pub struct DropReport {
    /// Mass rapier gives the cube body, kg.
    pub mass: f32,
    /// Height of the cube's centre 0.2 s after release (still falling), m.
    pub z_after_0_2_s: f32,
    /// Height of the cube's centre at the end, m.
    pub rest_z: f32,
    /// Speed at the end, m/s.
    pub rest_speed: f32,
    /// Largest |component| of the cube's local axes' vertical: 1 when it lies flat on a face.
    pub flatness: f32,
    /// Horizontal distance from the drop point at the end, m.
    pub drift: f32,
}

/// Drops a [`CUBE_SIDE`] cube of [`CUBE_MASS`] from [`DROP_HEIGHT`] onto a fixed floor at 60 Hz
/// and simulates `seconds` in all (at least 0.2).
pub fn drop_cube(seconds: f32) -> DropReport {
    let mut world = World::new(1.0 / 60.0);
    // A floor slab whose top face is z = 0.
    world.add_fixed(
        Vector::new(0.0, 0.0, -0.05),
        ColliderBuilder::cuboid(1.0, 1.0, 0.05).friction(ICE_FRICTION),
    );
    let half = CUBE_SIDE / 2.0;
    let cube = world.add_dynamic(
        RigidBodyBuilder::dynamic()
            .translation(Vector::new(0.0, 0.0, DROP_HEIGHT))
            .ccd_enabled(true),
        ColliderBuilder::cuboid(half, half, half)
            .mass(CUBE_MASS)
            .friction(ICE_FRICTION),
    );
    let frames = ((seconds.max(0.2)) * 60.0).round() as usize;
    let mut z_after_0_2_s = f32::NAN;
    for frame in 1..=frames {
        world.step();
        if frame == 12 {
            z_after_0_2_s = world.bodies[cube].translation().z;
        }
    }
    let body = &world.bodies[cube];
    let up = body.rotation().inverse() * Vector::Z;
    let at = body.translation();
    DropReport {
        mass: body.mass(),
        z_after_0_2_s,
        rest_z: at.z,
        rest_speed: body.linvel().length(),
        flatness: up.abs().max_element(),
        drift: (at.x * at.x + at.y * at.y).sqrt(),
    }
}
