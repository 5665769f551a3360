use super::*;
use crate::rng::seeded_rng;

fn limits(kind: MotionKind) -> MotionLimits {
    MotionLimits {
        draw: RateDraw::Uniform,
        kind,
        max_speed_m_s: 0.023,
        max_rate_rad_s: 0.52,
        axes: RotationAxes::Tilt,
        min_s: 2.0,
        max_s: 5.0,
        max_tilt_rad: 0.5,
        shortest_s: 0.2,
        region: ([0.01, -0.02], [0.12, 0.075]),
    }
}

#[test]
fn paper_draws_have_the_executed_speed_statistics_and_respect_the_limits() {
    let mut rng = seeded_rng(11);
    let draw = RateDraw::Paper { speed_m_s: (0.0075, 0.0027), rate_rad_s: (0.4, 0.2) };
    for axes in RotationAxes::ALL.iter().copied() {
        let l = MotionLimits { draw, axes, min_s: 5.0, max_s: 10.0, ..limits(MotionKind::Combined) };
        let (mut speeds, mut rates) = (Vec::new(), Vec::new());
        for k in 0..4000 {
            let yaw = k as f64 * 0.41;
            let m = Motion::draw(&mut rng, &l, Vector2::zeros(), Vector3::new(yaw.cos(), yaw.sin(), 0.0));
            assert!(m.v.norm() <= l.max_speed_m_s + 1e-15 && m.omega.norm() <= l.max_rate_rad_s + 1e-15, "{m:?}");
            assert!(m.v.norm() > 0.0 && m.omega.norm() > 0.0, "{m:?}");
            match axes {
                RotationAxes::Heading => assert_eq!((m.omega[0], m.omega[1]), (0.0, 0.0)),
                RotationAxes::Tilt => assert_eq!(m.omega[2], 0.0),
                RotationAxes::All => {}
            }
            speeds.push(m.v.norm());
            rates.push(m.omega.norm());
        }
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        // N(0.75, 0.27) cm/s truncated to (0, 2.3]: mean 0.752; N(0.4, 0.2) rad/s on (0, 0.52]: 0.321.
        assert!((mean(&speeds) - 0.00752).abs() < 0.0002, "{axes}: mean speed {}", mean(&speeds));
        assert!((mean(&rates) - 0.321).abs() < 0.01, "{axes}: mean rate {}", mean(&rates));
    }
}

#[test]
fn an_anchor_is_clamped_into_the_region_and_the_tilt_band() {
    let l = limits(MotionKind::Combined);
    let (c, h) = l.region;
    let (p, w) = Motion::anchor(&l, Vector2::new(1.0, -1.0), Vector3::new(0.6, 0.0, 0.8));
    assert_eq!(p, Vector2::new(c[0] + h[0], c[1] - h[1]));
    assert!((w.norm() - 1.0).abs() < 1e-12 && (w[2] - 0.5f64.sin()).abs() < 1e-12 && w[1] == 0.0, "{w:?}");
    let inside = (Vector2::new(c[0], c[1]), Vector3::new(0.0, 1.0, 0.1).normalize());
    assert_eq!(Motion::anchor(&l, inside.0, inside.1), inside);
}

#[test]
fn the_axis_turns_at_the_drawn_rate_and_stays_a_unit_vector() {
    let m = Motion { start_w: Vector3::x(), omega: Vector3::new(0.0, 0.4, 0.0), duration: 5.0, ..Default::default() };
    // A turn of 0.4 rad/s about y for 2 s takes x to (cos 0.8, 0, −sin 0.8).
    let w = m.axis(2.0);
    assert!((w - Vector3::new(0.8f64.cos(), 0.0, -(0.8f64.sin()))).norm() < 1e-14, "{w:?}");
    let m = Motion { omega: Vector3::new(0.3, -0.2, 0.1), ..m };
    assert!((m.axis(3.7).norm() - 1.0).abs() < 1e-14);
}

#[test]
fn drawn_motions_stay_in_the_region_within_the_limits_and_the_curriculum() {
    let mut rng = seeded_rng(7);
    for kind in MotionKind::ALL.iter().copied() {
        let l = limits(kind);
        let (c, h) = l.region;
        let mut m = Motion::draw(&mut rng, &l, Vector2::new(c[0], c[1]), Vector3::y());
        for _ in 0..400 {
            assert!(m.duration >= l.shortest_s && m.duration <= l.max_s, "{m:?}");
            assert!(m.v.amax() <= l.max_speed_m_s && m.omega.amax() <= l.max_rate_rad_s, "{m:?}");
            assert_eq!(m.v == Vector2::zeros(), kind == MotionKind::Rotation, "{kind}: {m:?}");
            assert_eq!(m.omega == Vector3::zeros(), kind == MotionKind::Translation, "{kind}: {m:?}");
            assert_eq!(m.omega[2], 0.0, "tilt motions do not turn about z: {m:?}");
            let end = m.position(m.duration);
            for k in 0..2 {
                assert!((end[k] - c[k]).abs() <= h[k] + 1e-12, "{kind}: left the region at {end:?}");
            }
            while !m.advance(0.2, &mut rng, &l, None) {}
        }
    }
}

#[test]
fn a_motion_from_a_horizontal_axis_keeps_it_within_the_tilt_band_at_every_check() {
    let mut rng = seeded_rng(8);
    let l = limits(MotionKind::Rotation);
    for k in 0..500 {
        let yaw = k as f64 * 0.37;
        let m = Motion::draw(&mut rng, &l, Vector2::zeros(), Vector3::new(yaw.cos(), yaw.sin(), 0.0));
        let checks = (m.duration / 0.05) as usize;
        for t in (0..=checks).map(|i| i as f64 * 0.05) {
            assert!(m.axis(t)[2].abs() <= l.max_tilt_rad.sin(), "tilted out of the band at {t} s: {m:?}");
        }
    }
}

