//! Episodes as Foxglove scenes: an MCAP file with `foxglove.SceneUpdate` messages on
//! `/pour/scene` (the box, the cup as a truncated cone, every object as a cube, sphere or
//! cylinder, the arm as a line strip through its joints) and `foxglove.FrameTransform`
//! messages on `/tf` (world → `cup`), one per RL step, so a person opens the file in Foxglove's
//! 3D panel and watches the pour. Messages are JSON with the official JSON Schemas
//! (`SceneUpdate.json`, `FrameTransform.json`: from `@foxglove/schemas` 2.1.0, MIT licence).
//!
//! Time runs in simulated seconds; episode `k` starts at `k × 100 s`, so episodes follow each
//! other on Foxglove's timeline.
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions};
use rapier3d::prelude::*;
use serde_json::{Value, json};

use crate::env::PourEnv;

const SCENE_SCHEMA: &str = include_str!("SceneUpdate.json");
const TF_SCHEMA: &str = include_str!("FrameTransform.json");
/// Seconds between the starts of consecutive recorded episodes.
pub const EPISODE_SPACING_S: f64 = 100.0;

/// Errors of the recorder.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {detail}")]
pub struct RecordError {
    path: PathBuf,
    detail: String,
}

/// Writes scenes to an MCAP file.
pub struct SceneRecorder {
    path: PathBuf,
    writer: mcap::Writer<File>,
    scene: u16,
    tf: u16,
    seq: u32,
    /// Scene messages written.
    pub frames: u64,
}

fn pose(p: Vector, q: Rotation) -> Value {
    json!({
        "position": {"x": p.x, "y": p.y, "z": p.z},
        "orientation": {"x": q.x, "y": q.y, "z": q.z, "w": q.w},
    })
}

fn color(r: f32, g: f32, b: f32, a: f32) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

fn stamp(t: f64) -> Value {
    let sec = t.floor().max(0.0);
    json!({"sec": sec as u64, "nsec": ((t - sec) * 1e9) as u64})
}

fn entity(id: &str, t: f64) -> Value {
    json!({
        "timestamp": stamp(t), "frame_id": "world", "id": id,
        "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": false, "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
        "triangles": [], "texts": [], "models": [],
    })
}

impl SceneRecorder {
    /// Creates `path`.
    pub fn create(path: &Path) -> Result<SceneRecorder, RecordError> {
        let err = |e: String| RecordError {
            path: path.to_owned(),
            detail: e,
        };
        let file = File::create(path).map_err(|e| err(e.to_string()))?;
        let mut writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_threads(1)
            .profile("")
            .library("pour")
            .create(file)
            .map_err(|e| err(e.to_string()))?;
        let s = writer
            .add_schema(
                "foxglove.SceneUpdate",
                "jsonschema",
                SCENE_SCHEMA.as_bytes(),
            )
            .map_err(|e| err(e.to_string()))?;
        let scene = writer
            .add_channel(s, "/pour/scene", "json", &BTreeMap::new())
            .map_err(|e| err(e.to_string()))?;
        let s = writer
            .add_schema(
                "foxglove.FrameTransform",
                "jsonschema",
                TF_SCHEMA.as_bytes(),
            )
            .map_err(|e| err(e.to_string()))?;
        let tf = writer
            .add_channel(s, "/tf", "json", &BTreeMap::new())
            .map_err(|e| err(e.to_string()))?;
        Ok(SceneRecorder {
            path: path.to_owned(),
            writer,
            scene,
            tf,
            seq: 0,
            frames: 0,
        })
    }

