//! Invariants of the pouring environment:
//! - same seed → identical episode (observations, rewards, counts);
//! - an upright cup held still for 5 s keeps every object inside, for every training size (none
//!   tunnels through the wall or bottom, none jitters out);
//! - at every step, objects in the box + in the cup + outliers = the pile's amount;
//! - rotating past 100° terminates; the 80-step limit truncates with the −200 penalty;
//! - wherever an agent drives it, the cup never cuts into the box, its walls or the floor
//!   (rapier would move the kinematic cup through them).
use pour_actor::baseline;
use pour_actor::env::settings::{Setting, Shape, TRAINING_SIDES};
use pour_actor::env::{Action, PourEnv};
use pour_common::ObsMode;
use pour_common::config::EnvConfig;

fn run(env: &mut PourEnv, seed: u64, actions: &[[f32; 2]]) -> Vec<(Vec<f32>, f32, u32, u32)> {
    let mut out = vec![(env.reset(seed).unwrap(), 0.0, 0, 0)];
    for a in actions {
        let s = env.step(Action::continuous(a)).unwrap();
        out.push((
            s.observation,
            s.reward,
            s.info.counts.in_box,
            s.info.counts.outliers,
        ));
        if s.terminated || s.truncated {
            break;
        }
    }
    out
}

#[test]
fn exploring_starts_put_the_cup_upright_anywhere_reachable_with_the_same_pile() {
    use rand::SeedableRng;
    let mut env = PourEnv::new(EnvConfig::default()).unwrap();
    let nominal = env.reset(5).unwrap();
    let nominal_cup = env.cup();
    let mut rng = rand::rngs::StdRng::seed_from_u64(1);
    let mut far = 0;
    for _ in 0..6 {
        let start = env.random_start(&mut rng);
        assert!(env.reachable(start[0], start[1]), "{start:?}");
        let obs = env.reset_at(5, start, Some(-2.0)).unwrap();
        let cup = env.cup();
        assert!((cup[0] - start[0]).abs() < 1e-4 && (cup[1] - start[1]).abs() < 1e-4);
        // Upright (θ = 0), same κ (same pile), other Δy, Δz.
        assert!(obs[0].abs() < 1e-4, "θ {}", obs[0]);
        assert_eq!(obs[1], nominal[1], "a non-visual cup keeps ω₀");
        assert_eq!(obs.last(), nominal.last(), "same pile");
        let counts = env.scene().unwrap().count();
        assert_eq!(counts.in_cup, counts.total(), "the pile settles in the cup");
        let d = ((cup[0] - nominal_cup[0]).powi(2) + (cup[1] - nominal_cup[1]).powi(2)).sqrt();
        far += usize::from(d > 0.05);
    }
    assert!(far >= 3, "starts spread over the plane");
    // A start outside the plane is clipped into it.
    env.reset_at(5, [5.0, 5.0], None).unwrap();
    let [y, z] = env.cup();
    assert!(env.reachable(y, z));
}

#[test]
fn a_visual_exploring_start_turns_at_the_omega_it_is_given() {
    let config = EnvConfig {
        obs: ObsMode::Structural,
        ..EnvConfig::default()
    };
    let limit = config.speed_limit;
    let mut env = PourEnv::new(config).unwrap();
    let nominal = env.reset(5).unwrap();
    let start = env.cup();
    let obs = env.reset_at(5, start, Some(-2.0)).unwrap();
    assert_eq!(obs[1], -2.0, "ω is the given one");
    assert_ne!(nominal[1], obs[1]);
    // The first step turns the cup at that ω (no Δω): θ after one step is ω·step time.
    let s = env.step(Action::continuous(&[0.0, 0.0, 0.0])).unwrap();
    let turned = s.observation[0];
    env.reset(5).unwrap();
    let slow = env.step(Action::continuous(&[0.0, 0.0, 0.0])).unwrap();
    assert!(
        turned.abs() > 4.0 * slow.observation[0].abs(),
        "θ {turned} at ω −2 against {} at ω₀",
        slow.observation[0]
    );
    // Beyond the speed limit it is clamped.
    let obs = env.reset_at(5, start, Some(-10.0)).unwrap();
    assert_eq!(obs[1], -limit);
}

#[test]
fn same_seed_same_episode() {
    let config = EnvConfig {
        obs: ObsMode::Cam1Cam2,
        ..EnvConfig::default()
    };
    let actions: Vec<[f32; 2]> = (0..40)
        .map(|i| [0.03 * ((i % 5) as f32 - 2.0), -0.01])
        .collect();
    let a = run(&mut PourEnv::new(config.clone()).unwrap(), 11, &actions);
    let b = run(&mut PourEnv::new(config.clone()).unwrap(), 11, &actions);
    assert_eq!(a, b);
    let c = run(&mut PourEnv::new(config).unwrap(), 12, &actions);
    assert_ne!(a[0].0, c[0].0, "another seed, another start");
}

