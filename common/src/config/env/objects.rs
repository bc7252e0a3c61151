//! The object settings of the thesis (§3.5, Algorithm 3.1; §4.2): how many objects of which
//! size and shape are dropped into the cup. Testing really uses sizes and amounts training
//! never saw.
use serde::{Deserialize, Deserializer, Serialize, Serializer, de::Error as _};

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

/// Object amounts and sizes of one's own (`[env.objects]`), in place of the setting's: "how does
/// the policy pour 40 cubes of 22 mm?". An empty list keeps the setting's (the default, for
/// both). Each episode draws one amount and one side uniformly from the lists, as from a
/// setting's; its `setting` label stays the config's.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObjectsConfig {
    /// Objects per episode (each ≥ 1); empty: the setting's.
    pub amounts: Vec<u32>,
    /// Cube sides, m (the equal-volume cube's for other shapes); empty: the setting's.
    pub sides: Vec<f32>,
}

/// The smallest cube side the objects may have, m: the scene's contact distances (1 cm
/// prediction, 5 mm contact recycling) are tuned for objects of centimetres.
pub const MIN_SIDE: f32 = 0.005;
/// The most objects an episode may drop into the cup (the simulation's cost grows with them).
pub const MAX_AMOUNT: u32 = 200;

impl ObjectsConfig {
    /// Checks the lists against the cup (`scene`): every amount 1 to `MAX_AMOUNT` (200), every side
    /// from `MIN_SIDE` (5 mm) to a third of the cup's bottom diameter, and the largest pile (most
    /// objects of the largest side) at most half the cup's volume in solid objects (a pile
    /// packs to about 60 %, so it fills about five sixths of the cup).
    pub fn validate(&self, scene: &super::SceneConfig) -> Result<(), String> {
        if let Some(a) = self.amounts.iter().find(|a| !(1..=MAX_AMOUNT).contains(*a)) {
            return Err(format!(
                "objects.amounts: {a} objects; an amount must lie in 1 to {MAX_AMOUNT}"
            ));
        }
        let widest = scene.cup_bottom_diameter / 3.0;
        if let Some(s) = self
            .sides
            .iter()
            .find(|s| !(s.is_finite() && **s >= MIN_SIDE && **s <= widest))
        {
            return Err(format!(
                "objects.sides: {s} m; a side must lie in {MIN_SIDE} to {widest:.3} m (a third of the cup's {:.3} m bottom) and is given in metres",
                scene.cup_bottom_diameter
            ));
        }
        Ok(())
    }

    /// Whether `amount` objects of side `side` fit in the cup of `scene` (half its volume in
    /// solid objects).
    pub fn fits(scene: &super::SceneConfig, amount: u32, side: f32) -> bool {
        let (rb, rt, h) = (
            scene.cup_bottom_diameter / 2.0,
            scene.cup_top_diameter / 2.0,
            scene.cup_height,
        );
        let cup = std::f32::consts::PI * h / 3.0 * (rb * rb + rb * rt + rt * rt);
        amount as f32 * side.powi(3) <= 0.5 * cup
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

/// Serialises a [`Setting`] and a [`Shape`] by name.
macro_rules! serde_by_name {
    ($ty:ty, $parse:expr) => {
        impl Serialize for $ty {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl<'de> Deserialize<'de> for $ty {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let name = String::deserialize(d)?;
                $parse(&name).map_err(D::Error::custom)
            }
        }
    };
}

serde_by_name!(Setting, |s: &str| s.parse::<Setting>());
serde_by_name!(Shape, |s: &str| Shape::parse_list(s).and_then(
    |v| match v[..] {
        [one] => Ok(one),
        _ => Err(format!("{s:?} is not one shape")),
    }
));
