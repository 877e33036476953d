//! Simulation and model checks against independent references: the
//! analytic steady-state sine response, a tight-tolerance Dop853 integrator
//! (`ode_solvers`), and natural frequencies / transmissibility peaks
//! computed with scipy (`tests/fixtures/make_model_reference.py`).

use biodyn::model::effects::{augment, Effect};
use biodyn::model::library::{
    self, boileau_rakheja_4dof, bump_2dof_for_mass, qassem_11dof, wan_schimmels_4dof,
};
use biodyn::model::{Matrices, Model};
use biodyn::sim::{nonlinear, simulate, Discrete};
use ode_solvers::{DVector, Dopri5, OutputType, System};
use std::f64::consts::PI;

fn linear_models() -> Vec<Model> {
    vec![
        library::coermann_1dof(),
        library::wei_griffin_2dof(),
        library::suggs_3dof(),
        bump_2dof_for_mass(80.0),
        boileau_rakheja_4dof(),
        wan_schimmels_4dof(),
        qassem_11dof(),
    ]
}

/// Amplitude and phase (deg) of `y` at `f` by least squares on sin/cos.
fn sine_fit(y: &[f64], fs: f64, f: f64, start: usize) -> (f64, f64) {
    let (mut ss, mut sc, mut cc, mut ys, mut yc) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (n, &v) in y.iter().enumerate().skip(start) {
        let w = 2.0 * PI * f * n as f64 / fs;
        let (s, c) = w.sin_cos();
        ss += s * s;
        sc += s * c;
        cc += c * c;
        ys += v * s;
        yc += v * c;
    }
    let det = ss * cc - sc * sc;
    let a = (ys * cc - yc * sc) / det; // sin coefficient
    let b = (yc * ss - ys * sc) / det; // cos coefficient
    ((a * a + b * b).sqrt(), b.atan2(a).to_degrees())
}

#[test]
fn steady_state_sine_matches_the_analytic_frequency_response() {
    let fs = 1000.0;
    for model in linear_models() {
        let ss = model.state_space().unwrap();
        for f in [2.0, 5.0, 10.0] {
            let n = (fs * 12.0) as usize;
            let u: Vec<f64> = (0..n)
                .map(|k| (2.0 * PI * f * k as f64 / fs).sin())
                .collect();
            let r = simulate(&model, fs, &u).unwrap();
            let h = ss.frequency_response(f).unwrap();
            for (s, site) in r.sites.iter().enumerate() {
                let (amp, ph) = sine_fit(&r.accel[s], fs, f, n / 2);
                let (ga, gp) = h[s];
                // The only approximation is the linear interpolation of the
                // sampled sine: relative error ≈ (ωT)²/12 ≤ 3.3e-4 at 10 Hz.
                let tol = (2.0 * PI * f / fs).powi(2) / 12.0 * 1.5 + 1e-9;
                assert!(
                    ((amp - ga) / ga).abs() < tol,
                    "{} {site} {f} Hz: |H| {amp} vs {ga}",
                    model.name
                );
                let dp = (ph - gp + 540.0).rem_euclid(360.0) - 180.0;
                assert!(
                    dp.abs() < 0.01,
                    "{} {site} {f} Hz: phase {ph} vs {gp}",
                    model.name
                );
            }
        }
    }
}

/// The relative-coordinate equations with input linear over one interval.
struct Linear {
    a: nalgebra::DMatrix<f64>,
    b: nalgebra::DVector<f64>,
    u0: f64,
    u1: f64,
    t0: f64,
    dt: f64,
}

impl System<f64, DVector<f64>> for Linear {
    fn system(&self, t: f64, y: &DVector<f64>, dy: &mut DVector<f64>) {
        let u = self.u0 + (self.u1 - self.u0) * (t - self.t0) / self.dt;
        *dy = &self.a * y + &self.b * u;
    }
}