#[test]
fn upright_cup_held_still_keeps_every_object_inside() {
    for side in TRAINING_SIDES {
        let mut env = PourEnv::new(EnvConfig {
            omega_initial: 0.0,
            obs: ObsMode::Nonvisual,
            ..EnvConfig::default()
        })
        .unwrap();
        // 30 steps of 10 frames = 5 s; retry seeds until the draw gives this size.
        let seed = (0..100)
            .find(|s| {
                env.reset_with_amount(*s, 50).unwrap();
                env.step(Action::default()).unwrap().info.pile.unwrap().side == side
            })
            .unwrap();
        env.reset_with_amount(seed, 50).unwrap();
        for step in 0..30 {
            let s = env.step(Action::default()).unwrap();
            assert_eq!(
                s.info.counts.in_cup, 50,
                "side {side}: step {step}: {:?}",
                s.info.counts
            );
            assert!(s.info.theta.abs() < 1e-6, "rotated to {}", s.info.theta);
        }
        let scene = env.scene().unwrap();
        let fastest = scene
            .objects
            .iter()
            .map(|h| scene.world.bodies[*h].linvel().length())
            .fold(0.0, f32::max);
        assert!(
            fastest < 0.05,
            "side {side}: objects still jitter at {fastest} m/s"
        );
    }
}

/// No object leaves the cup other than over its rim, judged by the containment yardstick
/// (`pour_actor::containment`), when the arm shakes it sideways (±10 cm per step, upright) or
/// drives it at random, and every object stays inside the wall and bottom to within 1 cm.
/// 50-seed runs of every policy are in `docs/results.md`; these few seeds are the suite's.
#[test]
fn shaking_or_driving_the_cup_never_pushes_an_object_through_it() {
    use pour_actor::containment::{self, Policy};
    let base = EnvConfig {
        obs: ObsMode::Nonvisual,
        ..EnvConfig::default()
    };
    for policy in [Policy::Shake, Policy::Random] {
        let r = containment::run(policy, 3, &base, Some(40), |_| {}).unwrap();
        assert_eq!(r.escaped, 0, "{r:?}");
        assert!(r.max_penetration_mm < 10.0, "{r:?}");
    }
}

/// A move is limited in joint acceleration: the cup starts and stops smoothly and arrives at
/// rest, so a long move lasts longer than a step, and the cup never jumps at full speed.
#[test]
fn the_cup_moves_with_limited_acceleration_and_arrives() {
    let dt = 1.0 / 60.0;
    for (acceleration, longer) in [(10.0, true), (f32::INFINITY, false)] {
        let mut env = PourEnv::new(EnvConfig {
            omega_initial: 0.0,
            obs: ObsMode::Nonvisual,
            square_offset: [0.0, 0.0],
            joint_acceleration: acceleration,
            ..EnvConfig::default()
        })
        .unwrap();
        env.reset_with_amount(0, 10).unwrap();
        let before = env.cup();
        let s = env.step(Action::continuous(&[0.05, 0.0])).unwrap();
        let after = env.cup();
        assert!(
            (after[0] - before[0] - 0.05).abs() < 1e-4,
            "{before:?} → {after:?}"
        );
        assert_eq!(s.info.frames > 10, longer, "{acceleration}: {:?}", s.info);
        // The cup's speed changes by at most a·dt·(lever) per frame: sample the joints frame
        // by frame through a fresh move.
        if acceleration.is_finite() {
            let q0 = env.joints();
            let s = env.step(Action::continuous(&[-0.05, 0.0])).unwrap();
            let frames = s.info.frames as f64;
            let lead = (0..6).fold(0.0_f64, |m, i| m.max((env.joints()[i] - q0[i]).abs()));
            // Rest to rest under a: at least 2·√(d/a).
            assert!(
                frames * dt >= 2.0 * (lead / acceleration as f64).sqrt() - dt,
                "{frames}"
            );
        }
    }
}

#[test]
fn objects_are_conserved_at_every_step() {
    for (setting, shapes) in [
        (Setting::Training, vec![Shape::Cuboid]),
        (Setting::Testing, Shape::ALL.to_vec()),
    ] {
        let mut env = PourEnv::new(EnvConfig {
            setting,
            shapes,
            ..EnvConfig::default()
        })
        .unwrap();
        for seed in 0..2 {
            env.reset(seed).unwrap();
            loop {
                let s = env.step(Action::continuous(&[0.05, -0.05])).unwrap();
                let pile = s.info.pile.unwrap();
                assert_eq!(s.info.counts.total(), pile.amount, "{setting} seed {seed}");
                if s.terminated || s.truncated {
                    break;
                }
            }
        }
    }
}

