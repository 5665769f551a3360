//! The safe MuJoCo layer against closed forms, threads, bad input and blow-ups.

mod common;

use std::sync::Arc;

use ferrogym::mujoco::{Data, LoadOptions, MjError, Model, Warning};

fn model(xml: &str) -> Arc<Model> {
    Arc::new(Model::from_xml_string(xml, &LoadOptions::default()).expect("model compiles"))
}

#[test]
fn free_fall_matches_closed_form() {
    let m = model(common::FREE_FALL_XML);
    let mut d = Data::new(Arc::clone(&m));
    let dt = m.timestep();
    let g = 9.81;
    let n = 1000;
    for _ in 0..n {
        assert!(d.step().is_empty());
    }
    let z = d.qpos()[2];
    let vz = d.qvel()[2];
    // Semi-implicit Euler: v_k = -g·k·dt, z_k = z0 - g·dt²·k(k+1)/2, exactly.
    let k = n as f64;
    assert!((vz + g * k * dt).abs() < 1e-9, "vz {vz}");
    assert!((z - (10.0 - g * dt * dt * k * (k + 1.0) / 2.0)).abs() < 1e-9, "z {z}");
    // And within O(dt) of the continuous solution z0 - g t²/2 at t = 1 s.
    let t = k * dt;
    assert!((z - (10.0 - 0.5 * g * t * t)).abs() < g * t * dt, "z {z}");
    assert!((d.time() - t).abs() < 1e-12);
}

#[test]
fn mass_matrix_and_gravity_match_closed_form() {
    let m = model(common::CART_POINT_MASS_XML);
    let mut d = Data::new(Arc::clone(&m));
    let (mc, mp, l, r, g) = (1.0, 0.5, 0.8, 0.01, 9.81);
    let ip = 0.4 * mp * r * r; // the sphere's own inertia about its centre
    for theta in [0.0_f64, 0.3, -1.1, 2.0] {
        d.qpos_mut().copy_from_slice(&[0.2, theta]);
        d.qvel_mut().fill(0.0);
        let _ = d.forward();
        let mut mm = [0.0; 4];
        d.full_mass_matrix(&mut mm).unwrap();
        // Tip at (x + l sinθ, z = l cosθ) for a hinge about +y.
        assert!((mm[0] - (mc + mp)).abs() < 1e-9, "M11 {}", mm[0]);
        assert!((mm[1] - mp * l * theta.cos()).abs() < 1e-9, "M12 {} at {theta}", mm[1]);
        assert!((mm[1] - mm[2]).abs() < 1e-12, "symmetric");
        assert!((mm[3] - (mp * l * l + ip)).abs() < 1e-9, "M22 {}", mm[3]);
        // Bias forces at rest are the gravity forces: 0 on the slider, −m g l sinθ on the hinge
        // (qfrc_bias is what the actuators must supply to hold still).
        let bias = d.qfrc_bias();
        assert!(bias[0].abs() < 1e-9);
        assert!((bias[1] - (-mp * g * l * theta.sin())).abs() < 1e-9, "G2 {} at {theta}", bias[1]);
    }
}

