//! An episode recorded as Foxglove scenes: the MCAP file holds `foxglove.SceneUpdate` messages
//! (JSON Schema) with the box, the cup, every object of the pile and the arm, one per step,
//! and `foxglove.FrameTransform` messages for the cup.
use pour_actor::env::{Action, PourEnv};
use pour_actor::foxglove::SceneRecorder;
use pour_common::config::EnvConfig;

#[test]
fn an_episode_is_recorded_as_scene_updates() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.mcap");
    let mut env = PourEnv::new(EnvConfig::default()).unwrap();
    let mut rec = SceneRecorder::create(&path).unwrap();
    env.reset(3).unwrap();
    rec.record(&env, 0.0).unwrap();
    let objects = env.scene().unwrap().objects.len();
    let mut steps = 0;
    loop {
        let s = env.step(Action::default()).unwrap();
        steps += 1;
        rec.record(&env, steps as f64 / 6.0).unwrap();
        if s.terminated || s.truncated {
            break;
        }
    }
    assert_eq!(rec.frames, steps + 1);
    rec.finish().unwrap();

    let bytes = std::fs::read(&path).unwrap();
    let mut scenes = 0;
    let mut tfs = 0;
    let mut last_time = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "/pour/scene" => {
                assert_eq!(schema.name, "foxglove.SceneUpdate");
                let ids: Vec<&str> = v["entities"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|e| e["id"].as_str().unwrap())
                    .collect();
                assert_eq!(ids, ["box", "cup", "objects", "arm"]);
                let o = &v["entities"][2];
                let drawn = o["cubes"].as_array().unwrap().len()
                    + o["spheres"].as_array().unwrap().len()
                    + o["cylinders"].as_array().unwrap().len();
                assert_eq!(drawn, objects, "every object is drawn");
                assert_eq!(v["entities"][1]["cylinders"][0]["top_scale"], 1.0);
                assert_eq!(
                    v["entities"][3]["lines"][0]["points"]
                        .as_array()
                        .unwrap()
                        .len(),
                    8
                );
                assert!(m.log_time >= last_time, "time never runs back");
                last_time = m.log_time;
                scenes += 1;
            }
            "/tf" => {
                assert_eq!(schema.name, "foxglove.FrameTransform");
                assert_eq!(v["child_frame_id"], "cup");
                tfs += 1;
            }
            t => panic!("unexpected topic {t}"),
        }
    }
    assert_eq!((scenes, tfs), (steps + 1, steps + 1));
}
