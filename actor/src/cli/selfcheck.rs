//! `actor selfcheck`: the physics engine drops an ice cube on a floor.
use std::process::ExitCode;

use pour_common::cli::{exit_status, verdict};

/// `actor selfcheck`.
pub fn run() -> ExitCode {
    use pour_actor::selfcheck::{CUBE_SIDE, drop_cube};
    let r = drop_cube(3.0);
    let ok = (r.rest_z - CUBE_SIDE / 2.0).abs() < 0.001 && r.rest_speed < 1e-2;
    println!(
        "rapier3d: 25 mm ice cube dropped 30 cm rests at z = {:.4} m (expected {:.4}), speed {:.1e} m/s: {}",
        r.rest_z,
        CUBE_SIDE / 2.0,
        r.rest_speed,
        verdict(ok)
    );
    exit_status(ok)
}
