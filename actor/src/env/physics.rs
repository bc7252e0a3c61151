//! The rapier3d world the pouring scene lives in: z up, SI units (m, kg, s), a fixed time step.
use rapier3d::prelude::*;

/// Standard gravity, m/s², along −z.
pub const GRAVITY: f32 = 9.81;

/// Every rapier3d structure one simulation needs, stepped together.
pub struct World {
    /// The bodies (fixed, kinematic, dynamic).
    pub bodies: RigidBodySet,
    /// The colliders attached to the bodies.
    pub colliders: ColliderSet,
    /// Integration settings; `dt` is the frame length.
    pub params: IntegrationParameters,
    gravity: Vector,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    /// rapier steps taken since the world was made (`actor bench` reports them per RL step).
    steps: u64,
}

impl World {
    /// An empty world with gravity along −z and frames of `dt` seconds.
    pub fn new(dt: f32) -> Self {
        let params = IntegrationParameters {
            dt,
            ..IntegrationParameters::default()
        };
        Self {
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            params,
            gravity: Vector::new(0.0, 0.0, -GRAVITY),
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            steps: 0,
        }
    }

    /// Adds a fixed body with one collider.
    pub fn add_fixed(&mut self, at: Vector, collider: ColliderBuilder) -> RigidBodyHandle {
        let body = self
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(at));
        self.colliders
            .insert_with_parent(collider, body, &mut self.bodies);
        body
    }

    /// Adds a dynamic body with one collider.
    pub fn add_dynamic(
        &mut self,
        body: RigidBodyBuilder,
        collider: ColliderBuilder,
    ) -> RigidBodyHandle {
        let body = self.bodies.insert(body);
        self.colliders
            .insert_with_parent(collider, body, &mut self.bodies);
        body
    }

    /// Removes a body and its colliders.
    pub fn remove_body(&mut self, handle: RigidBodyHandle) {
        self.bodies.remove(
            handle,
            &mut self.islands,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            true,
        );
    }

    /// The narrow phase: the contact pairs and their manifolds found by the last step (read
    /// by `crate::containment` for penetration depths).
    pub fn narrow_phase(&self) -> &NarrowPhase {
        &self.narrow_phase
    }

    /// rapier steps (full pipeline passes) taken since the world was made.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Advances the simulation by one rapier step of `params.dt` (a frame, or a part of one).
    pub fn step(&mut self) {
        self.steps += 1;
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }
}

/// The rapier pose (f32) of an arm-side pose (f64): the rotation matrix, rounded to f32, turned
/// into rapier's unit quaternion.
pub fn to_rapier(p: &nalgebra::IsometryMatrix3<f64>) -> Pose {
    let r = p.rotation;
    let col = |j: usize| Vector::new(r[(0, j)] as f32, r[(1, j)] as f32, r[(2, j)] as f32);
    let m = Mat3::from_cols(col(0), col(1), col(2));
    let t = p.translation.vector;
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_mat3(&m).normalize(),
    )
}