#[test]
fn jacobians_match_finite_differences_of_kinematics() {
    let m = model(common::CART_POINT_MASS_XML);
    let site = m.site("tip_site").unwrap();
    let tip = m.body("tip").unwrap();
    let mut d = Data::new(Arc::clone(&m));
    let q0 = [0.1, 0.7];
    d.qpos_mut().copy_from_slice(&q0);
    let _ = d.forward();
    let (mut jp, mut jr) = (vec![0.0; 6], vec![0.0; 6]);
    d.jac_site(site, &mut jp, &mut jr).unwrap();
    let (mut bp, mut br) = (vec![0.0; 6], vec![0.0; 6]);
    d.jac_body(tip, &mut bp, &mut br).unwrap();
    assert_eq!(jp, bp, "site sits at the body origin");
    let p0 = d.site_pos(site);
    let h = 1e-6;
    for j in 0..2 {
        let mut q = q0;
        q[j] += h;
        d.qpos_mut().copy_from_slice(&q);
        let _ = d.forward();
        let p1 = d.site_pos(site);
        for i in 0..3 {
            let fd = (p1[i] - p0[i]) / h;
            assert!((fd - jp[i * 2 + j]).abs() < 1e-5, "d p{i}/d q{j}: fd {fd} vs {}", jp[i * 2 + j]);
        }
    }
    // Rotational Jacobian: the hinge turns the tip about y, the slider not at all.
    assert_eq!(&jr[..], &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
    // Wrong buffer sizes are errors, not UB.
    assert!(matches!(d.jac_site(site, &mut [0.0; 5], &mut jr), Err(MjError::Length { .. })));
    assert!(matches!(d.full_mass_matrix(&mut [0.0; 3]), Err(MjError::Length { .. })));
}

fn roll(d: &mut Data, steps: usize, seed: u64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut x = seed;
    for _ in 0..steps {
        // a tiny deterministic LCG as control noise
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let u = (x >> 11) as f64 / (1u64 << 53) as f64;
        d.ctrl_mut().copy_from_slice(&[20.0 * (2.0 * u - 1.0), 0.0]);
        let _ = d.step();
        out.extend_from_slice(d.qpos());
        out.extend_from_slice(d.qvel());
    }
    out
}

#[test]
fn two_threads_sharing_a_model_match_sequential_stepping() {
    let m = model(common::CART_POINT_MASS_XML);
    let sequential: Vec<Vec<f64>> = (0..2).map(|s| roll(&mut Data::new(Arc::clone(&m)), 2000, s)).collect();
    let threaded: Vec<Vec<f64>> = std::thread::scope(|scope| {
        let hs: Vec<_> = (0..2u64)
            .map(|s| {
                let m = Arc::clone(&m);
                scope.spawn(move || roll(&mut Data::new(m), 2000, s))
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(sequential, threaded, "bit-identical across threads");
    assert_ne!(sequential[0], sequential[1], "different control sequences differ");
}

#[test]
fn missing_file_is_a_clear_error() {
    let err = Model::from_xml("/nonexistent/robot.xml", &LoadOptions::default()).unwrap_err();
    assert!(matches!(err, MjError::FileNotFound { .. }));
    assert!(err.to_string().contains("/nonexistent/robot.xml"));
}

#[test]
fn malformed_xml_carries_mujocos_message() {
    let err = Model::from_xml_string("<mujoco><worldbody><body></mujoco>", &LoadOptions::default()).unwrap_err();
    let MjError::Load { message, .. } = &err else { panic!("expected a load error, got {err}") };
    assert!(message.contains("XML"), "MuJoCo's parser message: {message}");

    let err = Model::from_xml_string(
        r#"<mujoco><worldbody><geom type="sphere" size="-1"/></worldbody></mujoco>"#,
        &LoadOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(err, MjError::Load { .. }), "{err}");

    // A file with bad content too, through the file path.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.xml");
    std::fs::write(&path, "<mujoco><worldbody><joint type=\"nope\"/></worldbody></mujoco>").unwrap();
    let err = Model::from_xml(&path, &LoadOptions::default()).unwrap_err();
    assert!(err.to_string().contains("bad.xml"), "{err}");
}

#[test]
fn unknown_names_are_errors() {
    let m = model(common::CART_POINT_MASS_XML);
    assert!(matches!(m.body("nope"), Err(MjError::UnknownName { kind: "body", .. })));
    assert!(m.site("tip_site").is_ok());
    assert_eq!(m.joint("hinge").map(|j| m.joint_dofadr(j)).unwrap(), 1);
}

#[test]
fn huge_buffer_requests_are_capped() {
    // robosuite's scenes ask for nconmax = njmax = 5000: ~1.3 GB per mjData uncapped.
    let xml = common::box_pile_xml(2, r#"<size nconmax="5000" njmax="5000"/>"#);
    let m = Model::from_xml_string(&xml, &LoadOptions::default()).unwrap();
    let (con, jmax, stack) = m.requested_sizes();
    assert_eq!((con, jmax), (5000, 5000));
    assert!(stack as f64 * 8.0 > 1e9, "the uncapped stack would be > 1 GB: {stack}");
    let c = m.counts();
    assert_eq!((c.nconmax, c.njmax), (100, 500));
    let d = Data::new(Arc::new(m));
    assert!(d.reserved_bytes() < 60_000_000, "{} bytes", d.reserved_bytes());
}

#[test]
fn full_contact_buffer_is_reported() {
    let xml = common::box_pile_xml(20, "");
    let opts = LoadOptions { max_nconmax: 4, max_njmax: 500 };
    let m = Arc::new(Model::from_xml_string(&xml, &opts).unwrap());
    let mut d = Data::new(m);
    let mut seen = false;
    for _ in 0..200 {
        seen |= d.step().contains(Warning::ContactFull);
    }
    assert!(seen, "20 boxes on a floor overflow a 4-contact buffer");
    assert!(d.warning_total(Warning::ContactFull) > 0);
}

#[test]
fn blow_up_is_reported_not_hidden() {
    let m = model(common::CART_POINT_MASS_XML);
    let mut d = Data::new(m);
    d.qpos_mut()[1] = 0.5;
    d.qvel_mut()[0] = 1e12; // beyond mjMAXVAL: mj_checkVel resets the state
    let w = d.step();
    assert_eq!(w.instability(), Some(Warning::BadQvel));
    assert_eq!(d.qpos()[1], 0.0, "MuJoCo reset the state to qpos0");
    assert_eq!(d.warning_total(Warning::BadQvel), 1);
    // The next clean step reports nothing new.
    assert!(d.step().is_empty());
}

#[test]
fn heightfield_data_set_before_sharing_is_the_ground_a_ball_rests_on() {
    // A 2 m × 2 m heightfield with 0.5 m of elevation range; a 0.1 m ball dropped on it.
    let xml = r#"<mujoco><option timestep="0.002"/>
      <asset><hfield name="ground" nrow="16" ncol="16" size="1 1 0.5 0.1"/></asset>
      <worldbody><geom type="hfield" hfield="ground"/>
        <body pos="0 0 1.2"><freejoint/><geom type="sphere" size="0.1" mass="1"/></body>
      </worldbody></mujoco>"#;
    for level in [0.6f32, 0.2] {
        let mut m = Model::from_xml_string(xml, &LoadOptions::default()).unwrap();
        assert_eq!(m.nhfield(), 1);
        assert_eq!(m.hfield_shape(0), (16, 16));
        m.hfield_data_mut(0).fill(level);
        let mut d = Data::new(Arc::new(m));
        for _ in 0..2000 {
            let _ = d.step();
        }
        let z = d.qpos()[2];
        let surface = f64::from(level) * 0.5;
        assert!((z - (surface + 0.1)).abs() < 0.005, "level {level}: ball at {z}, surface at {surface}");
        assert!(d.qvel()[2].abs() < 1e-3, "at rest");
    }
}

/// Every qpos and qvel bit over `steps` steps.
fn state_bits(d: &mut Data, steps: usize) -> Vec<u64> {
    let mut out = Vec::new();
    for _ in 0..steps {
        assert!(d.step().instability().is_none());
        out.extend(d.qpos().iter().chain(d.qvel()).map(|v| v.to_bits()));
    }
    out
}

#[test]
fn a_restored_physics_state_continues_bit_for_bit_and_needs_the_warmstart() {
    let m = model(&common::box_pile_xml(20, ""));
    let mut a = Data::new(m.clone());
    for (i, x) in a.xfrc_applied_mut().iter_mut().enumerate() {
        *x = 0.01 * ((i % 7) as f64 - 3.0);
    }
    let _ = state_bits(&mut a, 100);
    let saved = a.save_state();
    let expected = state_bits(&mut a, 400);
    // A fresh data: the same 400 steps, bit for bit.
    let mut b = Data::new(m.clone());
    b.restore_state(&saved).unwrap();
    assert_eq!(b.save_state(), saved, "restoring writes back exactly what was saved");
    assert_eq!(state_bits(&mut b, 400), expected);
    // Without the warmstart the run drifts: the test above could fail.
    let mut cold = saved.clone();
    cold.arrays[3].fill(0.0);
    let mut c = Data::new(m.clone());
    c.restore_state(&cold).unwrap();
    assert_ne!(state_bits(&mut c, 400), expected, "the warmstart is part of the state");
    // Wrong sizes and NaN are refused, the data unchanged.
    let mut short = saved.clone();
    short.arrays[0].pop();
    assert!(matches!(c.restore_state(&short), Err(MjError::Invalid(_))));
    let mut nan = saved.clone();
    nan.arrays[1][0] = f64::NAN;
    let before = c.save_state();
    assert!(c.restore_state(&nan).is_err());
    assert_eq!(c.save_state(), before);
    // Written without a forward pass (what bench's replay does), into a data that is elsewhere:
    // the next steps are still the same, since mj_step recomputes everything from the state.
    let mut d = Data::new(m.clone());
    let _ = state_bits(&mut d, 37);
    d.write_state_for_step(&saved).unwrap();
    assert_eq!(state_bits(&mut d, 400), expected);
    assert!(matches!(d.write_state_for_step(&short), Err(MjError::Invalid(_))));
}

#[test]
fn a_step_with_a_controller_inside_is_mj_step_with_those_forces_for_rk4_and_euler() {
    // A controller that sets forces inside the step must give exactly what setting them before
    // mj_step gives (here the forces do not depend on the state, so both are defined): the RK4
    // path splits mj_forward at the acceleration stage, and must drop nothing mj_step computes.
    for integrator in ["RK4", "Euler"] {
        let size = format!(r#"<option integrator="{integrator}"/>"#);
        let m = model(&common::box_pile_xml(10, &size));
        let (mut inside, mut before) = (Data::new(m.clone()), Data::new(m.clone()));
        let force = |k: usize| 0.02 * ((k % 5) as f64 - 2.0);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for k in 0..300 {
            let w = inside.step_with_control(|d| d.qfrc_applied_mut()[0] = force(k));
            assert!(w.instability().is_none());
            before.qfrc_applied_mut()[0] = force(k);
            assert!(before.step().instability().is_none());
            a.extend(inside.qpos().iter().chain(inside.qvel()).map(|v| v.to_bits()));
            b.extend(before.qpos().iter().chain(before.qvel()).map(|v| v.to_bits()));
        }
        assert!(inside.ncon() > 0, "{integrator}: the boxes touch, so the constraint solver runs");
        assert_eq!(a, b, "{integrator}");
        assert_eq!(inside.save_state(), before.save_state(), "{integrator}: the warm start too");
    }
}