/// Regression: the matrix → quaternion conversion flips the quaternion's sign at θ = −90°, which
/// rapier read as a full turn of the kinematic cup in one frame and flung every object out at
/// 40–60 m/s (most then fell through the floor).
#[test]
fn cup_turning_past_90_degrees_does_not_fling_objects() {
    let mut env = PourEnv::new(EnvConfig {
        settle_max_s: 0.0,
        ..EnvConfig::default()
    })
    .unwrap();
    env.reset(2).unwrap();
    let mut passed_90 = false;
    loop {
        let s = env.step(Action::default()).unwrap();
        passed_90 |= s.info.theta < -std::f32::consts::FRAC_PI_2;
        let scene = env.scene().unwrap();
        for h in &scene.objects {
            let b = &scene.world.bodies[*h];
            // Falling from the cup to the floor reaches about 3 m/s.
            assert!(
                b.linvel().length() < 5.0,
                "step {}: {:?}",
                s.info.steps,
                b.linvel()
            );
            assert!(b.translation().z > -0.01, "fell through the floor");
        }
        if s.terminated || s.truncated {
            break;
        }
    }
    assert!(passed_90);
}

#[test]
fn rotation_terminates_and_the_step_limit_truncates() {
    let mut env = PourEnv::new(EnvConfig::default()).unwrap();
    let r = baseline::stay(&mut env, 3).unwrap();
    assert!(!r.truncated && r.steps < 80);
    // A non-visual episode turns at the fixed ω₀ throughout.
    assert_eq!(r.end_omega, EnvConfig::default().omega_initial);
    // No rotation and no movement at all (a square that contains the start, so a zero action is
    // never clipped): the episode runs into the 80-step limit, which is a truncation.
    let mut env = PourEnv::new(EnvConfig {
        omega_initial: 0.0,
        square_offset: [0.0, 0.0],
        ..EnvConfig::default()
    })
    .unwrap();
    env.reset_with_amount(0, 30).unwrap();
    let mut last = None;
    for _ in 0..80 {
        let s = env.step(Action::default()).unwrap();
        let end = s.terminated || s.truncated;
        last = Some(s);
        if end {
            break;
        }
    }
    let s = last.unwrap();
    assert!(s.truncated && !s.terminated, "{:?}", s.info);
    assert_eq!(s.info.steps, 80);
    // Everything stayed in the cup: 0 outliers (< 5 %, so the bonus is paid), none in the box,
    // and the timeout: −20·0 + 10·0 + 100 − 200 = −100.
    assert_eq!(s.info.counts.in_cup, 30);
    assert!(
        (s.reward - (100.0 - 200.0)).abs() < 1e-3,
        "reward {}",
        s.reward
    );
    assert!(
        env.step(Action::default()).is_err(),
        "stepping a finished episode is refused"
    );
}

/// A cup turned fast past the done angle still holds most of its pile at that moment. The pile
/// keeps sliding out while the cup is held there, so it must be counted where it lands, not as
/// "in the cup" (which scored 0 outliers without pouring). Both upright episodes that time out
/// keep their pile in the cup (above), so "in the cup" stays meaningful.
#[test]
fn a_cup_turned_fast_past_the_done_angle_pours_its_pile_before_it_is_counted() {
    let mut env = PourEnv::new(EnvConfig {
        obs: ObsMode::Structural,
        ..EnvConfig::default()
    })
    .unwrap();
    for seed in 0..3 {
        env.reset_with_amount(seed, 40).unwrap();
        let mut steps = 0;
        let last = loop {
            // Stay put and speed the rotation up by the most a step allows (a move would take
            // the step's frames from the rotation).
            let s = env.step(Action::continuous(&[0.0, 0.0, -0.1])).unwrap();
            steps += 1;
            if s.terminated || s.truncated {
                break s;
            }
        };
        assert!(last.terminated && steps < 20, "seed {seed}: {steps} steps");
        // The result reports the speed the steps reached: ω₀ − 0.1 per step.
        let r = last.episode(seed, 0.0, Setting::Training);
        let expected = EnvConfig::default().omega_initial - 0.1 * steps as f32;
        assert!(
            (r.end_omega - expected).abs() < 1e-4,
            "{} against {expected}",
            r.end_omega
        );
        let c = last.info.counts;
        assert_eq!(c.in_box + c.in_cup + c.outliers, 40);
        assert!(
            c.in_cup <= 1,
            "seed {seed}: {} of 40 counted in the cup after a fast turn past 100°: {c:?}",
            c.in_cup
        );
    }
}

