//! Contract: in every observation mode, what `PourEnv` writes is the mode's layout
//! (`ObsMode::fields`): the layout's length, and each field at its offset holding the value that
//! field stands for — θ and ω of the arm, Δy, Δz, s to the box's top centre, Cam1's pooled depths
//! and Cam2's sections of the scene, the pile's scaled κ — before the first reset, after a reset
//! and after every step of a pour. The value names follow the same fields.
use pour_actor::env::sensors::{cam1, cam2};
use pour_actor::env::{Action, Pile, PourEnv};
use pour_common::config::EnvConfig;
use pour_common::{ObsField, ObsMode};

/// Checks `obs` field by field against what `env` holds, with ω and the pile given (the env
/// reports them per step).
fn check(env: &PourEnv, obs: &[f32], omega: f32, pile: Option<Pile>, when: &str) {
    let c = env.config();
    let mode = c.obs;
    let names = env.observation_names();
    assert_eq!(obs.len(), mode.obs_dim(), "{mode} {when}: length");
    assert_eq!(names.len(), obs.len(), "{mode} {when}: names");
    let pose = env.arm().plane_pose(&env.joints());
    let target = env.target();
    let dy = pose.y as f32 - target[1];
    let dz = pose.z as f32 - target[2];
    let mut offset = 0;
    for &field in mode.fields() {
        let want: Vec<f32> = match field {
            ObsField::Theta => vec![pose.theta as f32],
            ObsField::Omega => vec![omega],
            ObsField::Dy => vec![dy],
            ObsField::Dz => vec![dz],
            ObsField::Distance => vec![(dy * dy + dz * dz).sqrt()],
            ObsField::Cam1 => env.scene().map_or(vec![1.0; field.dim()], |s| {
                cam1::pooled_depth(s, &cam1::Cam1Config::default())
            }),
            ObsField::Cam2 => env.scene().map_or(vec![0.0; field.dim()], |s| {
                cam2::sections(s, &cam2::Cam2Config::default()).to_vec()
            }),
            ObsField::Kappa => vec![pile.map_or(0.0, |p| p.kappa()) * c.kappa_scale],
            ObsField::Request => {
                vec![env.request().map_or(0.0, |r| r as f32) / c.amount.count_scale]
            }
            ObsField::Load => vec![
                env.scene()
                    .filter(|_| env.request().is_some())
                    .map_or(0.0, |s| s.count().in_box as f32)
                    / c.amount.count_scale,
            ],
            ObsField::CupLoad => vec![
                env.scene()
                    .filter(|_| env.request().is_some())
                    .map_or(0.0, |s| s.count().in_cup as f32)
                    / c.amount.count_scale,
            ],
        };
        assert_eq!(
            want.len(),
            field.dim(),
            "{mode} {field:?}: the layout's size"
        );
        let got = &obs[offset..offset + field.dim()];
        assert_eq!(
            got,
            want.as_slice(),
            "{mode} {when}: field {field:?} at {offset}"
        );
        assert_eq!(
            names[offset..offset + field.dim()],
            field.value_names(),
            "{mode}: names of {field:?}"
        );
        offset += field.dim();
    }
    assert_eq!(
        offset,
        obs.len(),
        "{mode} {when}: values after the last field"
    );
}