/// A bump-like seat pulse: a positive then a negative half-sine, then rest.
fn pulse(fs: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| {
            let t = k as f64 / fs;
            if t < 0.05 {
                12.0 * (PI * t / 0.05).sin()
            } else if t < 0.15 {
                -5.0 * (PI * (t - 0.05) / 0.1).sin()
            } else {
                0.0
            }
        })
        .collect()
}

#[test]
fn transient_matches_a_tight_tolerance_integrator() {
    let fs = 1000.0;
    let dt = 1.0 / fs;
    let u = pulse(fs, 600);
    for model in linear_models() {
        let ss = model.state_space().unwrap();
        let r = simulate(&model, fs, &u).unwrap();
        let mut x = DVector::zeros(ss.a.nrows());
        let mut worst: f64 = 0.0;
        let peak = r.accel.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        for k in 0..u.len() {
            let y = &ss.cy * &x;
            for s in 0..r.sites.len() {
                worst = worst.max((y[s] - r.accel[s][k]).abs());
            }
            let sys = Linear {
                a: ss.a.clone(),
                b: ss.b.clone(),
                u0: u[k],
                u1: u.get(k + 1).copied().unwrap_or(u[k]),
                t0: k as f64 * dt,
                dt,
            };
            // Sparse output: the last entry is the integrated end point, not
            // Dopri5's lower-order dense interpolant.
            let mut solver = Dopri5::from_param(
                sys,
                k as f64 * dt,
                (k + 1) as f64 * dt,
                dt,
                x.clone(),
                1e-13,
                1e-17,
                0.9,
                0.04,
                0.2,
                10.0,
                dt,
                dt / 16.0,
                100_000,
                u32::MAX,
                OutputType::Sparse,
            );
            solver.integrate().unwrap();
            x = solver.results().get().1.last().unwrap().clone();
        }
        assert!(
            worst / peak < 1e-9,
            "{}: worst {worst:e} of peak {peak}",
            model.name
        );
    }
}

#[test]
fn rk4_path_agrees_with_the_exact_discretisation_on_linear_models() {
    let fs = 1000.0;
    let u = pulse(fs, 800);
    for model in linear_models() {
        let exact = simulate(&model, fs, &u).unwrap();
        let rk = nonlinear::simulate(&model, &model.values(), fs, &u, 16).unwrap();
        assert_eq!(
            exact.accel.iter().map(Vec::len).collect::<Vec<_>>(),
            rk.iter().map(Vec::len).collect::<Vec<_>>(),
            "{}: responses of different shapes",
            model.name
        );
        let peak = exact
            .accel
            .iter()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let worst = exact
            .accel
            .iter()
            .flatten()
            .zip(rk.iter().flatten())
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst / peak < 1e-6, "{}: {worst:e}", model.name);
    }
}