#[test]
fn heading_motions_turn_the_axis_about_z_at_the_drawn_rate_and_keep_its_tilt() {
    let mut rng = seeded_rng(9);
    for axes in [RotationAxes::Heading, RotationAxes::All] {
        let l = MotionLimits { axes, ..limits(MotionKind::Rotation) };
        let mut turned = 0;
        for k in 0..200 {
            let yaw = k as f64 * 0.29;
            let start = Vector3::new(yaw.cos() * 0.95, yaw.sin() * 0.95, 0.1f64.sin()).normalize();
            let m = Motion::draw(&mut rng, &l, Vector2::zeros(), start);
            assert!(m.omega.amax() <= l.max_rate_rad_s, "{m:?}");
            assert!(m.omega[2] != 0.0, "{axes}: the heading rate is drawn: {m:?}");
            if axes == RotationAxes::Heading {
                assert_eq!((m.omega[0], m.omega[1]), (0.0, 0.0), "{m:?}");
                // A turn about z: the tilt (z component) is kept and the heading advances by ω_z·t.
                let t = m.duration;
                let w = m.axis(t);
                assert!((w[2] - start[2]).abs() < 1e-12, "{w:?} {start:?}");
                let heading = |v: &Vector3<f64>| v[1].atan2(v[0]);
                let turn = (heading(&w) - heading(&start) - m.omega[2] * t + std::f64::consts::PI)
                    .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                assert!(turn.abs() < 1e-9, "heading turned {turn} rad off ω_z·t");
                turned += 1;
            }
        }
        assert!(axes != RotationAxes::Heading || turned == 200);
    }
}
#[test]
fn a_user_path_passes_through_its_poses_at_their_times_at_constant_rates() {
    let text = "# a path; its comment\nt_s x_cm y_cm heading_deg tilt_deg\n0 0 0 0\n4, 4, -2, 90, 10 # a comment; 5 0 0 0\n; 10 -6 3 -120\n";
    let path = UserPath::parse(text, [0.12, 0.075], 0.5).unwrap();
    assert_eq!(path.poses().len(), 3);
    assert_eq!(path.duration_s(), 10.0);
    let deg = |d: f64| d.to_radians();
    for (k, (p, heading, tilt)) in
        [((0.04, -0.02), deg(90.0), deg(10.0)), ((-0.06, 0.03), deg(-120.0), 0.0)].into_iter().enumerate()
    {
        let m = path.segment(k);
        let end_p = m.position(m.duration);
        let end_w = m.axis(m.duration);
        let want = Vector3::new(heading.cos() * tilt.cos(), heading.sin() * tilt.cos(), tilt.sin());
        assert!((end_p - Vector2::new(p.0, p.1)).norm() < 1e-12, "segment {k} ends at {end_p:?}");
        assert!((end_w - want).norm() < 1e-12, "segment {k} ends with axis {end_w:?}, want {want:?}");
        // Constant rates: halfway in time is halfway along, and half the turn.
        let start = path.poses()[k];
        let mid = m.position(0.5 * m.duration);
        assert!((mid - 0.5 * (start.p + end_p)).norm() < 1e-12);
        let turned = |t: f64| start.w.dot(&m.axis(t)).clamp(-1.0, 1.0).acos();
        assert!((turned(0.5 * m.duration) - 0.5 * turned(m.duration)).abs() < 1e-12);
    }
    // Past the end: the last pose, held.
    let hold = path.segment(2);
    assert_eq!((hold.v, hold.omega), (Vector2::zeros(), Vector3::zeros()));
    assert!(hold.duration.is_infinite() && (hold.start_p - Vector2::new(-0.06, 0.03)).norm() < 1e-15);
}

#[test]
fn a_path_turning_its_axis_round_keeps_to_the_horizontal() {
    let path = UserPath::parse("0 0 0 0; 5 0 0 180", [0.1, 0.1], 0.5).unwrap();
    let m = path.segment(0);
    for t in [0.0, 1.0, 2.5, 4.0, 5.0] {
        assert!(m.axis(t)[2].abs() < 1e-12, "{:?}", m.axis(t));
    }
    assert!((m.axis(5.0) + Vector3::x()).norm() < 1e-12);
}

#[test]
fn bad_paths_are_refused_with_the_pose_named() {
    let half = [0.12, 0.075];
    for (text, needle) in [
        ("0 0 0 0", "at least 2"),
        ("1 0 0 0; 2 1 1 0", "first time must be 0"),
        ("0 0 0 0; 3 1 1 0; 3 2 2 0", "pose 3: times must rise"),
        ("0 0 0 0; 2 20 0 0", "pose 2: (20, 0) cm is outside"),
        ("0 0 0 0; 2 1 1 0 40", "pose 2: tilt"),
        ("0 0 0 0; 2 1 1", "4 or 5 finite numbers"),
        ("0 0 0 0; 2 1 NaN 0", "4 or 5 finite numbers"),
        ("0 0 0 0; 2 1 x 0", "pose 2: \"2 1 x 0\" is not numbers"),
        ("0 0 0 0 25; 4 0 0 180 25", "poses 1 to 2: the turn"),
    ] {
        let e = UserPath::parse(text, half, 0.5).unwrap_err();
        assert!(e.contains(needle), "{text:?}: {e}");
    }
}
