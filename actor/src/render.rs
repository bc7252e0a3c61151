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
#[derive(Debug, Clone, PartialEq)]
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

/// Gap between frames put together, px.
const GAP: usize = 4;

impl Frame {
    /// A white frame.
    fn blank(width: usize, height: usize) -> Frame {
        Frame {
            width,
            height,
            rgb: vec![255u8; width * height * 3],
        }
    }

    /// Its size in pixels (width, height).
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The RGB of pixel (x, y) (x to the right, y down).
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = (y * self.width + x) * 3;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    fn put(&mut self, x: usize, y: usize, colour: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = (y * self.width + x) * 3;
            self.rgb[i..i + 3].copy_from_slice(&colour);
        }
    }

    /// Copies `f` in with its top-left corner at (x0, y0), clipped.
    fn blit(&mut self, f: &Frame, x0: usize, y0: usize) {
        for y in 0..f.height.min(self.height.saturating_sub(y0)) {
            for x in 0..f.width.min(self.width.saturating_sub(x0)) {
                self.put(x0 + x, y0 + y, f.pixel(x, y));
            }
        }
    }

    /// Outlines the rectangle y ∈ `ys`, z ∈ `zs` of the plane (world, m) as the side view
    /// `view` shows it.
    pub fn outline(&mut self, view: &View, ys: [f32; 2], zs: [f32; 2], colour: [u8; 3]) {
        let px = |y: f32| ((y - view.y[0]) * view.scale).round() as i64;
        let pz = |z: f32| ((view.z[1] - z) * view.scale).round() as i64;
        let (x0, x1, y0, y1) = (px(ys[0]), px(ys[1]), pz(zs[1]), pz(zs[0]));
        let mut dot = |x: i64, y: i64| {
            if x >= 0 && y >= 0 {
                self.put(x as usize, y as usize, colour);
            }
        };
        for x in x0..=x1 {
            dot(x, y0);
            dot(x, y1);
        }
        for y in y0..=y1 {
            dot(x0, y);
            dot(x1, y);
        }
    }
}

/// A grey picture of `values` (row-major `w × h`, 0 white … 1 black: a depth image shows what
/// is near the camera dark), each value `zoom × zoom` pixels.
pub fn grey(values: &[f32], w: usize, h: usize, zoom: usize) -> Frame {
    let zoom = zoom.max(1);
    let mut f = Frame::blank(w * zoom, h * zoom);
    for (i, v) in values.iter().take(w * h).enumerate() {
        let g = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        let (r, c) = (i / w, i % w);
        for dy in 0..zoom {
            for dx in 0..zoom {
                f.put(c * zoom + dx, r * zoom + dy, [g, g, g]);
            }
        }
    }
    f
}

/// Bars of `values` (0 … 1), each `bar` px wide and up to `height` px tall, on a grey frame
/// with 1 px between bars: Cam2's sections as the agent reads them.
pub fn bars(values: &[f32], bar: usize, height: usize) -> Frame {
    let mut f = Frame::blank(values.len() * (bar + 1) + 1, height);
    for (k, v) in values.iter().enumerate() {
        let filled = (v.clamp(0.0, 1.0) * height as f32).round() as usize;
        for y in 0..height {
            let colour = if height - y <= filled {
                [230, 120, 40]
            } else {
                [225, 225, 225]
            };
            for x in 0..bar {
                f.put(1 + k * (bar + 1) + x, y, colour);
            }
        }
    }
    f
}

/// Frames one above the other (a 4 px gap), left-aligned, white around them.
pub fn column(frames: &[Frame]) -> Frame {
    lay_out(frames, true)
}

/// Frames side by side (a 4 px gap), top-aligned, white around them.
pub fn row(frames: &[Frame]) -> Frame {
    lay_out(frames, false)
}

/// [`column`] (`down`) or [`row`]: the frames one after the other along one axis, a gap apart.
fn lay_out(frames: &[Frame], down: bool) -> Frame {
    let along = |f: &Frame| if down { f.height } else { f.width };
    let across = |f: &Frame| if down { f.width } else { f.height };
    let length = frames.iter().map(|f| along(f) + GAP).sum::<usize>().max(1);
    let breadth = frames.iter().map(across).max().unwrap_or(1);
    let mut out = if down {
        Frame::blank(breadth, length)
    } else {
        Frame::blank(length, breadth)
    };
    let mut at = 0;
    for f in frames {
        if down {
            out.blit(f, 0, at);
        } else {
            out.blit(f, at, 0);
        }
        at += along(f) + GAP;
    }
    out
}

/// Writes frames side by side (a 4 px gap) as one PNG.
pub fn write_strip(frames: &[Frame], out: impl Write) -> Result<(), png::EncodingError> {
    let strip = row(frames);
    let mut encoder = png::Encoder::new(out, strip.width as u32, strip.height as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(&strip.rgb)?;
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

    #[test]
    fn pictures_put_values_where_they_belong() {
        // 2×1 values, zoom 3: the left block white, the right black.
        let g = grey(&[0.0, 1.0], 2, 1, 3);
        assert_eq!(g.size(), (6, 3));
        assert_eq!(g.pixel(2, 2), [0, 0, 0]);
        assert_eq!(g.pixel(3, 0), [255, 255, 255]);
        // A half bar fills the lower half of its column only.
        let b = bars(&[0.0, 0.5], 4, 10);
        assert_eq!(b.size(), (11, 10));
        let (x_second, x_first) = (1 + 5 + 1, 2);
        assert_ne!(b.pixel(x_second, 9), b.pixel(x_second, 0));
        assert_eq!(b.pixel(x_first, 9), b.pixel(x_first, 0));
        // Stacking and lining up keep each part whole, with the gap between.
        let c = column(&[g.clone(), b.clone()]);
        assert_eq!(c.size(), (11, 3 + GAP + 10 + GAP));
        assert_eq!(c.pixel(2, 2), [0, 0, 0]);
        assert_eq!(c.pixel(x_second, 3 + GAP + 9), b.pixel(x_second, 9));
        let r = row(&[g.clone(), b]);
        assert_eq!(r.size(), (6 + GAP + 11 + GAP, 10));
        assert_eq!(r.pixel(6 + GAP + x_second, 9), [230, 120, 40]);
    }
}
