//! The object settings of the thesis (§3.5, Algorithm 3.1; §4.2): how many objects of which size
//! and shape are dropped into the cup. Testing really uses sizes and amounts training never saw.
use rand::Rng;
use rand::seq::IndexedRandom;

/// Which object set an episode draws from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Setting {
    /// Training: amounts {30, 35, 40, 45, 50}, cube sides {25, 19, 16} mm (Algorithm 3.1).
    #[default]
    Training,
    /// Testing: amounts {32, 36, 43, 46, 53}, sides {27, 20, 14} mm — unseen in training
    /// (thesis §4.2; its public code has 51 for 53, and its evaluation silently reused the
    /// training objects, REFERENCE.md §1 and §3).
    Testing,
}

/// Object amounts of the training setting.
pub const TRAINING_AMOUNTS: [u32; 5] = [30, 35, 40, 45, 50];
/// Cube sides of the training setting, m.
pub const TRAINING_SIDES: [f32; 3] = [0.025, 0.019, 0.016];
/// Object amounts of the testing setting.
pub const TESTING_AMOUNTS: [u32; 5] = [32, 36, 43, 46, 53];
/// Cube sides of the testing setting, m.
pub const TESTING_SIDES: [f32; 3] = [0.027, 0.020, 0.014];

impl Setting {
    /// The amounts an episode of this setting draws from.
    pub fn amounts(self) -> &'static [u32] {
        match self {
            Setting::Training => &TRAINING_AMOUNTS,
            Setting::Testing => &TESTING_AMOUNTS,
        }
    }

    /// The cube sides an episode of this setting draws from, m.
    pub fn sides(self) -> &'static [f32] {
        match self {
            Setting::Training => &TRAINING_SIDES,
            Setting::Testing => &TESTING_SIDES,
        }
    }

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Setting::Training => "training",
            Setting::Testing => "testing",
        }
    }
}

impl std::str::FromStr for Setting {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "training" => Ok(Setting::Training),
            "testing" => Ok(Setting::Testing),
            other => Err(format!(
                "unknown setting {other:?}; expected training or testing"
            )),
        }
    }
}

impl std::fmt::Display for Setting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// An object primitive. Cylinders and spheres have the cube's volume (and so its mass and
/// density): the "equivalent size" of the shapes setting (thesis Table 4.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Shape {
    /// A cube of side `a` (the thesis's ice cube).
    Cuboid,
    /// An upright cylinder with height = diameter and the volume of the cube.
    Cylinder,
    /// A sphere with the volume of the cube.
    Sphere,
}

impl Shape {
    /// Every shape.
    pub const ALL: [Shape; 3] = [Shape::Cuboid, Shape::Cylinder, Shape::Sphere];

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Shape::Cuboid => "cuboid",
            Shape::Cylinder => "cylinder",
            Shape::Sphere => "sphere",
        }
    }

    /// Parses a comma-separated list such as `cuboid,cylinder,sphere`.
    pub fn parse_list(s: &str) -> Result<Vec<Shape>, String> {
        let shapes = s
            .split(',')
            .map(|name| {
                Shape::ALL
                    .into_iter()
                    .find(|sh| sh.name() == name.trim())
                    .ok_or_else(|| {
                        format!("unknown shape {name:?}; expected cuboid, cylinder or sphere")
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        if shapes.is_empty() {
            return Err("no shape given".into());
        }
        Ok(shapes)
    }

    /// The radius of the cylinder or sphere whose volume equals a cube of side `a`
    /// (for a cuboid: half the side).
    pub fn radius(self, a: f32) -> f32 {
        match self {
            Shape::Cuboid => a / 2.0,
            // π r² (2r) = a³
            Shape::Cylinder => a / (2.0 * std::f32::consts::PI).cbrt(),
            // 4/3 π r³ = a³
            Shape::Sphere => a * (3.0 / (4.0 * std::f32::consts::PI)).cbrt(),
        }
    }

    /// κ, the surface-to-volume ratio (1/m) of one object of this shape at cube side `a`
    /// (thesis §3.3.1.2): 6/a for the cube, 3/r for the equal-volume cylinder (h = 2r) and sphere.
    pub fn kappa(self, a: f32) -> f32 {
        match self {
            Shape::Cuboid => 6.0 / a,
            Shape::Cylinder | Shape::Sphere => 3.0 / self.radius(a),
        }
    }
}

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
    /// Draws the amount, the size and the shape uniformly.
    pub fn draw(setting: Setting, shapes: &[Shape], rng: &mut impl Rng) -> Pile {
        Pile {
            amount: *setting
                .amounts()
                .choose(rng)
                .expect("amounts are non-empty"),
            side: *setting.sides().choose(rng).expect("sides are non-empty"),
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
            let p = Pile::draw(Setting::Testing, &[Shape::Cuboid], &mut rng);
            assert!(TESTING_AMOUNTS.contains(&p.amount) && TESTING_SIDES.contains(&p.side));
        }
        let draw = |seed| {
            Pile::draw(
                Setting::Training,
                &Shape::ALL,
                &mut rand::rngs::StdRng::seed_from_u64(seed),
            )
        };
        assert_eq!(draw(9), draw(9));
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
