//! capsule-track v1 against its specification (issue 33, part 1): gentle floors, rolling as
//! cheap as sliding, a magnet NdFeB can be, motions drawn as the paper's executed ones and
//! started from the capsule's pose, and v0 left as it was.

mod common;

use ferrogym::envs::capsule_track::stomach::{FloorDesign, Stomach, StomachId, StomachName, TissueFriction};
use ferrogym::envs::capsule_track::{config_for, CapsuleTrackConfig, CapsuleTrackEnv, MotionKind};
use ferrogym::envs::{parse_config, registry, Env, EnvContext};
use ferrogym::rng::seeded_rng;

fn env(config: CapsuleTrackConfig) -> CapsuleTrackEnv {
    CapsuleTrackEnv::new(&EnvContext::new(common::models_dir()), config).unwrap()
}

fn stomachs() -> impl Iterator<Item = StomachId> {
    (0..5).map(StomachId::Train).chain((0..12).map(StomachId::Test))
}

#[test]
fn v1_floors_are_gentle_where_v0_floors_are_steep() {
    let v1 = FloorDesign { version: 1, tissue: TissueFriction::Wet, glass_friction: 0.02, fold_scale: 1.0 };
    let (mut worst_v1, mut least_v0) = ([0.0f64; 3], f64::INFINITY);
    for id in stomachs() {
        let (old, new) = (Stomach::generate(id, TissueFriction::Wet), Stomach::generate_as(id, v1));
        let (a, b) = (old.slopes(), new.slopes());
        println!(
            "{:8} v0 slope median {:.3} p90 {:.3} max {:.3} | v1 median {:.3} p90 {:.3} max {:.3}",
            id.name(),
            a.median,
            a.p90,
            a.max,
            b.median,
            b.p90,
            b.max
        );
        worst_v1 = [worst_v1[0].max(b.median), worst_v1[1].max(b.p90), worst_v1[2].max(b.max)];
        least_v0 = least_v0.min(a.median);
        // The same draws: v1's floor keeps v0's friction and contact, only the relief changes.
        assert_eq!((new.params.friction, new.params.linear_damping), (old.params.friction, old.params.linear_damping));
        assert!(new.params.depth_m >= 0.003 && new.params.depth_m <= 0.008, "{:?}", new.params);
        assert!((3..=6).contains(&new.params.folds.len()));
    }
    println!(
        "v1 worst median {:.3} p90 {:.3} max {:.3}; v0 least median {least_v0:.3}",
        worst_v1[0], worst_v1[1], worst_v1[2]
    );
    assert!(worst_v1[0] <= 0.12 && worst_v1[1] <= 0.25 && worst_v1[2] <= 0.5, "v1 slopes {worst_v1:?}");
    assert!(least_v0 >= 0.25, "v0's floors were measured steep (median 0.31–0.44): {least_v0}");
    let glass = Stomach::generate_as(StomachId::GlassBox(0), v1);
    assert_eq!((glass.params.friction, glass.slopes().max), (0.02, 0.0));
}

#[test]
fn fold_scale_scales_the_folds_and_leaves_the_bowl() {
    // The relief is the bowl plus the folds (plus the wall outside the workspace): at every grid
    // node, the floor at scale s is the bowl-only floor plus s times the folds of scale 1.
    let design = |fold_scale| FloorDesign { version: 1, tissue: TissueFriction::Wet, glass_friction: 0.02, fold_scale };
    for id in [StomachId::Train(0), StomachId::Test(3)] {
        let [bowl, half, full] = [0.0, 0.5, 1.0].map(|s| Stomach::generate_as(id, design(s)));
        let mut folds_seen = 0.0f64;
        for ((b, h), f) in bowl.heights.iter().zip(&half.heights).zip(&full.heights) {
            assert!((h - (b + 0.5 * (f - b))).abs() < 1e-12, "{} {b} {h} {f}", id.name());
            folds_seen = folds_seen.max(f - b);
        }
        // v1's folds are 0.3–1.0 mm high; the same draws otherwise.
        assert!(folds_seen > 0.0003, "{}: folds {folds_seen}", id.name());
        assert_eq!(bowl.params.friction, full.params.friction);
        assert!(bowl.slopes().p90 < full.slopes().p90);
    }
    // The env takes it from its config, and refuses a negative one.
    let config = config_for(1, &serde_json::json!({ "stomach": "train-0", "fold_scale": 0.25 })).unwrap();
    assert_eq!(config.fold_scale, 0.25);
    assert!(config_for(1, &serde_json::json!({ "fold_scale": -1.0 })).is_err());
}

