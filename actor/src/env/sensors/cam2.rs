//! Cam2, the side cross-section camera (thesis §3.3.1.2): a 256×32 view of a horizontal band
//! above the box, centred on the box, cut into 7 sections across its width. Each section's value
//! is the covered width of the bounding boxes of the objects in it over the section's width,
//! capped at 1.
//!
//! The camera looks along x at the movement plane, so an object's bounding box in the image is
//! its world bounding box projected on y (width) and z (height); we compute that directly from
//! the bodies instead of rendering and detecting (the thesis ran a bounding-box detector on the
//! image). The projection is orthographic: objects stay within a few cm of the plane, 32.5 cm
//! from the camera, so perspective would change widths by under 10 %.
use crate::env::scene::{Scene, SceneGeometry};

/// Sections across the view's width (thesis: 7; the observation layout's
/// [`CAM2_SECTIONS`](pour_common::layout::CAM2_SECTIONS)).
pub const SECTIONS: usize = pour_common::layout::CAM2_SECTIONS;

pub use pour_common::config::Cam2Config;

/// The band Cam2 sees: [y_min, y_max] × [z_min, z_max], world, m.
pub fn view(scene: &Scene, c: &Cam2Config) -> [[f32; 2]; 2] {
    let centre_y = scene.box_base.y;
    let centre_z = scene.box_base.z + scene.config.box_height / 2.0 + c.height_above_box;
    let half_w = c.width / 2.0;
    let half_h = c.width * c.pixels[1] as f32 / c.pixels[0] as f32 / 2.0;
    [
        [centre_y - half_w, centre_y + half_w],
        [centre_z - half_h, centre_z + half_h],
    ]
}

/// The 7 section values from bounding boxes given as (y_min, y_max, z_min, z_max).
pub fn sections_of(boxes: &[[f32; 4]], view: [[f32; 2]; 2]) -> [f32; SECTIONS] {
    let [[y0, y1], [z0, z1]] = view;
    let section = (y1 - y0) / SECTIONS as f32;
    let mut out = [0.0f32; SECTIONS];
    for b in boxes {
        // Only boxes that cross the band; the centre's y picks the section (thesis: "the x
        // coordinate is then used to index which section the objects are").
        if b[3] < z0 || b[2] > z1 {
            continue;
        }
        let centre = (b[0] + b[1]) / 2.0;
        if centre < y0 || centre >= y1 {
            continue;
        }
        let k = (((centre - y0) / section) as usize).min(SECTIONS - 1);
        out[k] += (b[1] - b[0]) / section;
    }
    for v in &mut out {
        *v = v.min(1.0);
    }
    out
}

/// Cam2's reading of a scene: the objects outside the cup (those inside are hidden by its wall).
pub fn sections(scene: &Scene, c: &Cam2Config) -> [f32; SECTIONS] {
    let inv = scene.world.bodies[scene.cup].position().inverse();
    let mut boxes = Vec::new();
    for h in &scene.objects {
        let body = &scene.world.bodies[*h];
        if scene
            .config
            .in_cup_local(inv.transform_point(body.translation()), 0.0)
        {
            continue;
        }
        for collider in body.colliders() {
            let aabb = scene.world.colliders[*collider].compute_aabb();
            boxes.push([aabb.mins.y, aabb.maxs.y, aabb.mins.z, aabb.maxs.z]);
        }
    }
    sections_of(&boxes, view(scene, c))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rapier3d::prelude::Vector;

    #[test]
    fn a_cube_in_the_band_reads_in_the_section_worked_out_by_hand() {
        let c = Cam2Config::default();
        // The cup well away from the band, upright, on the plane the box is placed from.
        let cup = Vector::new(0.0, 0.3, 0.6);
        let probe = Scene::with_one_cube(cup, cup, cup, 0.025);
        let b = probe.box_base;
        let s = &probe.config;
        // The band's centre is 12.5 cm over the box's centre; its sections are 525 mm / 7 =
        // 75 mm wide, section 3 centred on the box. A 25 mm cube one section width (75 mm) to
        // the box's +y, at the band's height, is in section 4 and covers a third of it.
        let band_z = b.z + s.box_height / 2.0 + 0.125;
        let at = Vector::new(b.x, b.y + 0.075, band_z);
        let scene = Scene::with_one_cube(cup, cup, at, 0.025);
        let got = sections(&scene, &c);
        let mut want = [0.0; SECTIONS];
        want[4] = 0.025 / 0.075;
        assert!(
            got.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-4),
            "{got:?} vs {want:?}"
        );
        // The band is 525 · 32 / 256 = 65.6 mm tall: 50 mm above its centre the cube (from 37.5
        // mm above it) is over it; 30 mm above, it reaches into it and is seen whole.
        let scene = Scene::with_one_cube(cup, cup, at + Vector::new(0.0, 0.0, 0.05), 0.025);
        assert_eq!(sections(&scene, &c), [0.0; SECTIONS]);
        let scene = Scene::with_one_cube(cup, cup, at + Vector::new(0.0, 0.0, 0.03), 0.025);
        assert!((sections(&scene, &c)[4] - want[4]).abs() < 1e-4);
        // Inside the cup (the cup moved there, the box not) it is hidden by the wall.
        let scene = Scene::with_one_cube(cup, at, at, 0.025);
        assert_eq!(
            sections(&scene, &c),
            [0.0; SECTIONS],
            "in the cup: not seen"
        );
    }

    #[test]
    fn hand_placed_boxes_land_in_their_sections() {
        // A 0.7 m wide band from y = 0 to 0.7: sections of 0.1 m; z band 0..0.1.
        let view = [[0.0, 0.7], [0.0, 0.1]];
        let cube = |y: f32, z: f32| [y - 0.0125, y + 0.0125, z - 0.0125, z + 0.0125];
        // One 25 mm cube in section 3: 0.025 / 0.1 = 0.25.
        let s = sections_of(&[cube(0.35, 0.05)], view);
        let expected = [0.0, 0.0, 0.0, 0.25, 0.0, 0.0, 0.0];
        assert!(
            s.iter().zip(expected).all(|(a, b)| (a - b).abs() < 1e-5),
            "{s:?}"
        );
        // Two cubes in section 0 add up, five in section 6 cap at 1.
        let mut boxes = vec![cube(0.02, 0.05), cube(0.06, 0.05)];
        boxes.extend((0..5).map(|_| cube(0.65, 0.05)));
        let s = sections_of(&boxes, view);
        assert!((s[0] - 0.5).abs() < 1e-6 && s[6] == 1.0, "{s:?}");
        // Above or below the band, or beside the view: not seen.
        let s = sections_of(&[cube(0.35, 0.2), cube(0.35, -0.1), cube(0.8, 0.05)], view);
        assert_eq!(s, [0.0; SECTIONS]);
        // A box reaching into the band from below is seen.
        let s = sections_of(&[cube(0.15, -0.01)], view);
        assert!(s[1] > 0.0);
    }
}