fn max_abs_diff(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    assert_eq!(
        a.iter().map(Vec::len).collect::<Vec<_>>(),
        b.iter().map(Vec::len).collect::<Vec<_>>(),
        "responses of different shapes"
    );
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

/// Smooth nonlinear models (hardening seat, delayed reflex) converge at
/// fourth order: halving the step divides the error by about 16.
#[test]
fn nonlinear_integrator_converges_at_fourth_order() {
    let fs = 200.0;
    let u: Vec<f64> = (0..200)
        .map(|k| {
            let t = k as f64 / fs;
            8.0 * (2.0 * PI * 3.0 * t).sin() * (-(t - 0.4).powi(2) / 0.02).exp()
        })
        .collect();
    for effect in [Effect::SeatNonlinearity, Effect::MuscleReflex] {
        let mut m = augment(&bump_2dof_for_mass(80.0), effect).unwrap();
        if effect == Effect::SeatNonlinearity {
            m.set_param("seat_alpha", 20.0).unwrap();
        } else {
            // A delay that is a whole number of samples keeps the history
            // interpolation away from the input's kinks.
            m.set_param("reflex_delay_s", 0.04).unwrap();
        }
        let v = m.values();
        let reference = nonlinear::simulate(&m, &v, fs, &u, 256).unwrap();
        let e: Vec<f64> = [2, 4, 8]
            .iter()
            .map(|&os| {
                max_abs_diff(
                    &nonlinear::simulate(&m, &v, fs, &u, os).unwrap(),
                    &reference,
                )
            })
            .collect();
        for w in e.windows(2) {
            let ratio = w[0] / w[1];
            assert!((12.0..20.0).contains(&ratio), "{effect}: errors {e:?}");
        }
    }
}

/// The delayed-feedback recurrence (what `simulate` runs for muscle
/// reflexes) against RK4 with Hermite history at 64 steps per sample: a
/// small error that falls at second order with the sample period, whether
/// or not the delay is a whole number of samples.
#[test]
fn delayed_feedback_recurrence_matches_rk4() {
    let mut m = augment(&bump_2dof_for_mass(80.0), Effect::MuscleReflex).unwrap();
    for delay in [0.04, 0.0373] {
        m.set_param("reflex_delay_s", delay).unwrap();
        let errors: Vec<f64> = [500.0, 1000.0, 2000.0]
            .iter()
            .map(|&fs| {
                let u = pulse(fs, (fs * 1.5) as usize);
                let fast = simulate(&m, fs, &u).unwrap().accel;
                let reference = nonlinear::simulate(&m, &m.values(), fs, &u, 64).unwrap();
                let peak = reference
                    .iter()
                    .flatten()
                    .fold(0.0f64, |a, v| a.max(v.abs()));
                max_abs_diff(&fast, &reference) / peak
            })
            .collect();
        assert!(
            errors[1] < 1e-4,
            "delay {delay}: relative errors {errors:?}"
        );
        for w in errors.windows(2) {
            let ratio = w[0] / w[1];
            assert!((3.0..6.0).contains(&ratio), "delay {delay}: {errors:?}");
        }
    }
}

/// Relative RMS difference of `a` from `reference` (its RMS the scale).
fn relative_rms(a: &[Vec<f64>], reference: &[Vec<f64>]) -> f64 {
    let n = reference.iter().map(Vec::len).sum::<usize>() as f64;
    let ms = |f: &dyn Fn(usize, usize) -> f64| {
        let mut s = 0.0;
        for (i, r) in reference.iter().enumerate() {
            for k in 0..r.len() {
                s += f(i, k).powi(2);
            }
        }
        (s / n).sqrt()
    };
    ms(&|i, k| a[i][k] - reference[i][k]) / ms(&|i, k| reference[i][k])
}

/// The RK4 steps `simulate` takes per sample (`sim::oversample_for`)
/// against 256 on the bump pulse, at the rates a lab records: the smooth
/// hardening foam (α = 30, the candidate's upper end) within 1e-5 of the
/// response's RMS, the contact spring lifting off (preloads 250 and 150 N)
/// within 1.5e-4 — a noise floor is some 1e-2 of it. One step per sample
/// fails both at 200 Hz (7.1e-5 and 3.7e-4, measured 2026-12-17).
#[test]
fn the_rk4_steps_per_sample_resolve_the_foam_and_the_contact() {
    let cases = [
        (Effect::SeatNonlinearity, "seat_alpha", 30.0, 1e-5),
        (Effect::SeatSeparation, "seat_preload_n", 250.0, 1.5e-4),
        (Effect::SeatSeparation, "seat_preload_n", 150.0, 1.5e-4),
    ];
    for fs in [200.0, 500.0, 1000.0] {
        let u = pulse(fs, (fs * 1.5) as usize);
        for (effect, name, value, bound) in cases {
            let mut m = augment(&bump_2dof_for_mass(80.0), effect).unwrap();
            m.set_param(name, value).unwrap();
            let reference = nonlinear::simulate(&m, &m.values(), fs, &u, 256).unwrap();
            let e = relative_rms(&simulate(&m, fs, &u).unwrap().accel, &reference);
            assert!(e < bound, "{effect} {name}={value} at {fs} Hz: {e:e}");
        }
    }
}

#[test]
fn contact_lifts_off_only_when_the_seat_would_pull() {
    let fs = 1000.0;
    let base = bump_2dof_for_mass(80.0);
    let m = augment(&base, Effect::SeatSeparation).unwrap();
    // A gentle input never unloads the seat: identical to the linear model.
    let small: Vec<f64> = pulse(fs, 600).iter().map(|v| v * 0.05).collect();
    let lin = simulate(&base, fs, &small).unwrap();
    let con = simulate(&m, fs, &small).unwrap();
    assert!(max_abs_diff(&lin.accel, &con.accel) < 1e-3);
    // A 3 g drop of the seat exceeds gravity: the occupant floats, and the
    // acceleration of its centre of mass cannot go below −g (the seat can
    // only push), whereas the linear model's seat pulls it down harder.
    let drop: Vec<f64> = (0..600)
        .map(|k| if (100..140).contains(&k) { -30.0 } else { 0.0 })
        .collect();
    let (mt, mh) = (
        base.param("m_trunk").unwrap(),
        base.param("m_head").unwrap(),
    );
    let min_com = |r: &biodyn::sim::Response| {
        let (t, h) = (r.site("trunk").unwrap(), r.site("head").unwrap());
        t.iter()
            .zip(h)
            .map(|(a, b)| (mt * a + mh * b) / (mt + mh))
            .fold(f64::INFINITY, f64::min)
    };
    let g = biodyn::model::effects::G;
    let floating = min_com(&simulate(&m, fs, &drop).unwrap());
    assert!(
        floating >= -g - 1e-9 && floating < -0.99 * g,
        "centre of mass {floating}"
    );
    assert!(min_com(&simulate(&base, fs, &drop).unwrap()) < -1.2 * g);
}

fn reference() -> serde_json::Value {
    serde_json::from_str(include_str!("fixtures/model_reference.json")).unwrap()
}

#[test]
fn natural_frequencies_match_scipy() {
    let r = reference();
    for model in [wan_schimmels_4dof(), boileau_rakheja_4dof()] {
        let want: Vec<f64> = r["models"][&model.name]["natural_frequencies_hz"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let got = Matrices::new(&model, &model.values())
            .unwrap()
            .natural_frequencies_hz()
            .unwrap();
        assert!(!want.is_empty(), "{}: no reference frequencies", model.name);
        assert_eq!(got.len(), want.len(), "{}: {got:?} vs {want:?}", model.name);
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (g - w).abs() / w < 1e-10,
                "{}: {got:?} vs {want:?}",
                model.name
            );
        }
    }
}

