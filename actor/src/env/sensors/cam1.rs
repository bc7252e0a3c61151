//! Cam1, the wrist depth camera (thesis §3.2, §3.3.1.1): 35 cm above the cup on its axis,
//! looking down into it, 128×128 depths scaled to 0..1 (0 at the camera, 1 at the farthest
//! distance it detects), average-pooled to 16×16.
//!
//! The camera is fixed to the cup, so the cup's own inside looks the same in every frame: its
//! depth image is computed once, analytically (ray against the inner cone and the bottom). The
//! objects are then ray-cast per pixel against their exact box or sphere (cylinders as their
//! bounding box of side 2r), only over the pixels their bounding sphere covers. Pixels outside
//! the rim read 1 (the camera's range ends before the floor).
use std::sync::OnceLock;

use rapier3d::prelude::*;

use crate::env::scene::{Scene, SceneConfig};
use crate::env::settings::Shape;

/// Pixels per side of the raw depth image (thesis: 128).
pub const RAW: usize = 128;
/// Pixels per side after adaptive average pooling (thesis: 16; the observation layout's
/// [`CAM1_POOLED`](pour_common::layout::CAM1_POOLED)).
pub const POOLED: usize = pour_common::layout::CAM1_POOLED;
const _: () = assert!(RAW.is_multiple_of(POOLED), "pooling needs an even division");

pub use pour_common::config::Cam1Config;

/// The ray through pixel (row, col) in the camera frame (origin at the camera, −z looking into
/// the cup), not normalised: (u, v, −1).
fn pixel_ray(c: &Cam1Config, row: usize, col: usize) -> Vector {
    let t = c.half_fov.tan();
    let u = ((col as f32 + 0.5) / RAW as f32 * 2.0 - 1.0) * t;
    let v = (1.0 - (row as f32 + 0.5) / RAW as f32 * 2.0) * t;
    Vector::new(u, v, -1.0)
}

/// The depth image of the empty cup (scaled 0..1), row-major `RAW × RAW`.
pub fn empty_cup(scene: &SceneConfig, c: &Cam1Config) -> Vec<f32> {
    let rb = scene.cup_bottom_diameter / 2.0;
    let rt = scene.cup_top_diameter / 2.0;
    // Heights measured down from the camera.
    let to_rim = c.above_rim;
    let to_floor = c.above_rim + scene.cup_height - scene.cup_wall;
    let slope = (rt - rb) / scene.cup_height; // radius shrinks by `slope` per metre downward
    let mut out = vec![1.0; RAW * RAW];
    for row in 0..RAW {
        for col in 0..RAW {
            let d = pixel_ray(c, row, col);
            let k = (d.x * d.x + d.y * d.y).sqrt(); // radial growth per metre down
            let len = d.length();
            // Outside the rim: the camera sees past the cup, beyond its range.
            if k * to_rim > rt {
                continue;
            }
            // Inner wall radius at depth s below the camera: rt − slope·(s − to_rim).
            // The ray's radius k·s meets it at s = (rt + slope·to_rim) / (k + slope).
            let s_wall = (rt + slope * to_rim) / (k + slope);
            let s = s_wall.min(to_floor);
            out[row * RAW + col] = (s * len / c.far).min(1.0);
        }
    }
    out
}

fn empty_cup_cached(scene: &SceneConfig, c: &Cam1Config) -> Vec<f32> {
    static DEFAULT: OnceLock<(SceneConfig, Cam1Config, Vec<f32>)> = OnceLock::new();
    let (s, k, img) = DEFAULT.get_or_init(|| (scene.clone(), *c, empty_cup(scene, c)));
    if s == scene && k == c {
        img.clone()
    } else {
        empty_cup(scene, c)
    }
}