#[test]
fn v1_is_registered_with_its_defaults_and_its_own_id() {
    let entry = registry().iter().find(|e| e.id == "capsule-track-v1").expect("registered");
    let schema = (entry.config_schema)();
    let default = |name: &str| schema.iter().find(|f| f.name == name).unwrap().default.clone();
    assert_eq!(default("version"), 1);
    assert_eq!(default("magnet_moment_am2"), 0.3);
    assert_eq!((default("motion_min_s"), default("motion_max_s")), (5.0.into(), 10.0.into()));
    assert_eq!(default("max_current_a"), 5.0, "the paper's 5 A stays");
    assert_eq!((default("slew_rate_a_s"), default("control_hz")), (0.5.into(), 5.0.into()), "0.5 A/s and 5 Hz stay");
    let ctx = EnvContext::new(common::models_dir());
    let e = (entry.make)(&ctx, &serde_json::json!({"stomach": "glass-box"})).unwrap();
    assert_eq!(e.spec().id, "capsule-track-v1");
    let v0 = registry().iter().find(|e| e.id == "capsule-track").unwrap();
    let schema0 = (v0.config_schema)();
    assert_eq!(schema0.iter().find(|f| f.name == "version").unwrap().default, 0, "capsule-track stays v0");
    // A client's field replaces v1's default; a bad one is refused naming v1.
    let e = (entry.make)(&ctx, &serde_json::json!({"motion_max_s": 6.0, "motion_min_s": 6.0})).unwrap();
    assert_eq!(e.spec().id, "capsule-track-v1");
    let err = (entry.make)(&ctx, &serde_json::json!({"nope": 1})).err().unwrap().to_string();
    assert!(err.contains("capsule-track-v1") && err.contains("nope"), "{err}");
    // Each id runs its own version: the other is refused, naming the id that runs it.
    let err = (entry.make)(&ctx, &serde_json::json!({"version": 0})).err().unwrap().to_string();
    assert!(err.contains("capsule-track-v1 runs version 1; version 0 is capsule-track"), "{err}");
    let err = (v0.make)(&ctx, &serde_json::json!({"version": 1})).err().unwrap().to_string();
    assert!(err.contains("capsule-track runs version 0; version 1 is capsule-track-v1"), "{err}");
    // `config_for` gives what each id runs, for code that builds the env itself; the
    // struct's own defaults (parse_config alone) are v0's.
    let v1 = config_for(1, &serde_json::json!({"stomach": "glass-box"})).unwrap();
    assert_eq!((v1.version, v1.magnet_moment_am2, v1.glass_friction), (1, 0.3, 0.02));
    let bare: CapsuleTrackConfig = parse_config("capsule-track-v1", &serde_json::json!({})).unwrap();
    assert_eq!(bare.version, 0, "parse_config alone does not merge v1's defaults");
    assert_eq!(config_for(0, &serde_json::json!({})).unwrap().version, 0);
    assert!(config_for(0, &serde_json::json!({"version": 1})).is_err());
}

#[test]
fn v1_refuses_a_magnet_stronger_than_ndfeb_of_its_mass_can_be() {
    let ctx = EnvContext::new(common::models_dir());
    let entry = registry().iter().find(|e| e.id == "capsule-track-v1").unwrap();
    let err = (entry.make)(&ctx, &serde_json::json!({"magnet_moment_am2": 0.4})).err().unwrap().to_string();
    assert!(err.contains("magnet_moment_am2") && err.contains("2.12 g"), "{err}");
    assert!((entry.make)(&ctx, &serde_json::json!({"magnet_moment_am2": 0.4, "magnet_mass_g": 2.7})).is_ok());
    let err = (entry.make)(&ctx, &serde_json::json!({"magnet_mass_g": 3.5})).err().unwrap().to_string();
    assert!(err.contains("magnet_mass_g"), "{err}");
    // v0 keeps its 0.2 A·m² on 1.27 g (0.157 A·m²/g) unchecked.
    assert!(CapsuleTrackConfig::default().magnet_moment_am2 > 0.15 * CapsuleTrackConfig::default().magnet_mass_g);
}

#[test]
fn v1_motions_start_from_the_capsule_and_score_the_ended_motion_at_its_end() {
    for motion in MotionKind::ALL.iter().copied() {
        let mut e = env(CapsuleTrackConfig { stomach: StomachName::Train(1), motion, ..CapsuleTrackConfig::v1() });
        let spec = e.spec().clone();
        let (mut obs, mut info) = (vec![0.0; spec.observation.size()], vec![0.0; spec.info.len()]);
        let mut rng = seeded_rng(5);
        e.reset(&mut rng, &mut obs, &mut info).unwrap();
        let at = |name: &str| spec.info_index(name).unwrap();
        let (p, _) = e.pose();
        assert!((e.desired().0.xy() - p.xy()).norm() < 0.025, "the first motion starts near the capsule");
        let (mut ends, mut last_id) = (0, 0.0f32);
        let action = [0.3f32, -0.2, 0.1, 0.0, 0.2, -0.1, 0.0, 0.1, -0.3];
        for _ in 0..200 {
            e.step(&action, &mut rng, &mut obs, &mut info).unwrap();
            let id = info[at("motion_id")];
            let (p, w) = e.pose();
            if e.motion_elapsed_s() == 0.0 {
                // A motion ended this step: the info still names it and scores its end, and
                // the next one starts at the capsule's pose (inside the region).
                ends += 1;
                assert_eq!(id, last_id, "{motion}: the ended motion is scored");
                let (dp, dw) = e.desired();
                let (centre, half) = e.stomach().region;
                let inside = (0..2).all(|k| (p[k] - centre[k]).abs() < half[k]);
                if inside {
                    assert!((dp.xy() - p.xy()).norm() < 1e-12, "{motion}: starts at the capsule {dp:?} vs {p:?}");
                }
                if w[2].abs() < 0.45 {
                    assert!((dw - w).norm() < 1e-12, "{motion}: starts along the capsule's axis");
                }
            } else {
                assert!(id == last_id || id == last_id + 1.0, "{motion}: motion ids count up");
            }
            last_id = id;
        }
        assert!(ends >= 2, "{motion}: 40 s hold several 5–10 s motions, got {ends}");
    }
}