#[test]
fn seat_to_head_peak_matches_scipy() {
    let r = reference();
    for model in [boileau_rakheja_4dof(), wan_schimmels_4dof()] {
        let e = &r["models"][&model.name];
        let (f, g) = model.transmissibility_peak("head", 0.5, 30.0).unwrap();
        let wf = e["sth_peak_hz"].as_f64().unwrap();
        let wg = e["sth_peak_gain"].as_f64().unwrap();
        assert!((f - wf).abs() < 1e-5, "{}: peak {f} vs {wf}", model.name);
        assert!(
            (g - wg).abs() / wg < 1e-9,
            "{}: gain {g} vs {wg}",
            model.name
        );
        for (fs, want) in e["sth_at_hz"].as_object().unwrap() {
            let f: f64 = fs.parse().unwrap();
            let got = model.transmissibility("head", &[f]).unwrap()[0].0;
            assert!(
                (got - want.as_f64().unwrap()).abs() < 1e-9,
                "{} at {f}",
                model.name
            );
        }
    }
}

#[test]
fn every_library_model_builds_and_is_stable() {
    for name in library::NAMES {
        let m = library::by_name(name, None).unwrap();
        let d = Discrete::new(&m, &m.values(), 1e-3).unwrap();
        let eig = d.phi.clone().complex_eigenvalues();
        assert!(eig.iter().all(|z| z.norm() < 1.0), "{name} unstable");
        assert!(
            m.sites.iter().any(|s| s.name == "head"),
            "{name} has no head site"
        );
    }
    assert!(library::by_name("nope", None).is_err());
}