/// Steps the walks `walks` (per step: (Δy, Δz, Δω) from the step's index) and returns how
/// many steps ended with the cup overlapping the box, its walls or the floor, and how many
/// steps clipped a target (β > 0).
fn overlapping_steps(config: EnvConfig, walks: &[fn(u32) -> [f32; 3]]) -> (u32, u32) {
    let mut env = PourEnv::new(config).unwrap();
    let (mut overlaps, mut clipped) = (0, 0);
    for (seed, walk) in walks.iter().enumerate() {
        env.reset_with_amount(seed as u64, 30).unwrap();
        for i in 0.. {
            let s = env.step(Action::continuous(&walk(i))).unwrap();
            let scene = env.scene().unwrap();
            let pose = *scene.world.bodies[scene.cup].position();
            overlaps += u32::from(scene.cup_overlaps_fixed(pose));
            clipped += u32::from(s.info.beta > 0);
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    (overlaps, clipped)
}

/// Rapier moves the kinematic cup through fixed bodies, so the environment keeps it out of them
/// (`actor::env::reach`): an agent driving the cup down and toward the box — slowly, fast,
/// zig-zagging, turning at the fixed ω or as fast as the wrist allows — never ends a step with
/// the cup inside the box's walls or the floor. The same walks without the rule do, so the walks
/// reach the scene and the rule is what keeps the cup out.
#[test]
fn the_cup_never_cuts_into_the_box_or_the_floor() {
    let walks: [fn(u32) -> [f32; 3]; 4] = [
        |_| [0.05, -0.05, -0.1],
        |_| [0.02, -0.05, 0.0],
        |i| [if i % 4 < 2 { 0.05 } else { -0.03 }, -0.05, -0.05],
        |i| [if i < 6 { -0.05 } else { 0.05 }, -0.05, -0.02],
    ];
    for obs in [ObsMode::NonvisualKappa, ObsMode::Cam1] {
        let config = EnvConfig {
            obs,
            ..EnvConfig::default()
        };
        let (overlaps, clipped) = overlapping_steps(config.clone(), &walks);
        assert_eq!(
            overlaps, 0,
            "{obs:?}: the cup ended {overlaps} steps inside the scene"
        );
        assert!(
            clipped > 0,
            "{obs:?}: the walks never reached the square's edge"
        );
        let (overlaps, _) = overlapping_steps(
            EnvConfig {
                cup_clearance: false,
                ..config
            },
            &walks,
        );
        assert!(
            overlaps > 0,
            "{obs:?}: without the clearance rule the walks should cut into the scene"
        );
    }
}

/// A target below the allowed floor is raised to it and counted in β, like one outside the
/// square; the upright start region above the floor is left alone.
#[test]
fn a_target_inside_the_scene_is_raised_and_counted_in_beta() {
    let mut env = PourEnv::new(EnvConfig::default()).unwrap();
    let [[y0, y1], [z0, z1]] = env.square();
    let y = y1;
    let floor = env.lowest_target(y);
    assert!(
        floor > z0 + 0.01 && floor < z1,
        "the square's bottom on the box's side should lie inside the scene (floor {floor:.3}, square z {z0:.3}..{z1:.3})"
    );
    assert!(env.reachable(y, floor + 0.001) && !env.reachable(y, floor - 0.001));
    assert!(
        env.reachable(y0, z0),
        "the corner away from the box is clear"
    );
    env.reset_with_amount(0, 30).unwrap();
    // Walk straight to (y, z0): the target below the floor gets raised.
    let mut last = None;
    for _ in 0..30 {
        let cup = env.cup();
        let s = env
            .step(Action::continuous(&[y - cup[0], z0 - cup[1]]))
            .unwrap();
        let done = s.terminated || s.truncated;
        last = Some(s);
        if done || env.cup()[1] < floor + 0.02 {
            break;
        }
    }
    let s = last.unwrap();
    assert!(s.info.beta >= 1, "{:?}", s.info);
    assert!(
        s.info.cup[1] >= floor - 0.005,
        "cup at z {:.3}, below the floor {floor:.3}",
        s.info.cup[1]
    );
}

/// What `actor bench` reports per step: a step of a still cup is one rapier step per frame; a
/// step that moves the cup fast splits its frames into more (one detection per
/// `detection_travel` of the wall), and a step's count covers its frames.
#[test]
fn a_moving_step_takes_more_rapier_steps_than_frames() {
    let mut env = PourEnv::new(EnvConfig::default()).unwrap();
    env.reset(3).unwrap();
    let still = env.step(Action::continuous(&[0.0, 0.0])).unwrap();
    assert_eq!(
        still.info.physics_steps, still.info.frames,
        "{:?}",
        still.info
    );
    let moved = env.step(Action::continuous(&[0.1, -0.1])).unwrap();
    assert!(
        moved.info.physics_steps > moved.info.frames,
        "a 14 cm move in one step: {:?}",
        moved.info
    );
}
