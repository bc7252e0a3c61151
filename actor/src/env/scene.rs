//! The pouring scene in rapier3d: floor, bounding walls, the target box, the cup (a kinematic
//! body with one compound collider of cuboid wall segments and a bottom) and the objects.
//!
//! World frame: z up, metres; the movement plane is x = 0 with +y toward the box. The floor's
//! top is z = 0 and the box stands on it. Every number's source is in [`SceneConfig`].
use rand::Rng;
use rapier3d::prelude::*;

use super::physics::World;
use super::settings::{Pile, Shape};

pub use pour_common::config::SceneConfig;

/// Where the scene's parts are, from its config (world frame).
pub trait SceneGeometry {
    /// World position of the box's base centre (inner floor level is `box_wall` above it).
    fn box_base(&self, cup_start: Vector) -> Vector;

    /// Whether a point (world) lies inside the box: within its inner square, between its floor
    /// and `rim_margin` above its rim.
    fn in_box(&self, box_base: Vector, p: Vector, rim_margin: f32) -> bool;

    /// Whether a point given in the cup frame (origin at the cup centre, z along the axis) lies
    /// inside the cup, up to `rim_margin` above the rim.
    fn in_cup_local(&self, p: Vector, rim_margin: f32) -> bool;
}

impl SceneGeometry for SceneConfig {
    fn box_base(&self, cup_start: Vector) -> Vector {
        Vector::new(
            cup_start.x,
            cup_start.y + self.box_offset_y,
            cup_start.z - self.box_offset_below - self.box_height / 2.0,
        )
    }

    fn in_box(&self, box_base: Vector, p: Vector, rim_margin: f32) -> bool {
        let h = self.box_side / 2.0;
        (p.x - box_base.x).abs() < h
            && (p.y - box_base.y).abs() < h
            && p.z > box_base.z
            && p.z < box_base.z + self.box_height + rim_margin
    }

    fn in_cup_local(&self, p: Vector, rim_margin: f32) -> bool {
        let z = p.z + self.cup_height / 2.0;
        z > 0.0
            && z < self.cup_height + rim_margin
            && (p.x * p.x + p.y * p.y).sqrt() < self.cup_radius_at(z)
    }
}

/// Collision groups: the temporary funnel used while filling the cup only touches objects.
const GROUP_OBJECTS: Group = Group::GROUP_1;
const GROUP_SCENE: Group = Group::GROUP_2;
const GROUP_FUNNEL: Group = Group::GROUP_3;

/// The bodies of a built scene.
pub struct Scene {
    /// The physics world.
    pub world: World,
    /// The cup's kinematic body (its frame is the cup frame).
    pub cup: RigidBodyHandle,
    /// The objects, in spawn order.
    pub objects: Vec<RigidBodyHandle>,
    /// The box's base centre, world.
    pub box_base: Vector,
    /// The scene's dimensions.
    pub config: SceneConfig,
    /// The extra substeps the last [`Scene::set_cup_substeps`] gave (0: no object has any).
    cup_extra: usize,
}

fn fixed_box(world: &mut World, centre: Vector, half: Vector, friction: f32) {
    world.add_fixed(
        centre,
        ColliderBuilder::cuboid(half.x, half.y, half.z)
            .friction(friction)
            .collision_groups(InteractionGroups::new(
                GROUP_SCENE,
                GROUP_OBJECTS,
                InteractionTestMode::And,
            )),
    );
}