#[test]
fn bad_parameters_are_errors_not_panics() {
    let mut m = bump_2dof_for_mass(80.0);
    m.set_param("k1", f64::NAN).unwrap();
    assert!(simulate(&m, 1000.0, &[0.0; 10]).is_err());
    let m = bump_2dof_for_mass(80.0);
    assert!(simulate(&m, 0.0, &[0.0; 10]).is_err());
    assert!(simulate(&m, 1000.0, &[0.0, f64::INFINITY]).is_err());
    assert!(m.clone().set_param("k9", 1.0).is_err());
}

/// The preloaded foam (`seat-nonlinearity`) at small amplitude is the
/// linear oscillator with the tangent stiffness at its static compression,
/// k_t = k_f·(1 + 3α·(d₀/d_ref)²) (the link's `k`): a 1-DOF mass on the
/// foam under its own weight, driven by a 0.001 m/s² sine, against the
/// analytic base-excitation transmissibility with k_t (were `k` taken as
/// the foam's own coefficient k_f, the tangent would be 1 + 3αu₀² ≈ 13
/// times stiffer here and the amplitude far off).
#[test]
fn preloaded_foam_small_amplitude_follows_its_tangent_stiffness() {
    use biodyn::model::{DofKind, Node, Spring};
    let (mass, k_t, c, alpha) = (50.0, 48_000.0, 600.0, 2.0);
    let one_dof = |preload_n: f64| {
        let mut m = Model::new("foam-1dof", "test");
        let mc = m.add_param("m", mass, "kg", false);
        let kc = m.add_param("k", k_t, "N/m", true);
        let cc = m.add_param("c", c, "N·s/m", true);
        let ac = m.add_param("alpha", alpha, "1", true);
        let pc = m.add_param("load", preload_n, "N", false);
        let d = m.add_dof("body", DofKind::Translation, mc);
        let l = m.add_link(Node::Seat, d, kc, cc);
        m.links[l].spring = Spring::Hardening {
            alpha: ac,
            d_ref: 0.010,
            preload: pc,
        };
        m.add_site("trunk", d);
        m
    };
    let (fs, f) = (1000.0, 4.0);
    let n = (fs * 10.0) as usize;
    let u: Vec<f64> = (0..n)
        .map(|k| 1e-3 * (2.0 * PI * f * k as f64 / fs).sin())
        .collect();
    // |T| = √(k² + (cω)²) / √((k − mω²)² + (cω)²).
    let w = 2.0 * PI * f;
    let want = |k: f64| {
        1e-3 * (k * k + (c * w).powi(2)).sqrt()
            / ((k - mass * w * w).powi(2) + (c * w).powi(2)).sqrt()
    };
    let loaded = one_dof(mass * biodyn::model::effects::G);
    let r = simulate(&loaded, fs, &u).unwrap();
    let (amp, _) = sine_fit(r.site("trunk").unwrap(), fs, f, n / 2);
    assert!(
        ((amp - want(k_t)) / want(k_t)).abs() < 1e-4,
        "preloaded: {amp} vs {}",
        want(k_t)
    );
    // The operating point itself: tangent k_t, load carried.
    let load = mass * biodyn::model::effects::G;
    let foam = biodyn::model::Foam::at_operating_point(k_t, alpha, 0.010, load);
    let u0 = foam.d0 / 0.010;
    assert!((foam.k_f * (1.0 + 3.0 * alpha * u0 * u0) / k_t - 1.0).abs() < 1e-12);
    assert!((foam.k_f * foam.d0 * (1.0 + alpha * u0 * u0) / load - 1.0).abs() < 1e-12);
    assert!(
        3.0 * alpha * u0 * u0 > 10.0,
        "a strongly hardened operating point"
    );
    let symmetric = simulate(&one_dof(0.0), fs, &u).unwrap();
    let (amp0, _) = sine_fit(symmetric.site("trunk").unwrap(), fs, f, n / 2);
    assert!(
        ((amp0 - want(k_t)) / want(k_t)).abs() < 1e-4,
        "no preload: k_f = k_t at d = 0, {amp0} vs {}",
        want(k_t)
    );
}