    fn write(&mut self, channel: u16, t: f64, v: &Value) -> Result<(), RecordError> {
        let ns = (t * 1e9) as u64;
        self.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: channel,
                    sequence: self.seq,
                    log_time: ns,
                    publish_time: ns,
                },
                v.to_string().as_bytes(),
            )
            .map_err(|e| RecordError {
                path: self.path.clone(),
                detail: e.to_string(),
            })?;
        self.seq = self.seq.wrapping_add(1);
        Ok(())
    }

    /// Records the environment's scene at simulated time `t` (s).
    pub fn record(&mut self, env: &PourEnv, t: f64) -> Result<(), RecordError> {
        let Some(scene) = env.scene() else {
            return Ok(());
        };
        let c = &scene.config;
        let ident = Rotation::IDENTITY;
        // The box: base plate and four walls.
        let mut boxes = entity("box", t);
        let b = scene.box_base;
        let (s, w, h) = (c.box_side, c.box_wall, c.box_height);
        let brown = color(0.55, 0.4, 0.25, 1.0);
        let mut cubes = vec![json!({
            "pose": pose(b + Vector::new(0.0, 0.0, -w / 2.0), ident),
            "size": {"x": s + 2.0 * w, "y": s + 2.0 * w, "z": w}, "color": brown,
        })];
        for (dx, dy, sx, sy) in [
            ((s + w) / 2.0, 0.0, w, s + 2.0 * w),
            (-(s + w) / 2.0, 0.0, w, s + 2.0 * w),
            (0.0, (s + w) / 2.0, s, w),
            (0.0, -(s + w) / 2.0, s, w),
        ] {
            cubes.push(json!({
                "pose": pose(b + Vector::new(dx, dy, h / 2.0), ident),
                "size": {"x": sx, "y": sy, "z": h}, "color": brown,
            }));
        }
        boxes["cubes"] = Value::Array(cubes);
        // The cup: a truncated cone along its local z.
        let cup_pose = *scene.world.bodies[scene.cup].position();
        let mut cup = entity("cup", t);
        cup["cylinders"] = json!([{
            "pose": pose(cup_pose.translation, cup_pose.rotation),
            "size": {"x": c.cup_top_diameter, "y": c.cup_top_diameter, "z": c.cup_height},
            "bottom_scale": c.cup_bottom_diameter / c.cup_top_diameter, "top_scale": 1.0,
            "color": color(0.2, 0.4, 0.85, 0.45),
        }]);
        // The objects.
        let mut objects = entity("objects", t);
        let (mut oc, mut os, mut ocyl) = (Vec::new(), Vec::new(), Vec::new());
        let ice = color(0.65, 0.85, 0.95, 0.9);
        for handle in &scene.objects {
            let body = &scene.world.bodies[*handle];
            let Some(collider) = body.colliders().first().map(|h| &scene.world.colliders[*h])
            else {
                continue;
            };
            let p = body.position();
            let shape = collider.shape();
            if let Some(cube) = shape.as_cuboid() {
                let e = cube.half_extents * 2.0;
                oc.push(json!({"pose": pose(p.translation, p.rotation), "size": {"x": e.x, "y": e.y, "z": e.z}, "color": ice}));
            } else if let Some(ball) = shape.as_ball() {
                let d = ball.radius * 2.0;
                os.push(json!({"pose": pose(p.translation, p.rotation), "size": {"x": d, "y": d, "z": d}, "color": ice}));
            } else if let Some(cyl) = shape.as_cylinder() {
                // rapier's cylinders run along y, Foxglove's along z.
                let q = p.rotation * Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2);
                let d = cyl.radius * 2.0;
                ocyl.push(json!({"pose": pose(p.translation, q), "size": {"x": d, "y": d, "z": cyl.half_height * 2.0},
                    "bottom_scale": 1.0, "top_scale": 1.0, "color": ice}));
            }
        }
        objects["cubes"] = Value::Array(oc);
        objects["spheres"] = Value::Array(os);
        objects["cylinders"] = Value::Array(ocyl);
        // The arm: a line strip through its joints.
        let mut arm = entity("arm", t);
        let points: Vec<Value> = env
            .arm()
            .joint_positions(&env.joints())
            .iter()
            .map(|p| json!({"x": p[0], "y": p[1], "z": p[2]}))
            .collect();
        arm["lines"] = json!([{
            "type": 0, "pose": pose(Vector::ZERO, ident), "thickness": 0.03,
            "scale_invariant": false, "points": points, "color": color(0.9, 0.55, 0.1, 1.0),
            "colors": [], "indices": [],
        }]);
        let update = json!({"deletions": [], "entities": [boxes, cup, objects, arm]});
        self.write(self.scene, t, &update)?;
        let tf = json!({
            "timestamp": stamp(t), "parent_frame_id": "world", "child_frame_id": "cup",
            "translation": {"x": cup_pose.translation.x, "y": cup_pose.translation.y, "z": cup_pose.translation.z},
            "rotation": {"x": cup_pose.rotation.x, "y": cup_pose.rotation.y, "z": cup_pose.rotation.z, "w": cup_pose.rotation.w},
        });
        self.write(self.tf, t, &tf)?;
        self.frames += 1;
        Ok(())
    }

    /// Finishes the file.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        self.writer.finish().map_err(|e| RecordError {
            path: self.path.clone(),
            detail: e.to_string(),
        })?;
        Ok(self.path)
    }
}