impl Scene {
    /// Builds the floor, the arena walls, the box and the cup (at `cup_pose`), with no objects.
    /// `cup_start` is the cup centre's start position the box is placed relative to.
    pub fn new(config: SceneConfig, dt: f32, cup_start: Vector, cup_pose: Pose) -> Scene {
        let mut world = World::new(dt);
        let c = &config;
        let f = c.surface_friction;
        // Floor: a slab whose top is z = 0.
        let a = c.arena_half;
        fixed_box(
            &mut world,
            Vector::new(0.0, 0.0, -0.05),
            Vector::new(a + 0.1, a + 0.1, 0.05),
            f,
        );
        // Arena walls.
        let hz = c.arena_wall_height / 2.0;
        for (centre, half) in [
            (
                Vector::new(a + 0.05, 0.0, hz),
                Vector::new(0.05, a + 0.1, hz),
            ),
            (
                Vector::new(-a - 0.05, 0.0, hz),
                Vector::new(0.05, a + 0.1, hz),
            ),
            (
                Vector::new(0.0, a + 0.05, hz),
                Vector::new(a + 0.1, 0.05, hz),
            ),
            (
                Vector::new(0.0, -a - 0.05, hz),
                Vector::new(a + 0.1, 0.05, hz),
            ),
        ] {
            fixed_box(&mut world, centre, half, f);
        }
        // The target box: a base plate and four walls around the inner square.
        let box_base = c.box_base(cup_start);
        let (s, w, h) = (c.box_side / 2.0, c.box_wall / 2.0, c.box_height / 2.0);
        fixed_box(
            &mut world,
            box_base + Vector::new(0.0, 0.0, w),
            Vector::new(s + 2.0 * w, s + 2.0 * w, w),
            f,
        );
        for (dx, dy, half) in [
            (s + w, 0.0, Vector::new(w, s + 2.0 * w, h)),
            (-(s + w), 0.0, Vector::new(w, s + 2.0 * w, h)),
            (0.0, s + w, Vector::new(s, w, h)),
            (0.0, -(s + w), Vector::new(s, w, h)),
        ] {
            fixed_box(&mut world, box_base + Vector::new(dx, dy, h), half, f);
        }

        let cup = world
            .bodies
            .insert(RigidBodyBuilder::kinematic_position_based().pose(cup_pose));
        world
            .colliders
            .insert_with_parent(cup_collider(c), cup, &mut world.bodies);
        Scene {
            world,
            cup,
            objects: Vec::new(),
            box_base,
            config,
            cup_extra: 0,
        }
    }

    /// Drops the pile into the upright cup from random heights and lets it settle for
    /// `settle_frames`; a temporary funnel above the rim keeps every object in the cup while it
    /// falls and is removed afterwards.
    pub fn fill(&mut self, pile: &Pile, settle_frames: usize, rng: &mut impl Rng) {
        let c = self.config.clone();
        let cup_pose = *self.world.bodies[self.cup].position();
        // Funnel: a tall tube on the rim, touching only objects, on a fixed body of its own at the
        // cup's pose (the cup holds still while it fills). It is removed with its body afterwards:
        // removing colliders from the cup's own body broke the cup's remaining colliders (objects
        // then fell through its bottom).
        let rt = c.cup_top_diameter / 2.0;
        let funnel_height = 1.5;
        let funnel = self
            .world
            .bodies
            .insert(RigidBodyBuilder::fixed().pose(cup_pose));
        for collider in wall_segments(
            rt,
            rt,
            funnel_height,
            c.cup_wall,
            c.cup_segments,
            c.cup_height / 2.0,
        ) {
            self.world.colliders.insert_with_parent(
                collider.collision_groups(InteractionGroups::new(
                    GROUP_FUNNEL,
                    GROUP_OBJECTS,
                    InteractionTestMode::And,
                )),
                funnel,
                &mut self.world.bodies,
            );
        }
        // Objects on a column of layers in the funnel, from the rim upward, spaced by their
        // bounding-sphere diameter so no two overlap whatever their orientation, with random gaps
        // between layers and random horizontal jitter (so every episode's pile differs). They
        // fall into the cup.
        let a = pile.side;
        let bound = match pile.shape {
            Shape::Cuboid => a * 3f32.sqrt(),
            Shape::Cylinder => 2.0 * pile.shape.radius(a) * 2f32.sqrt(),
            Shape::Sphere => 2.0 * pile.shape.radius(a),
        } * 1.05;
        let ring = (rt - bound / 2.0 - 0.002).max(0.0);
        let per_layer = layer_positions(ring, bound);
        let mut z = c.cup_height / 2.0 + bound / 2.0;
        let mut placed = 0;
        while placed < pile.amount as usize {
            for p in &per_layer {
                if placed == pile.amount as usize {
                    break;
                }
                let jitter = (bound * 0.05).min(0.002);
                let local = Vector::new(
                    p.0 + rng.random_range(-jitter..=jitter),
                    p.1 + rng.random_range(-jitter..=jitter),
                    z,
                );
                let world_p = cup_pose.transform_point(local);
                let rotation = uniform_rotation(rng);
                let body = RigidBodyBuilder::dynamic()
                    .pose(Pose::from_parts(world_p, rotation))
                    .ccd_enabled(true)
                    // A sleeping object would not follow the slowly turning cup: its wall would sweep
                    // into the pile until the solver ejects it explosively.
                    .can_sleep(false);
                let handle = self.world.add_dynamic(body, object_collider(&c, pile));
                self.objects.push(handle);
                placed += 1;
            }
            z += bound * rng.random_range(1.0..1.6);
        }
        // Settle: at least half a second, at most `settle_frames`, until nothing moves.
        for frame in 0..settle_frames {
            self.world.step();

            if frame >= 30 && self.max_object_speed() < 0.05 {
                break;
            }
        }
        self.world.remove_body(funnel);
    }