/// The symmetric hardening law (no preload) is odd in the deflection, so the
/// response to a sign-flipped input is the sign-flipped response; the
/// preloaded one is stiffer in compression than in extension, so it is not.
#[test]
fn preloaded_foam_breaks_the_symmetry_of_the_response() {
    let fs = 1000.0;
    let pulse: Vec<f64> = (0..1500)
        .map(|k| {
            let t = k as f64 / fs;
            7.0 * (2.0 * PI * 4.0 * t).sin() * (-(t - 0.3).powi(2) / 0.004).exp()
        })
        .collect();
    let flipped: Vec<f64> = pulse.iter().map(|v| -v).collect();
    let odd_part = |m: &Model| {
        let a = simulate(m, fs, &pulse).unwrap();
        let b = simulate(m, fs, &flipped).unwrap();
        let (a, b) = (a.site("trunk").unwrap(), b.site("trunk").unwrap());
        let peak = a.iter().fold(0.0f64, |p, v| p.max(v.abs()));
        a.iter()
            .zip(b)
            .fold(0.0f64, |p, (x, y)| p.max((x + y).abs()))
            / peak
    };
    let mut m = augment(&bump_2dof_for_mass(80.0), Effect::SeatNonlinearity).unwrap();
    let preloaded = odd_part(&m);
    m.set_param("seat_load_n", 0.0).unwrap();
    let symmetric = odd_part(&m);
    assert!(symmetric < 1e-12, "symmetric law: {symmetric:e}");
    assert!(preloaded > 0.05, "preloaded law: {preloaded}");
}

/// The exact discretisation refuses a nonlinear model, naming the element,
/// instead of silently simulating its small-deflection linear part; the
/// linear effects are still discretised.
#[test]
fn discretisation_refuses_nonlinear_models_not_linearises_them() {
    let base = bump_2dof_for_mass(80.0);
    for (effect, element) in [
        (Effect::SeatNonlinearity, "link seat–"),
        (Effect::SeatSeparation, "contact that cannot pull"),
        (Effect::MuscleReflex, "delayed feedback on "),
        (
            Effect::HeadRotation,
            "rigid head on head: large-angle pitch",
        ),
    ] {
        let m = augment(&base, effect).unwrap();
        let Err(err) = Discrete::new(&m, &m.values(), 1e-3) else {
            panic!("{}: a nonlinear model was discretised", effect.name());
        };
        let msg = err.to_string();
        assert!(
            msg.contains(&m.name) && msg.contains(element) && msg.contains("linear models only"),
            "{}: {msg}",
            effect.name()
        );
        // The integrators that handle the element still simulate it.
        simulate(&m, 1000.0, &[0.0, 1.0, 0.0, -1.0]).unwrap();
    }
    let mut linearised_head = augment(&base, Effect::HeadRotation).unwrap();
    linearised_head.set_param("head_large_angle", 0.0).unwrap();
    for m in [
        augment(&base, Effect::TrunkFlexibility).unwrap(),
        linearised_head,
    ] {
        if let Err(e) = Discrete::new(&m, &m.values(), 1e-3) {
            panic!("{}: {e}", m.name);
        }
    }
}
