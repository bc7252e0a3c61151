//! Side-view pictures of an episode: an orthographic view along +x of the movement plane (y to
//! the right, z up) with the floor, the box, the cup and every object, so a person can judge that
//! a pour looks like a pour. Frames go side by side into one PNG strip.
use std::io::Write;

use rapier3d::prelude::*;

use crate::env::scene::Scene;

/// The window of the plane a frame shows and its resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// y range shown, m.
    pub y: [f32; 2],
    /// z range shown, m.
    pub z: [f32; 2],
    /// Pixels per metre.
    pub scale: f32,
}

impl Default for View {
    fn default() -> Self {
        Self {
            y: [-0.25, 0.55],
            z: [-0.02, 0.70],
            scale: 350.0,
        }
    }
}

impl View {
    fn size(&self) -> (usize, usize) {
        (
            ((self.y[1] - self.y[0]) * self.scale) as usize,
            ((self.z[1] - self.z[0]) * self.scale) as usize,
        )
    }
}

/// One RGB frame.
pub struct Frame {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

impl Frame {
    fn fill_polygon(&mut self, view: &View, pts: &[(f32, f32)], colour: [u8; 3]) {
        let hull = convex_hull(pts);
        if hull.len() < 3 {
            return;
        }
        let to_px = |p: &(f32, f32)| {
            (
                (p.0 - view.y[0]) * view.scale,
                (view.z[1] - p.1) * view.scale,
            )
        };
        let px: Vec<(f32, f32)> = hull.iter().map(to_px).collect();
        let (mut x0, mut x1, mut y0, mut y1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
        for p in &px {
            x0 = x0.min(p.0);
            x1 = x1.max(p.0);
            y0 = y0.min(p.1);
            y1 = y1.max(p.1);
        }
        let clampi = |v: f32, hi: usize| (v.max(0.0) as usize).min(hi.saturating_sub(1));
        for yy in clampi(y0, self.height)..=clampi(y1, self.height) {
            for xx in clampi(x0, self.width)..=clampi(x1, self.width) {
                let p = (xx as f32 + 0.5, yy as f32 + 0.5);
                let inside = (0..px.len()).all(|i| {
                    let a = px[i];
                    let b = px[(i + 1) % px.len()];
                    // Screen y points down, so the hull (counter-clockwise in the plane) turns
                    // clockwise here: inside is where the cross product is ≤ 0.
                    (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0) <= 0.0
                });
                if inside {
                    let i = (yy * self.width + xx) * 3;
                    self.rgb[i..i + 3].copy_from_slice(&colour);
                }
            }
        }
    }
}

/// Andrew's monotone chain, counter-clockwise.
fn convex_hull(pts: &[(f32, f32)]) -> Vec<(f32, f32)> {
    let mut p = pts.to_vec();
    p.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    if p.len() < 3 {
        return p;
    }
    let cross = |o: (f32, f32), a: (f32, f32), b: (f32, f32)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut lower: Vec<(f32, f32)> = Vec::new();
    for &q in &p {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], q) <= 0.0 {
            lower.pop();
        }
        lower.push(q);
    }
    let mut upper: Vec<(f32, f32)> = Vec::new();
    for &q in p.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], q) <= 0.0 {
            upper.pop();
        }
        upper.push(q);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// Draws the scene as it is now.