    /// Lets the objects that have left the cup fall asleep once at rest (those in the cup must
    /// stay awake to follow it; see `fill`). Saves the solver most of the spilled or poured pile.
    pub fn let_poured_objects_sleep(&mut self) {
        let inv = self.world.bodies[self.cup].position().inverse();
        for h in &self.objects {
            let body = &mut self.world.bodies[*h];
            if body.activation().normalized_linear_threshold < 0.0
                && !self
                    .config
                    .in_cup_local(inv.transform_point(body.translation()), 0.02)
            {
                let a = body.activation_mut();
                a.normalized_linear_threshold =
                    RigidBodyActivation::default_normalized_linear_threshold();
                a.angular_threshold = RigidBodyActivation::default_angular_threshold();
            }
        }
    }

    /// Gives the objects in the cup `extra` solver substeps beyond the world's
    /// `num_solver_iterations` (rapier's per-body additional solver iterations, which apply to
    /// the whole connected pile they touch), and the objects out of it none.
    pub fn set_cup_substeps(&mut self, extra: usize) {
        // Called every frame; at the defaults every call asks for none, and then no object
        // has any to take away.
        if extra == 0 && self.cup_extra == 0 {
            return;
        }
        self.cup_extra = extra;
        let inv = self.world.bodies[self.cup].position().inverse();
        for h in &self.objects {
            let body = &mut self.world.bodies[*h];
            let extra = if self
                .config
                .in_cup_local(inv.transform_point(body.translation()), 0.02)
            {
                extra
            } else {
                0
            };
            if body.additional_solver_iterations() != extra {
                body.set_additional_solver_iterations(extra);
            }
        }
    }

    /// Whether the cup, placed at `cup_pose`, would overlap a fixed part of the scene (the floor,
    /// the arena walls, the box). The cup is kinematic: rapier moves it through fixed bodies
    /// without a contact, so the movement square has to keep it clear of them (tested).
    pub fn cup_overlaps_fixed(&self, cup_pose: Pose) -> bool {
        super::reach::Clearance::of(self).overlaps(cup_pose)
    }

    /// The fastest object's speed, m/s.
    pub fn max_object_speed(&self) -> f32 {
        self.objects
            .iter()
            .map(|h| self.world.bodies[*h].linvel().length())
            .fold(0.0, f32::max)
    }