/// The full-resolution depth image (row-major `RAW × RAW`, 0..1).
pub fn depth_image(scene: &Scene, c: &Cam1Config) -> Vec<f32> {
    let mut img = empty_cup_cached(&scene.config, c);
    let cup = *scene.world.bodies[scene.cup].position();
    // Camera frame = cup frame shifted up the axis to the camera.
    let cam_z = scene.config.cup_height / 2.0 + c.above_rim;
    let cam = cup * Pose::from_translation(Vector::new(0.0, 0.0, cam_z));
    let inv = cam.inverse();
    let t = c.half_fov.tan();
    let px = |x: f32| ((x / t + 1.0) / 2.0 * RAW as f32).floor();
    for h in &scene.objects {
        let body = &scene.world.bodies[*h];
        let Some(collider) = body.colliders().first().map(|c| &scene.world.colliders[*c]) else {
            continue;
        };
        let pose = inv * *body.position();
        let centre = pose.translation;
        let depth = -centre.z;
        let (shape, half) = match collider.shape().as_cuboid() {
            Some(cuboid) => (Shape::Cuboid, cuboid.half_extents),
            None => match collider.shape().as_ball() {
                Some(ball) => (Shape::Sphere, Vector::splat(ball.radius)),
                None => {
                    let r = collider
                        .shape()
                        .as_cylinder()
                        .map_or(0.01, |cy| cy.radius.max(cy.half_height));
                    (Shape::Cylinder, Vector::splat(r))
                }
            },
        };
        let bound = half.length();
        if depth - bound <= 1e-3 || depth - bound > c.far {
            continue;
        }
        // Pixels the bounding sphere can cover (columns grow with u, rows shrink with v).
        let grow = bound / (depth - bound);
        let (cx, cy) = (centre.x / depth, centre.y / depth);
        let last = RAW as f32 - 1.0;
        let (c0, c1) = (px(cx - grow), px(cx + grow));
        let (r0, r1) = (last - px(cy + grow), last - px(cy - grow));
        if c1 < 0.0 || r1 < 0.0 || c0 > last || r0 > last {
            continue;
        }
        let cols = (c0.max(0.0) as usize, c1.min(last) as usize);
        let rows = (r0.max(0.0) as usize, r1.min(last) as usize);
        let rot_inv = pose.rotation.inverse();
        for row in rows.0..=rows.1 {
            for col in cols.0..=cols.1 {
                let d = pixel_ray(c, row, col);
                let hit = match shape {
                    Shape::Sphere => ray_sphere(centre, half.x, d),
                    _ => ray_box(rot_inv * (-centre), rot_inv * d, half),
                };
                if let Some(s) = hit {
                    let v = (s * d.length() / c.far).min(1.0);
                    let p = &mut img[row * RAW + col];
                    if v < *p {
                        *p = v;
                    }
                }
            }
        }
    }
    img
}

/// Ray (origin 0, direction `d`) against a sphere; the smallest positive parameter.
fn ray_sphere(centre: Vector, r: f32, d: Vector) -> Option<f32> {
    let a = d.dot(d);
    let b = d.dot(centre);
    let c = centre.dot(centre) - r * r;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let t = (b - disc.sqrt()) / a;
    (t > 0.0).then_some(t)
}

