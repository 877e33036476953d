//! The large-angle rigid head of `head-rotation` (`model::RigidHead`, RK4)
//! against an independent reference: Lagrange's equations of the 2-DOF
//! chain with a rigid head in absolute coordinates with gravity, derived by
//! sympy and integrated by scipy (`tests/fixtures/make_rigid_head_reference.py`,
//! values committed in `rigid_head_reference.json`), over a bump that
//! pitches the head by about 0.55 rad.

use biodyn::model::effects::{augment, Effect};
use biodyn::model::library::bump_2dof;
use serde_json::Value;

fn fixture() -> Value {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/rigid_head_reference.json"
    ))
    .unwrap();
    serde_json::from_str(&text).unwrap()
}

fn series(v: &Value, key: &str) -> Vec<f64> {
    v[key]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The seat acceleration of the fixture's bump `s = A/4·(1 − cos ωt)²`, t < T.
fn seat(a: f64, period: f64, t: f64) -> f64 {
    if t >= period {
        return 0.0;
    }
    let w = 2.0 * std::f64::consts::PI / period;
    let (s, c) = (w * t).sin_cos();
    a / 2.0 * w * w * (s * s + (1.0 - c) * c)
}

/// Head and trunk readings of the library's model at the fixture's
/// samples, with the head's large-angle terms (`large` = 1) or linearised.
fn library(f: &Value, large: f64) -> (Vec<f64>, Vec<f64>) {
    let p = &f["params"];
    let g = |k: &str| p[k].as_f64().unwrap();
    let mut m = augment(&bump_2dof(g("m_head"), g("m_trunk")), Effect::HeadRotation).unwrap();
    for (name, key) in [
        ("k1", "k1"),
        ("c1", "c1"),
        ("k2", "k2"),
        ("c2", "c2"),
        ("k_pitch", "k_pitch"),
        ("c_pitch", "c_pitch"),
        ("lever_arm_m", "lever"),
        ("head_com_forward_m", "com_forward"),
        ("head_com_up_m", "com_up"),
        ("head_sensor_up_m", "sensor_up"),
    ] {
        m.set_param(name, g(key)).unwrap();
    }
    m.set_param(
        "head_inertia_cm_kgm2",
        g("m_head") * g("gyration") * g("gyration"),
    )
    .unwrap();
    m.set_param("head_large_angle", large).unwrap();
    let fs = f["fs_hz"].as_f64().unwrap();
    let n = (f["duration_s"].as_f64().unwrap() * fs).round() as usize;
    let (a, period) = (f["bump_m"].as_f64().unwrap(), f["bump_s"].as_f64().unwrap());
    let input: Vec<f64> = (0..n).map(|k| seat(a, period, k as f64 / fs)).collect();
    let r = biodyn::sim::simulate(&m, fs, &input).unwrap();
    let every = f["every"].as_u64().unwrap() as usize;
    let pick = |s: &str| r.site(s).unwrap().iter().step_by(every).copied().collect();
    (pick("head"), pick("trunk"))
}

/// RMS of `a − b` over the RMS of `b`.
fn relative_rms(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let e: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let s: f64 = b.iter().map(|y| y * y).sum();
    (e / s).sqrt()
}

#[test]
fn large_angle_head_matches_an_independent_lagrangian_reference() {
    let f = fixture();
    assert!(f["max_abs_pitch_rad"].as_f64().unwrap() > 0.3);
    // The input is the fixture's.
    let every = f["every"].as_u64().unwrap() as usize;
    let fs = f["fs_hz"].as_f64().unwrap();
    let (a, period) = (f["bump_m"].as_f64().unwrap(), f["bump_s"].as_f64().unwrap());
    for (i, s) in series(&f, "seat").iter().enumerate() {
        let ours = seat(a, period, (i * every) as f64 / fs);
        assert!((ours - s).abs() < 1e-9 * (1.0 + s.abs()), "seat sample {i}");
    }
    let (head_ref, trunk_ref) = (series(&f, "head"), series(&f, "trunk"));
    let (head, trunk) = library(&f, 1.0);
    let (e_head, e_trunk) = (
        relative_rms(&head, &head_ref),
        relative_rms(&trunk, &trunk_ref),
    );
    assert!(e_head < 2e-3, "head: relative RMS error {e_head}");
    assert!(e_trunk < 2e-3, "trunk: relative RMS error {e_trunk}");
    // Linearised about rest the same head misses the reference by far more:
    // the comparison sees the large-angle terms.
    let (lin_head, _) = library(&f, 0.0);
    let e_lin = relative_rms(&lin_head, &head_ref);
    println!("relative RMS: head {e_head:.1e}, trunk {e_trunk:.1e}, linearised head {e_lin:.1e}");
    assert!(
        e_lin > 20.0 * e_head,
        "linearised {e_lin}, large-angle {e_head}"
    );
}

#[test]
fn discrete_refuses_the_large_angle_head() {
    let m = augment(&bump_2dof(5.5, 40.0), Effect::HeadRotation).unwrap();
    assert!(!m.is_linear());
    assert!(matches!(
        biodyn::sim::Discrete::new(&m, &m.values(), 1e-3),
        Err(biodyn::sim::SimError::Nonlinear { .. })
    ));
    let mut lin = m.clone();
    lin.set_param("head_large_angle", 0.0).unwrap();
    assert!(lin.is_linear());
    assert!(biodyn::sim::Discrete::new(&lin, &lin.values(), 1e-3).is_ok());
}