#[test]
fn every_mode_writes_its_layout() {
    for &mode in ObsMode::ALL {
        // The pile leaves a cup turned past about 90° (its wall then slopes toward the rim by
        // more than ice's friction holds), mostly after the 100° end; turning on to 150° keeps
        // the pour within the episode, where the observations see it.
        let mut env = PourEnv::new(EnvConfig {
            obs: mode,
            done_angle: 150f32.to_radians(),
            ..EnvConfig::default()
        })
        .unwrap();
        check(&env, &env.observe(), 0.0, None, "before reset");

        let first = env.reset(4).unwrap();
        // Toward the box and down for the first steps, turning faster in the visual modes, then
        // still at the ω reached (a move takes the step's frames from the rotation; a steady
        // turn keeps the pour going over several steps, whose ends the cameras sample): the
        // cameras see objects and the pour.
        let action = Action::continuous(&[0.05, -0.05, -0.1]);
        let turn = Action::continuous(&[0.0, 0.0, 0.0]);
        let s = env.step(action).unwrap();
        let pile = s.info.pile;
        assert!(pile.is_some());
        // The reset's observation, checked with the state it was taken in: replayed.
        let mut replay = PourEnv::new(env.config().clone()).unwrap();
        assert_eq!(replay.reset(4).unwrap(), first);
        check(
            &replay,
            &first,
            replay.config().omega_initial,
            pile,
            "after reset",
        );
        check(&env, &s.observation, s.info.omega, pile, "step 1");

        let mut seen = [false; 2];
        for step in 2..=40 {
            let s = env.step(if step <= 3 { action } else { turn }).unwrap();
            check(
                &env,
                &s.observation,
                s.info.omega,
                pile,
                &format!("step {step}"),
            );
            // Whether the cameras' fields held something other than their empty readings.
            let l = mode.layout();
            if l.cam1 > 0 {
                let cam1 = &s.observation[l.cam1_offset()..l.cam1_offset() + l.cam1];
                seen[0] |= cam1.iter().any(|v| *v < 1.0);
            }
            if l.cam2 > 0 {
                let cam2 = &s.observation[l.cam2_offset()..l.cam2_offset() + l.cam2];
                seen[1] |= cam2.iter().any(|v| *v > 0.0);
            }
            if s.terminated || s.truncated {
                break;
            }
        }
        let l = mode.layout();
        assert_eq!(seen[0], l.cam1 > 0, "{mode}: Cam1 saw the objects");
        assert_eq!(seen[1], l.cam2 > 0, "{mode}: Cam2 saw the pour");
    }
}

#[test]
fn a_step_exposure_sees_the_stream_the_instant_image_misses() {
    use pour_actor::baseline::scripted;
    use pour_common::config::{Cam2Exposure, Setting};
    // The scripted ceiling's pour (the grid's best cell) of four testing episodes, observed by
    // Cam2 as the thesis does (the band when the step ends) and over the whole step.
    let run = |exposure: Cam2Exposure, seed: u64| {
        let mut config = EnvConfig {
            obs: ObsMode::Cam2,
            setting: Setting::Testing,
            ..EnvConfig::default()
        };
        config.cam2.exposure = exposure;
        let mut env = PourEnv::new(config).unwrap();
        let mut policy = scripted(Some([-0.067, 0.417]));
        let mut obs = env.reset(seed).unwrap();
        let off = ObsMode::Cam2.layout().cam2_offset();
        let (mut readings, mut instants) = (Vec::new(), Vec::new());
        loop {
            let s = env.step(policy(&obs, env.cup())).unwrap();
            obs = s.observation;
            readings.push(obs[off..off + cam2::SECTIONS].to_vec());
            instants.push(cam2::sections(env.scene().unwrap(), &env.config().cam2).to_vec());
            if s.terminated || s.truncated {
                return (readings, instants, s.info.counts);
            }
        }
    };
    let seen = |r: &[Vec<f32>]| r.iter().filter(|s| s.iter().any(|v| *v > 0.0)).count();
    let (mut instant_seen, mut step_seen) = (0, 0);
    for seed in 1_000_000..1_000_004 {
        let (instant, _, counts_i) = run(Cam2Exposure::Instant, seed);
        let (step, now, counts_s) = run(Cam2Exposure::Step, seed);
        // Only what is observed changes: the same pour, step for step.
        assert_eq!(counts_i, counts_s);
        assert_eq!(instant.len(), step.len());
        for ((e, n), i) in step.iter().zip(&now).zip(&instant) {
            assert_eq!(n, i, "the instant image is the thesis's reading");
            // The exposure holds the step's last physics step, so it is never below it.
            assert!(e.iter().zip(n).all(|(e, n)| e >= n), "{e:?} < {n:?}");
        }
        instant_seen += seen(&instant);
        step_seen += seen(&step);
    }
    assert!(
        step_seen > instant_seen && instant_seen > 0,
        "steps with the stream seen: instant {instant_seen}, exposure {step_seen}"
    );
    eprintln!("steps with the stream seen: instant {instant_seen}, exposure {step_seen}");
}
