//! The object settings of the thesis (§3.5, Algorithm 3.1; §4.2): how many objects of which size
//! and shape are dropped into the cup. Testing really uses sizes and amounts training never saw.
use rand::Rng;
use rand::seq::IndexedRandom;

pub use pour_common::config::{
    Setting, Shape, TESTING_AMOUNTS, TESTING_SIDES, TRAINING_AMOUNTS, TRAINING_SIDES,
};

/// What one episode pours: drawn from a setting and a shape list by the episode's seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pile {
    /// Number of objects.
    pub amount: u32,
    /// The cube side the objects' size derives from, m.
    pub side: f32,
    /// Their shape (one shape per episode).
    pub shape: Shape,
}

impl Pile {
    /// Draws the amount, the size and the shape uniformly from `amounts`, `sides` (a
    /// setting's, or `[env.objects]`'s: [`pour_common::config::EnvConfig::amounts`]) and
    /// `shapes`.
    pub fn draw(amounts: &[u32], sides: &[f32], shapes: &[Shape], rng: &mut impl Rng) -> Pile {
        Pile {
            amount: *amounts.choose(rng).expect("amounts are non-empty"),
            side: *sides.choose(rng).expect("sides are non-empty"),
            shape: *shapes.choose(rng).unwrap_or(&Shape::Cuboid),
        }
    }

    /// κ of the pile's objects, 1/m.
    pub fn kappa(&self) -> f32 {
        self.shape.kappa(self.side)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn kappa_of_every_size_matches_the_formula() {
        for a in TRAINING_SIDES.iter().chain(&TESTING_SIDES) {
            // cube: 6 faces of a² over a³
            assert!((Shape::Cuboid.kappa(*a) - 6.0 / a).abs() < 1e-3);
        }
        assert!((Shape::Cuboid.kappa(0.025) - 240.0).abs() < 1e-3);
        // Equal volume, so the sphere has the least surface, then the cylinder, then the cube.
        let a = 0.02;
        let (c, y, s) = (
            Shape::Cuboid.kappa(a),
            Shape::Cylinder.kappa(a),
            Shape::Sphere.kappa(a),
        );
        assert!(s < y && y < c, "{s} {y} {c}");
        // sphere: r = a (3/4π)^(1/3) = 0.6204 a, κ = 3/r = 4.836/a
        assert!((s - 4.836 / a).abs() < 0.01 * s);
        // cylinder h = 2r: surface 2πr² + 2πr·2r = 6πr², volume 2πr³, κ = 3/r
        let r = Shape::Cylinder.radius(a);
        assert!((std::f32::consts::PI * r * r * 2.0 * r - a * a * a).abs() < 1e-9);
    }

    #[test]
    fn testing_objects_are_unseen_in_training() {
        for a in TESTING_AMOUNTS {
            assert!(!TRAINING_AMOUNTS.contains(&a));
        }
        for s in TESTING_SIDES {
            assert!(!TRAINING_SIDES.contains(&s));
        }
    }

    #[test]
    fn piles_come_from_their_setting_and_repeat_for_a_seed() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        for _ in 0..100 {
            let t = Setting::Testing;
            let p = Pile::draw(t.amounts(), t.sides(), &[Shape::Cuboid], &mut rng);
            assert!(TESTING_AMOUNTS.contains(&p.amount) && TESTING_SIDES.contains(&p.side));
        }
        let draw = |seed| {
            Pile::draw(
                Setting::Training.amounts(),
                Setting::Training.sides(),
                &Shape::ALL,
                &mut rand::rngs::StdRng::seed_from_u64(seed),
            )
        };
        assert_eq!(draw(9), draw(9));
    }

    /// `[env.objects]` replaces the setting's lists; the default keeps them, draw for draw.
    #[test]
    fn objects_of_ones_own_replace_the_settings_and_bad_ones_are_refused() {
        use pour_common::config::{EnvConfig, ObjectsConfig};
        let own = EnvConfig {
            objects: ObjectsConfig {
                amounts: vec![40],
                sides: vec![0.022],
            },
            ..EnvConfig::default()
        };
        own.validate().unwrap();
        assert_eq!((own.amounts(), own.sides()), (&[40][..], &[0.022][..]));
        let default = EnvConfig::default();
        assert_eq!(default.amounts(), &TRAINING_AMOUNTS[..]);
        let draw = |c: &EnvConfig| {
            Pile::draw(
                c.amounts(),
                c.sides(),
                &c.shapes,
                &mut rand::rngs::StdRng::seed_from_u64(5),
            )
        };
        assert_eq!(draw(&own).amount, 40);
        assert_eq!(draw(&own).side, 0.022);
        // Only the amounts given: the setting's sides stay.
        let amounts_only = EnvConfig {
            objects: ObjectsConfig {
                amounts: vec![33],
                sides: vec![],
            },
            ..EnvConfig::default()
        };
        assert!(TRAINING_SIDES.contains(&draw(&amounts_only).side));
        let refused = |amounts: Vec<u32>, sides: Vec<f32>| {
            EnvConfig {
                objects: ObjectsConfig { amounts, sides },
                ..EnvConfig::default()
            }
            .validate()
            .unwrap_err()
            .to_string()
        };
        assert!(refused(vec![0], vec![]).contains("1 to 200"));
        // 22 mm given as 22 (millimetres, not metres), and a side the cup cannot hold.
        assert!(refused(vec![], vec![22.0]).contains("metres"));
        assert!(refused(vec![], vec![0.05]).contains("a third of the cup"));
        // 200 cubes of 3 cm: more than half the cup's volume.
        assert!(refused(vec![200], vec![0.03]).contains("do not fit in the cup"));
    }

    #[test]
    fn shape_lists_parse_and_bad_names_are_refused() {
        assert_eq!(
            Shape::parse_list("cuboid,sphere").unwrap(),
            vec![Shape::Cuboid, Shape::Sphere]
        );
        assert!(Shape::parse_list("cube").unwrap_err().contains("cube"));
    }
}