    /// Counts objects in the box, in the cup, and elsewhere (the outliers).
    pub fn count(&self) -> Counts {
        let cup_pose = *self.world.bodies[self.cup].position();
        let inv = cup_pose.inverse();
        let mut counts = Counts::default();
        for h in &self.objects {
            let p = self.world.bodies[*h].translation();
            if self.config.in_box(self.box_base, p, 0.05) {
                counts.in_box += 1;
            } else if self.config.in_cup_local(inv.transform_point(p), 0.0) {
                counts.in_cup += 1;
            } else {
                counts.outliers += 1;
            }
        }
        counts
    }

    /// Whether every object's count is final: nothing still moving can change which of box,
    /// cup and outliers it counts in, with the cup held still. An object is final when it is
    /// asleep; or in the box and slower than `speed` m/s; or outside the box's square below its
    /// rim and not rising (the box's walls keep it out: it stays an outlier however far it
    /// slides on the ice-slick floor), or elsewhere and slower than `speed`; or in the cup and
    /// slower than `speed`. One in flight, or
    /// still sliding in the cup, is not final.
    pub fn counts_final(&self, speed: f32) -> bool {
        let inv = self.world.bodies[self.cup].position().inverse();
        let rim = self.box_base.z + self.config.box_height;
        self.objects.iter().all(|h| {
            let b = &self.world.bodies[*h];
            if b.is_sleeping() {
                return true;
            }
            let p = b.translation();
            let v = b.linvel();
            // At rest anywhere is final; moving is final only for an outlier on the floor.
            let outside = !self.config.in_box(self.box_base, p, 0.05)
                && !self.config.in_cup_local(inv.transform_point(p), 0.0);
            v.length() < speed || (outside && p.z < rim && v.z < speed)
        })
    }

    /// Whether every object, in the cup or out of it, has come to rest (asleep, or slower than
    /// `speed` m/s).
    pub fn objects_at_rest(&self, speed: f32) -> bool {
        self.objects.iter().all(|h| {
            let b = &self.world.bodies[*h];
            b.is_sleeping() || b.linvel().length() < speed
        })
    }
}

/// Where the objects are, at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counts {
    /// Objects inside the target box.
    pub in_box: u32,
    /// Objects still in the cup.
    pub in_cup: u32,
    /// Objects elsewhere: spilled.
    pub outliers: u32,
}

impl Counts {
    /// All objects.
    pub fn total(&self) -> u32 {
        self.in_box + self.in_cup + self.outliers
    }
}

/// A rotation drawn uniformly (Shoemake's method: a uniform point on the unit quaternion sphere).
fn uniform_rotation(rng: &mut impl Rng) -> Rotation {
    let (u1, u2, u3): (f32, f32, f32) = (rng.random(), rng.random(), rng.random());
    let tau = std::f32::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    Rotation::from_xyzw(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    )
    .normalize()
}

/// Positions (x, y) of one layer: the centre, then rings spaced by `spacing` inside `radius`.
fn layer_positions(radius: f32, spacing: f32) -> Vec<(f32, f32)> {
    let mut out = vec![(0.0, 0.0)];
    let mut r = spacing;
    while r <= radius + 1e-6 {
        let n = ((std::f32::consts::TAU * r) / spacing).floor() as usize;
        for k in 0..n {
            let phi = std::f32::consts::TAU * k as f32 / n as f32;
            out.push((r * phi.cos(), r * phi.sin()));
        }
        r += spacing;
    }
    out
}