pub fn frame(scene: &Scene, view: &View) -> Frame {
    let (width, height) = view.size();
    let mut f = Frame {
        width,
        height,
        rgb: vec![245; width * height * 3],
    };
    // Floor.
    f.fill_polygon(
        view,
        &[
            (view.y[0], view.z[0]),
            (view.y[1], view.z[0]),
            (view.y[1], 0.0),
            (view.y[0], 0.0),
        ],
        [120, 120, 120],
    );
    // Box: base and the two walls the plane cuts.
    let c = &scene.config;
    let b = scene.box_base;
    let (s, w, h) = (c.box_side / 2.0, c.box_wall, c.box_height);
    let purple = [140, 60, 170];
    f.fill_polygon(
        view,
        &[
            (b.y - s - w, b.z),
            (b.y + s + w, b.z),
            (b.y + s + w, b.z + w),
            (b.y - s - w, b.z + w),
        ],
        purple,
    );
    for y in [b.y - s - w, b.y + s] {
        f.fill_polygon(
            view,
            &[(y, b.z), (y + w, b.z), (y + w, b.z + h), (y, b.z + h)],
            purple,
        );
    }
    // Cup: its section in the plane, the two walls and the bottom.
    let cup = *scene.world.bodies[scene.cup].position();
    let (rb, rt, ch, cw) = (
        c.cup_bottom_diameter / 2.0,
        c.cup_top_diameter / 2.0,
        c.cup_height / 2.0,
        c.cup_wall,
    );
    let to_plane = |y: f32, z: f32| {
        let p = cup.transform_point(Vector::new(0.0, y, z));
        (p.y, p.z)
    };
    let blue = [40, 90, 200];
    for sign in [-1.0f32, 1.0] {
        f.fill_polygon(
            view,
            &[
                to_plane(sign * rb, -ch),
                to_plane(sign * (rb + cw), -ch),
                to_plane(sign * (rt + cw), ch),
                to_plane(sign * rt, ch),
            ],
            blue,
        );
    }
    f.fill_polygon(
        view,
        &[
            to_plane(-rb - cw, -ch),
            to_plane(rb + cw, -ch),
            to_plane(rb + cw, -ch + cw),
            to_plane(-rb - cw, -ch + cw),
        ],
        blue,
    );
    // Objects: the projection of their bounding box's corners (exact for cubes).
    for handle in &scene.objects {
        let body = &scene.world.bodies[*handle];
        let Some(collider) = body.colliders().first().map(|h| &scene.world.colliders[*h]) else {
            continue;
        };
        let half = collider
            .shape()
            .as_cuboid()
            .map(|c| c.half_extents)
            .or_else(|| {
                collider
                    .shape()
                    .as_ball()
                    .map(|b| Vector::splat(b.radius * 0.8))
            })
            .or_else(|| {
                collider
                    .shape()
                    .as_cylinder()
                    .map(|c| Vector::new(c.radius, c.half_height, c.radius))
            })
            .unwrap_or(Vector::splat(0.01));
        let pose = body.position();
        let mut pts = Vec::with_capacity(8);
        for sx in [-1.0f32, 1.0] {
            for sy in [-1.0f32, 1.0] {
                for sz in [-1.0f32, 1.0] {
                    let p =
                        pose.transform_point(Vector::new(sx * half.x, sy * half.y, sz * half.z));
                    pts.push((p.y, p.z));
                }
            }
        }
        f.fill_polygon(view, &pts, [80, 190, 230]);
    }
    f
}

/// Writes frames side by side (a 4 px gap) as one PNG.
pub fn write_strip(frames: &[Frame], out: impl Write) -> Result<(), png::EncodingError> {
    let gap = 4;
    let height = frames.iter().map(|f| f.height).max().unwrap_or(1);
    let width = frames.iter().map(|f| f.width + gap).sum::<usize>().max(1);
    let mut rgb = vec![255u8; width * height * 3];
    let mut x0 = 0;
    for f in frames {
        for y in 0..f.height {
            let src = &f.rgb[y * f.width * 3..(y + 1) * f.width * 3];
            let dst = (y * width + x0) * 3;
            rgb[dst..dst + src.len()].copy_from_slice(src);
        }
        x0 += f.width + gap;
    }
    let mut encoder = png::Encoder::new(out, width as u32, height as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&rgb)?;
    writer.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convex_hull_of_a_square_with_an_inner_point() {
        let h = convex_hull(&[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.5, 0.5)]);
        assert_eq!(h.len(), 4);
        assert!(!h.contains(&(0.5, 0.5)));
    }
}
