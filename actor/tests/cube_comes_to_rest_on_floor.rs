//! Invariant: rapier3d is wired with z up and SI units: a 25 mm cube of 14.345 g (the thesis's
//! ice cube) dropped onto a fixed floor at 60 Hz falls as gravity says, then comes to rest on
//! the floor at half its side above the floor's top, flat, without sinking or bouncing away.
use pour_actor::selfcheck::{CUBE_MASS, CUBE_SIDE, DROP_HEIGHT, drop_cube};

#[test]
fn dropped_cube_falls_freely_then_rests_on_the_floor() {
    let r = drop_cube(3.0);
    assert!((r.mass - CUBE_MASS).abs() < 1e-6, "mass {}", r.mass);

    // Free fall from 0.2875 m takes about 0.24 s: at 0.2 s it is still falling.
    let free_fall = DROP_HEIGHT - 0.5 * 9.81 * 0.2f32.powi(2);
    assert!(
        (r.z_after_0_2_s - free_fall).abs() < 0.01,
        "z at 0.2 s = {}, free fall says {free_fall}",
        r.z_after_0_2_s
    );

    assert!(
        (r.rest_z - CUBE_SIDE / 2.0).abs() < 0.001,
        "rest height {} m, expected {} m",
        r.rest_z,
        CUBE_SIDE / 2.0
    );
    assert!(r.rest_speed < 1e-2, "still moving at {} m/s", r.rest_speed);
    assert!(r.flatness > 0.999, "not lying on a face: {r:?}");
    // Ice slides a little on landing (μ 0.06) but stays near where it fell.
    assert!(r.drift < 0.05, "drifted {} m", r.drift);
}