/// Ray (origin `o`, direction `d`, both in the box frame) against a box of half extents `h`
/// (slab method); the entry parameter.
fn ray_box(o: Vector, d: Vector, h: Vector) -> Option<f32> {
    let mut t0 = f32::NEG_INFINITY;
    let mut t1 = f32::INFINITY;
    for i in 0..3 {
        let (oi, di, hi) = (o[i], d[i], h[i]);
        if di.abs() < 1e-12 {
            if oi.abs() > hi {
                return None;
            }
        } else {
            let a = (-hi - oi) / di;
            let b = (hi - oi) / di;
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    (t1 >= t0 && t0 > 0.0).then_some(t0)
}

/// Adaptive average pooling of a `RAW × RAW` image to `POOLED × POOLED` (PyTorch's
/// `AdaptiveAvgPool2d` on an even division: plain block means).
pub fn pool(img: &[f32]) -> Vec<f32> {
    let k = RAW / POOLED;
    let mut out = vec![0.0; POOLED * POOLED];
    for r in 0..RAW {
        for c in 0..RAW {
            out[(r / k) * POOLED + c / k] += img[r * RAW + c];
        }
    }
    let n = (k * k) as f32;
    out.iter_mut().for_each(|v| *v /= n);
    out
}

/// Cam1's observation: the pooled 16×16 depth map, row-major.
pub fn pooled_depth(scene: &Scene, c: &Cam1Config) -> Vec<f32> {
    pool(&depth_image(scene, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_empty_cup_reads_its_bottom_at_the_centre_and_nothing_past_the_rim() {
        let s = SceneConfig::default();
        let c = Cam1Config::default();
        let img = empty_cup(&s, &c);
        let centre = img[(RAW / 2) * RAW + RAW / 2];
        // Straight down: rim 0.35 m + the cup's inside height 0.195 m.
        let expected = (0.35 + 0.2 - 0.005) / 0.6;
        assert!((centre - expected).abs() < 0.01, "{centre} vs {expected}");
        assert_eq!(img[0], 1.0, "a corner looks past the rim");
        // Toward the wall the depth shrinks (the wall is nearer than the bottom's centre).
        let near_wall = img[(RAW / 2) * RAW + 8];
        assert!(near_wall < centre, "{near_wall} !< {centre}");
        assert!(img.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn ray_hits_are_where_the_geometry_says() {
        // Box 1 m down the ray, half extent 0.1: entry at 0.9.
        let t = ray_box(
            Vector::new(0.0, 0.0, 1.0),
            Vector::new(0.0, 0.0, -1.0),
            Vector::splat(0.1),
        );
        assert!((t.unwrap() - 0.9).abs() < 1e-6);
        assert!(
            ray_box(
                Vector::new(0.5, 0.0, 1.0),
                Vector::new(0.0, 0.0, -1.0),
                Vector::splat(0.1)
            )
            .is_none()
        );
        let t = ray_sphere(
            Vector::new(0.0, 0.0, -1.0),
            0.2,
            Vector::new(0.0, 0.0, -1.0),
        );
        assert!((t.unwrap() - 0.8).abs() < 1e-6);
    }

    #[test]
    fn a_cube_in_the_cup_reads_its_top_at_the_pixels_worked_out_by_hand() {
        // The cup upright with its centre at (0, 0.3, 0.4); a 25 mm cube on the cup's axis, its
        // centre at the cup's centre, and a second scene with it 30 mm along +x.
        let (cup, side) = (Vector::new(0.0, 0.3, 0.4), 0.025);
        let c = Cam1Config::default();
        let s = SceneConfig::default();
        // The camera is on the axis, `above_rim` over the rim (the rim is half the cup's
        // height over its centre), looking down; the cube's top is half a side over its centre.
        let top = s.cup_height / 2.0 + c.above_rim - side / 2.0;
        let t = c.half_fov.tan();
        let ray_len = |row: usize, col: usize| pixel_ray(&c, row, col).length();
        let scene = Scene::with_one_cube(cup, cup, cup, side);
        let img = depth_image(&scene, &c);
        let centre = img[64 * RAW + 64];
        let want = top * ray_len(64, 64) / c.far;
        assert!((centre - want).abs() < 1e-5, "{centre} vs {want}");
        // The top face spans ±12.5 mm at that depth (437.5 mm): ±12.5 / 437.5 / tan(fov/2) · 64
        // = ±8 pixels about the centre; 12 pixels out the ray misses it and sees the empty cup.
        let empty = empty_cup(&s, &c);
        let half_px = side / 2.0 / top / t * (RAW as f32 / 2.0);
        assert!((half_px - 8.0).abs() < 1e-3, "{half_px}");
        assert!((img[64 * RAW + 64 + 7] - want).abs() < 1e-3);
        assert_eq!(img[64 * RAW + 64 + 12], empty[64 * RAW + 64 + 12]);
        // Moved 30 mm along the camera's x (world x, the cup upright), the cube shows in the
        // column whose ray crosses x = 30 mm at the top's depth, to the right of the centre.
        let scene = Scene::with_one_cube(cup, cup, cup + Vector::new(0.03, 0.0, 0.0), side);
        let img = depth_image(&scene, &c);
        let col = ((0.03 / top / t + 1.0) / 2.0 * RAW as f32).floor() as usize;
        assert_eq!(
            col,
            64 + 19,
            "worked out: (0.03 / {top} / {t} + 1) · 64 = 83.2"
        );
        let want = top * ray_len(64, col) / c.far;
        assert!((img[64 * RAW + col] - want).abs() < 1e-5);
        assert_eq!(
            img[64 * RAW + 64],
            empty[64 * RAW + 64],
            "the centre sees the bottom"
        );
        // Row 64 is just below the axis (v < 0): the cube, centred on y = 0, covers it and row 63.
        assert!((img[63 * RAW + col] - top * ray_len(63, col) / c.far).abs() < 1e-5);
    }

    #[test]
    fn pooling_averages_blocks() {
        let mut img = vec![0.0; RAW * RAW];
        for r in 0..8 {
            for c in 0..8 {
                img[r * RAW + c] = if (r + c) % 2 == 0 { 1.0 } else { 0.0 };
            }
        }
        let p = pool(&img);
        assert!((p[0] - 0.5).abs() < 1e-6 && p[1] == 0.0);
    }
}
