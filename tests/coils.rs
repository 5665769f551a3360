//! The paper's 9-coil array (models/capsule/) against closed forms and the published magnitudes.

use ferrogym::envs::capsule_track::coils::{dipole_field, CoilArray, Currents, N_COILS};
use nalgebra::Vector3;

const WORKSPACE: Vector3<f64> = Vector3::new(0.0, 0.0, 0.155);

#[test]
fn the_transcribed_array_has_nine_dipoles_on_a_grid() {
    let a = CoilArray::paper();
    let xs: Vec<f64> = a.positions.iter().map(|p| p[0]).collect();
    let span = xs.iter().cloned().fold(f64::MIN, f64::max) - xs.iter().cloned().fold(f64::MAX, f64::min);
    assert!((0.2..0.3).contains(&span), "about 26 cm across: {span}");
    assert!(a.positions.iter().all(|p| p[2].abs() < 0.03), "near z = 0");
    // Diagonal blocks dominate: coil k's own dipole points along z with 37–47 A·m²/A.
    for k in 0..N_COILS {
        let mz = a.moment_matrix[(3 * k + 2, k)];
        assert!((35.0..50.0).contains(&mz.abs()), "coil {k}: {mz}");
    }
}

#[test]
fn one_coil_alone_is_a_point_dipole() {
    let a = CoilArray::paper();
    let p = Vector3::new(0.02, -0.03, 0.155);
    for k in 0..N_COILS {
        let mut i = Currents::zeros();
        i[k] = 2.5;
        let b = a.field(&p, &i);
        // The superposition of the 9 dipoles coil k drives, each by the textbook formula.
        let mut want = [0.0; 3];
        for j in 0..N_COILS {
            let m = Vector3::from_fn(|c, _| a.moment_matrix[(3 * j + c, k)] * 2.5);
            let r0 = a.positions[j];
            let f = dipole_field(&Vector3::new(p[0] - r0[0], p[1] - r0[1], p[2] - r0[2]), &m);
            for c in 0..3 {
                want[c] += f[c];
            }
        }
        for c in 0..3 {
            assert!((b[c] - want[c]).abs() < 1e-15);
        }
    }
}

#[test]
fn force_is_the_gradient_of_m_dot_b_and_torque_is_perpendicular_to_m() {
    let a = CoilArray::paper();
    let currents = Currents::from([1.0, -2.0, 0.5, 3.0, -1.5, 0.0, 2.0, -0.7, 4.0]);
    let m = Vector3::new(0.05, -0.12, 0.2);
    let p = Vector3::new(0.04, 0.03, 0.15);
    let (force, torque) = a.wrench(&p, &m, &currents);
    let h = 1e-6;
    for j in 0..3 {
        let (mut pp, mut pm) = (p, p);
        pp[j] += h;
        pm[j] -= h;
        let fd = (m.dot(&a.field(&pp, &currents)) - m.dot(&a.field(&pm, &currents))) / (2.0 * h);
        assert!((fd - force[j]).abs() < 1e-6 * force.norm(), "F_{j}: {} vs ∇(m·B) {fd}", force[j]);
    }
    assert!(torque.dot(&m).abs() < 1e-12 * torque.norm() * m.norm(), "τ ⊥ m");
    // Linear in the currents: the wrench map reproduces the wrench.
    let map = a.wrench_map(&p, &m);
    for r in 0..6 {
        let v: f64 = (0..N_COILS).map(|k| map[(r, k)] * currents[k]).sum();
        let want = if r < 3 { force[r] } else { torque[r - 3] };
        assert!((v - want).abs() < 1e-12 * (1.0 + want.abs()));
    }
    // Zero currents: no field, no force, no torque.
    let (f0, t0) = a.wrench(&p, &m, &Currents::zeros());
    assert_eq!((f0.norm(), t0.norm()), (0.0, 0.0));
}

#[test]
fn with_five_amperes_the_array_reaches_the_published_field_strengths() {
    // shared/reference/capsule_coils/README.md: with ±5 A, roughly 10 mT laterally and 20+ mT
    // vertically at the workspace centre.
    let a = CoilArray::paper();
    let best = |axis: usize| {
        let unit = Currents::from_fn(|k, _| {
            let mut i = Currents::zeros();
            i[k] = 1.0;
            a.field(&WORKSPACE, &i)[axis]
        });
        let currents = unit.map(|u| 5.0 * u.signum());
        a.field(&WORKSPACE, &currents)[axis].abs()
    };
    let (bx, bz) = (best(0), best(2));
    assert!(bz > 0.020, "vertical {bz} T");
    assert!((0.005..0.03).contains(&bx), "lateral {bx} T");
}