/// The cup in the cup frame, as one compound collider of cuboids (parry's dedicated
/// cuboid–cuboid contact path; one collider pair per object, whose manifolds rapier clusters):
/// - the wall: `cup_segments` slabs `cup_wall` thick, each tangent to the inner cone along its
///   middle line and leaning with it, wide enough to overlap its neighbours outside the inner
///   wall (the inside is the polygon circumscribing the thesis's cone, at most 0.6 mm outside
///   it at the rim for 24 segments);
/// - the bottom: four `BOTTOM_DEPTH`-thick strips under the inner bottom face, turned by 45°
///   from each other, whose union is a polygon covering the bottom out to the wall's middle
///   and ending inside the wall's outer face.
///
/// Its top is the inner bottom face, `cup_wall` above the cup's lower end. The bottom is
/// `BOTTOM_DEPTH` thick downward rather than `cup_wall`: objects wedged in the corner while the
/// arm jerks the cup were pushed through a 5 mm one; only the underside, which nothing inside
/// the cup can reach, differs from a thin bottom.
fn cup_collider(c: &SceneConfig) -> ColliderBuilder {
    const BOTTOM_DEPTH: f32 = 0.02;
    let rb = c.cup_bottom_diameter / 2.0;
    let rt = c.cup_top_diameter / 2.0;
    let (h, t) = (c.cup_height, c.cup_wall);
    let half = std::f32::consts::PI / c.cup_segments as f32;
    // The inner wall runs from radius rb at z = −h/2 to rt at h/2, leaning out by `lean`.
    let lean = ((rt - rb) / h).atan();
    let slant = h.hypot(rt - rb);
    // Half width: the circumscribed polygon's half edge at the rim's outer face, plus overlap.
    let width = (rt + t) * half.tan() + 0.002;
    let mid = (rb + rt) / 2.0 + lean.cos() * t / 2.0;
    let mut parts: Vec<(Pose, SharedShape)> = (0..c.cup_segments)
        .map(|k| {
            let phi = 2.0 * half * k as f32 + half;
            let rotation = Rotation::from_rotation_z(phi) * Rotation::from_rotation_y(lean);
            let centre = Vector::new(mid * phi.cos(), mid * phi.sin(), -lean.sin() * t / 2.0);
            (
                Pose::from_parts(centre, rotation),
                SharedShape::cuboid(t / 2.0, width, slant / 2.0 + t * lean.tan()),
            )
        })
        .collect();
    // Strips of half length rb + t/2 and half width 23 mm: at 22.5° from a strip's axis (the
    // farthest any direction is from one) they reach 23 / sin 22.5° = 60 mm > rb + t/2 = 55 mm,
    // and their corners lie √(55² + 23²) = 59.6 mm out, inside the 60 mm outer face.
    let strip = rb + t / 2.0;
    let strip_half_width = 0.023;
    let z = -h / 2.0 + t - BOTTOM_DEPTH / 2.0;
    for k in 0..4 {
        parts.push((
            Pose::from_parts(
                Vector::new(0.0, 0.0, z),
                Rotation::from_rotation_z(std::f32::consts::FRAC_PI_4 * k as f32),
            ),
            SharedShape::cuboid(strip, strip_half_width, BOTTOM_DEPTH / 2.0),
        ));
    }
    ColliderBuilder::new(SharedShape::compound(parts))
        .friction(c.surface_friction)
        .collision_groups(scene_groups())
}

fn scene_groups() -> InteractionGroups {
    InteractionGroups::new(GROUP_SCENE, GROUP_OBJECTS, InteractionTestMode::And)
}

/// Convex wall segments of a truncated cone (inner radius `r0` at `z0`, `r1` at `z0 + height`),
/// `thickness` thick radially, split into `n` segments around the axis.
fn wall_segments(
    r0: f32,
    r1: f32,
    height: f32,
    thickness: f32,
    n: usize,
    z0: f32,
) -> Vec<ColliderBuilder> {
    // Inner vertices sit on the cone, so the polygonal inner wall lies just inside the circle;
    // outer vertices are pushed out so each segment is `thickness` thick at its chord.
    let half = std::f32::consts::PI / n as f32;
    let out_scale = 1.0 / half.cos();
    (0..n)
        .map(|k| {
            let phis = [2.0 * half * k as f32, 2.0 * half * (k + 1) as f32];
            let mut pts = Vec::with_capacity(8);
            for phi in phis {
                let (s, c) = phi.sin_cos();
                for (r, z) in [(r0, z0), (r1, z0 + height)] {
                    let ro = (r + thickness) * out_scale;
                    pts.push(Vector::new(r * c, r * s, z));
                    pts.push(Vector::new(ro * c, ro * s, z));
                }
            }
            ColliderBuilder::convex_hull(&pts)
                .expect("a wall segment's points span a volume")
                .friction(0.5)
                .collision_groups(scene_groups())
        })
        .collect()
}

/// One object's collider: the pile's shape and size, its mass, ice friction with the `Min`
/// combine rule.
#[cfg(test)]
impl Scene {
    /// The default scene placed for a cup starting at `start` (world), the cup upright with
    /// its centre at `cup`, and one axis-aligned cube of side `side` with its centre at `at`,
    /// nothing stepped: the cameras' tests place an object where a reading can be worked out
    /// by hand.
    pub(crate) fn with_one_cube(start: Vector, cup: Vector, at: Vector, side: f32) -> Scene {
        let mut scene = Scene::new(
            SceneConfig::default(),
            1.0 / 60.0,
            start,
            Pose::from_translation(cup),
        );
        let pile = Pile {
            amount: 1,
            side,
            shape: Shape::Cuboid,
        };
        let body = RigidBodyBuilder::dynamic().pose(Pose::from_translation(at));
        let collider = object_collider(&scene.config, &pile);
        let handle = scene.world.add_dynamic(body, collider);
        scene.objects.push(handle);
        scene
    }
}

fn object_collider(c: &SceneConfig, pile: &Pile) -> ColliderBuilder {
    let a = pile.side;
    let r = pile.shape.radius(a);
    let builder = match pile.shape {
        Shape::Cuboid => ColliderBuilder::cuboid(a / 2.0, a / 2.0, a / 2.0),
        Shape::Cylinder => ColliderBuilder::cylinder(r, r),
        Shape::Sphere => ColliderBuilder::ball(r),
    };
    builder
        .mass(c.object_mass)
        .friction(c.object_friction)
        .friction_combine_rule(CoefficientCombineRule::Min)
        .collision_groups(InteractionGroups::new(
            GROUP_OBJECTS,
            GROUP_OBJECTS | GROUP_SCENE | GROUP_FUNNEL,
            InteractionTestMode::And,
        ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layer_positions_keep_their_spacing() {
        let pts = layer_positions(0.05, 0.02);
        for (i, a) in pts.iter().enumerate() {
            assert!((a.0 * a.0 + a.1 * a.1).sqrt() <= 0.05 + 1e-6);
            for b in &pts[..i] {
                let d = ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
                assert!(d >= 0.02 * 0.99, "{a:?} {b:?} {d}");
            }
        }
        assert!(pts.len() > 5);
    }

    #[test]
    fn the_cup_radius_runs_from_bottom_to_rim() {
        let c = SceneConfig::default();
        assert!((c.cup_radius_at(0.0) - 0.05).abs() < 1e-6);
        assert!((c.cup_radius_at(0.2) - 0.0715).abs() < 1e-6);
        assert!(c.in_cup_local(Vector::new(0.0, 0.06, 0.09), 0.0));
        assert!(!c.in_cup_local(Vector::new(0.0, 0.06, -0.09), 0.0));
        assert!(!c.in_cup_local(Vector::new(0.0, 0.0, 0.11), 0.0));
    }

    #[test]
    fn the_box_sits_41_cm_below_and_21_cm_beside_the_cup_start() {
        let c = SceneConfig::default();
        let base = c.box_base(Vector::new(0.0, 0.0, 0.45));
        assert!((base.y - 0.21).abs() < 1e-6);
        // the box's centre (4 cm above its base) is 41 cm below the cup centre
        assert!((0.45 - (base.z + 0.04) - 0.41).abs() < 1e-6);
        assert!(c.in_box(base, base + Vector::new(0.07, -0.07, 0.02), 0.0));
        assert!(!c.in_box(base, base + Vector::new(0.08, 0.0, 0.02), 0.0));
    }
}
