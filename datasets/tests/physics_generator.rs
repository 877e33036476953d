//! The independent physics (`datasets::physics`) against analytic solutions,
//! against the library's linear model (which may check it, not be it), its
//! own integrator's order, the preloaded foam's asymmetry, and the dataset
//! contract's own checker.

use biodyn::model::effects::{augment, Effect as LibEffect};
use biodyn::model::library::bump_2dof;
use datasets::generate::Options;
use datasets::physics::body::{Occupant, G, LOWER_ABOVE_SEAT_M};
use datasets::physics::effects::Effect;
use datasets::physics::generate::{generate, simulate};
use datasets::physics::integrate::{run, Grid};
use datasets::physics::population::{build, draw_mounts, specs};
use datasets::physics::systems::Prescribed;
use datasets::session::Session;
use datasets::vehicle::{Drive, HalfCar};
use rand::SeedableRng;
use std::collections::BTreeMap;

const M_TRUNK: f64 = 47.8;
const M_HEAD: f64 = 6.5;

/// The population means of `effects` with some values replaced.
fn values(effects: &[Effect], set: &[(&str, f64)]) -> BTreeMap<String, f64> {
    let mut v: BTreeMap<String, f64> = specs(effects)
        .iter()
        .map(|s| (s.name.to_string(), s.mean))
        .collect();
    for (n, x) in set {
        v.insert(n.to_string(), *x);
    }
    v
}

fn occupant(effects: &[Effect], set: &[(&str, f64)]) -> Occupant {
    Occupant::new(build(M_TRUNK, M_HEAD, effects, &values(effects, set)))
}

/// A Gaussian seat displacement of height `a` m, width `s` s, centred at
/// `t0` s: (z, v, acceleration).
fn gauss(a: f64, s: f64, t0: f64) -> impl Fn(f64) -> (f64, f64, f64) {
    move |t| {
        let u = (t - t0) / s;
        let z = a * (-0.5 * u * u).exp();
        (z, -z * u / s, z * (u * u - 1.0) / (s * s))
    }
}

/// Runs `occ` on `seat` at `fs` Hz (`sub` substeps) for `n` samples and
/// returns every sample's state and derivative.
fn trace(
    occ: &Occupant,
    seat: impl Fn(f64) -> (f64, f64, f64),
    fs: f64,
    sub: usize,
    n: usize,
) -> Vec<(Vec<f64>, Vec<f64>)> {
    let sys = Prescribed {
        occupant: occ,
        seat,
    };
    let mut out = Vec::new();
    run(
        &sys,
        &occ.equilibrium(),
        Grid {
            t0_s: 0.0,
            step_s: 1.0 / (fs * sub as f64),
            steps_per_sample: sub,
            samples: n,
        },
        |_, _, x, dx| out.push((x.to_vec(), dx.to_vec())),
    )
    .unwrap();
    out
}

#[test]
fn static_equilibrium_matches_the_analytic_chain() {
    // 2-DOF chain: the neck carries the head's weight, the seat both.
    let occ = occupant(&[], &[("k1", 50_000.0), ("k2", 20_000.0)]);
    let d1 = (M_TRUNK + M_HEAD) * G / 50_000.0;
    let d2 = M_HEAD * G / 20_000.0;
    assert!((occ.seat_static_compression_m() - d1).abs() < 1e-15);
    let (spine, neck) = occ.chain_static_compressions_m();
    assert!(spine.is_none());
    assert!((neck - d2).abs() < 1e-15);
    // Three springs with trunk-flexibility: the spine carries upper torso and head.
    let flex = occupant(
        &[Effect::TrunkFlexibility],
        &[("k_spine", 40_000.0), ("trunk_split", 0.6)],
    );
    let (spine, _) = flex.chain_static_compressions_m();
    let want = (0.4 * M_TRUNK + M_HEAD) * G / 40_000.0;
    assert!((spine.unwrap() - want).abs() < 1e-15);
    // Preloaded foam: the compression solves k·d·(1 + α(d/d_ref)²) = W, by Cardano.
    let foam = occupant(&[Effect::SeatNonlinearity], &[("seat_alpha", 1.0)]);
    let f = foam.build.seat.foam;
    let (p, q) = (
        f.d_ref * f.d_ref / f.alpha,
        -(M_TRUNK + M_HEAD) * G * f.d_ref * f.d_ref / (f.k * f.alpha),
    );
    // d³ + p·d + q = 0, one real root.
    let r = (q * q / 4.0 + p * p * p / 27.0).sqrt();
    let cardano = (-q / 2.0 + r).cbrt() + (-q / 2.0 - r).cbrt();
    assert!(
        (foam.seat_static_compression_m() - cardano).abs() < 1e-12,
        "{} vs {cardano}",
        foam.seat_static_compression_m()
    );
    // And at rest everything stays put: every acceleration below 1e-12 m/s²
    // for 2 s, with every effect on.
    let all = occupant(&Effect::ALL, &[]);
    for (_, dx) in trace(&all, |_| (0.0, 0.0, 0.0), 1000.0, 2, 2000) {
        assert!(dx.iter().all(|v| v.abs() < 1e-12), "{dx:?}");
    }
}

/// Max |a − b| over the library's sites and ours, relative to the peak.
fn rel_diff(ours: &[Vec<f64>], lib: &[&[f64]]) -> f64 {
    let mut worst: f64 = 0.0;
    for (o, l) in ours.iter().zip(lib) {
        let peak = l.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let d = o
            .iter()
            .zip(*l)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        worst = worst.max(d / peak);
    }
    worst
}

/// Trunk and head accelerations of `occ` on the Gaussian seat pulse of
/// height `a`, and the library's (`model`) on the same seat acceleration.
fn against_library(occ: &Occupant, model: &biodyn::model::Model, a: f64, fs: f64) -> f64 {
    let n = (1.5 * fs) as usize;
    let seat = gauss(a, 0.03, 0.3);
    let tr = trace(occ, &seat, fs, 4, n);
    let (t_idx, h_idx) = (occ.trunk_index(), occ.head_index());
    let ours = vec![
        tr.iter().map(|(_, dx)| dx[t_idx + 1]).collect::<Vec<_>>(),
        tr.iter().map(|(_, dx)| dx[h_idx + 1]).collect::<Vec<_>>(),
    ];
    let input: Vec<f64> = (0..n).map(|i| seat(i as f64 / fs).2).collect();
    let r = biodyn::sim::simulate(model, fs, &input).unwrap();
    rel_diff(&ours, &[r.site("trunk").unwrap(), r.site("head").unwrap()])
}

fn library_2dof(k1: f64) -> biodyn::model::Model {
    let v = values(&[], &[]);
    let mut m = bump_2dof(M_HEAD, M_TRUNK);
    m.set_param("k1", k1).unwrap();
    for p in ["c1", "k2", "c2"] {
        m.set_param(p, v[p]).unwrap();
    }
    m
}

#[test]
fn none_agrees_with_the_library_linear_model() {
    // Linear springs about the static equilibrium: gravity only preloads
    // them, so the absolute accelerations are the library's linear model's
    // at any amplitude (10 mm here), to the library's first-order hold of
    // the sampled input: measured 4.7e-5 of the peak at 2 kHz, 1.2e-5 at
    // 4 kHz (second order in the sample interval, as a hold error is).
    let occ = occupant(&[], &[]);
    let d2 = against_library(&occ, &library_2dof(48_000.0), 0.010, 2000.0);
    let d4 = against_library(&occ, &library_2dof(48_000.0), 0.010, 4000.0);
    assert!(d2 < 1e-4, "none vs library: {d2:e} of the peak");
    assert!(
        (d2 / d4 - 4.0).abs() < 0.5,
        "{d2:e} at 2 kHz, {d4:e} at 4 kHz"
    );
    // Trunk flexibility is linear too: the library's augmented chain.
    let flex = occupant(&[Effect::TrunkFlexibility], &[]);
    let mut lib = augment(&library_2dof(48_000.0), LibEffect::TrunkFlexibility).unwrap();
    let v = values(&[Effect::TrunkFlexibility], &[]);
    for p in ["k_spine", "c_spine", "trunk_split"] {
        lib.set_param(p, v[p]).unwrap();
    }
    let d = against_library(&flex, &lib, 0.010, 2000.0);
    assert!(d < 1e-4, "trunk-flexibility vs library: {d:e} of the peak");
}

#[test]
fn preloaded_foam_linearises_to_its_tangent_at_small_amplitude() {
    // The hardening foam, linearised about the static compression, is the
    // linear chain with k1 = its tangent there (the generator's k1). The
    // misfit is the quadratic term: proportional to the amplitude.
    let occ = occupant(&[Effect::SeatNonlinearity], &[]);
    let lib = library_2dof(48_000.0);
    let small = against_library(&occ, &lib, 0.0002, 2000.0);
    let half = against_library(&occ, &lib, 0.0001, 2000.0);
    assert!(small < 0.01, "0.2 mm pulse: {small} of the peak");
    let ratio = small / half;
    assert!(
        (ratio - 2.0).abs() < 0.2,
        "misfit ratio {ratio} for twice the amplitude"
    );
}

#[test]
fn integrator_converges_at_fourth_order() {
    // Every smooth effect on (delay, pitch, hardening foam, spine), a 20 mm
    // seat pulse; the state at every 8 ms compared across steps of 2, 1,
    // 0.5 and 0.25 ms. Measured orders 4.02 and 4.01.
    let occ = occupant(
        &[
            Effect::TrunkFlexibility,
            Effect::SeatNonlinearity,
            Effect::MuscleReflex,
            Effect::HeadRotation,
        ],
        &[],
    );
    let seat = gauss(0.02, 0.03, 0.2);
    let runs: Vec<_> = [1, 2, 4, 8]
        .iter()
        .map(|&sub| trace(&occ, &seat, 125.0, 4 * sub, 125))
        .collect();
    let err = |a: &Vec<(Vec<f64>, Vec<f64>)>, b: &Vec<(Vec<f64>, Vec<f64>)>| {
        a.iter()
            .zip(b)
            .flat_map(|((x, _), (y, _))| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
            .fold(0.0f64, f64::max)
    };
    let e: Vec<f64> = runs.windows(2).map(|w| err(&w[0], &w[1])).collect();
    for w in e.windows(2) {
        let order = (w[0] / w[1]).log2();
        assert!(
            (order - 4.0).abs() < 0.3,
            "observed order {order} (errors {e:?})"
        );
    }
}

#[test]
fn bump_trial_is_converged_at_the_session_step() {
    // A bump40 trial with every effect but the contact (vehicle, occupant,
    // mounts): the readings at the session's 2 substeps per 4 kHz sample
    // against 8 substeps. Measured: at most 4.0e-6 of the peak (the road
    // profile's linear interpolation has kinks, so the order is below four
    // here; the smooth case is `integrator_converges_at_fourth_order`).
    let effects = [
        Effect::TrunkFlexibility,
        Effect::SeatNonlinearity,
        Effect::MuscleReflex,
        Effect::HeadRotation,
    ];
    let occ = occupant(&effects, &[]);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mounts = draw_mounts(&mut rng);
    let d = Session::Bump40.trial_drive(1, &mut rng);
    let car = HalfCar::compact_car();
    let drive = Drive::new(&car, &d.profile, d.speed_m_s, d.front_start_m);
    let n = d.preroll + 2 * 4000;
    let coarse = simulate(&occ, mounts, &drive, 4000.0, n, 2).unwrap();
    let fine = simulate(&occ, mounts, &drive, 4000.0, n, 8).unwrap();
    for (c, f) in coarse.iter().zip(&fine) {
        let peak = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = c
            .iter()
            .zip(f)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(diff / peak < 1e-5, "{} of the peak", diff / peak);
    }
}

/// Largest increase and decrease of the seat compression from static on a
/// slow (0.25 Hz) seat oscillation of ±0.3 g, after the start's transient.
fn compression_swing(occ: &Occupant) -> (f64, f64) {
    let w = std::f64::consts::TAU * 0.25;
    let z0 = 0.3 * G / (w * w);
    let seat = move |t: f64| {
        (
            z0 * (1.0 - (w * t).cos()),
            z0 * w * (w * t).sin(),
            z0 * w * w * (w * t).cos(),
        )
    };
    let tr = trace(occ, seat, 200.0, 4, 1800);
    let (mut up, mut down) = (0.0f64, 0.0f64);
    for (i, (x, _)) in tr.iter().enumerate().skip(200) {
        let z_s = seat(i as f64 / 200.0).0;
        let delta = LOWER_ABOVE_SEAT_M - (x[0] - z_s);
        up = up.max(delta);
        down = down.max(-delta);
    }
    (up, down)
}

#[test]
fn preload_makes_the_foam_response_asymmetric() {
    // Quasi-statically the seat carries W·(1 ± 0.3) at the peaks; the foam
    // law in the total compression gives the compression there. The linear
    // foam swings symmetrically; the preloaded hardening foam compresses
    // less than it extends.
    let w = (M_TRUNK + M_HEAD) * G;
    let lin = occupant(&[], &[]);
    let (up, down) = compression_swing(&lin);
    assert!((up / down - 1.0).abs() < 0.01, "linear: {up} vs {down}");
    let occ = occupant(&[Effect::SeatNonlinearity], &[]);
    let f = occ.build.seat.foam;
    let d0 = f.compression_under(w);
    let (want_up, want_down) = (
        f.compression_under(1.3 * w) - d0,
        d0 - f.compression_under(0.7 * w),
    );
    let (up, down) = compression_swing(&occ);
    assert!((up / want_up - 1.0).abs() < 0.01, "up {up} want {want_up}");
    assert!(
        (down / want_down - 1.0).abs() < 0.01,
        "down {down} want {want_down}"
    );
    // The expected asymmetry itself: about 12 % less compression than extension.
    assert!(want_down / want_up > 1.1, "{want_down} / {want_up}");
}

#[test]
fn seat_separation_unloads_the_seat_after_the_bump() {
    // With the unilateral contact the seat force drops to zero (the
    // occupant lifts off the cushion: the force cannot pull) for some
    // milliseconds of a bump40 trial at default strength, and the occupant
    // lands again; the bilateral interface would pull instead.
    let occ = occupant(&[Effect::SeatSeparation], &[]);
    let seat = occ.build.seat;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mounts = draw_mounts(&mut rng);
    let d = Session::Bump40.trial_drive(1, &mut rng);
    let car = HalfCar::compact_car();
    let drive = Drive::new(&car, &d.profile, d.speed_m_s, d.front_start_m);
    let sys = datasets::physics::systems::Coupled {
        drive: &drive,
        occupant: &occ,
        mounts,
    };
    let n = d.preroll + 3 * 4000;
    let (mut unloaded, mut landed_after) = (0usize, false);
    run(
        &sys,
        &sys.equilibrium(),
        Grid {
            t0_s: 0.0,
            step_s: 1.0 / 8000.0,
            steps_per_sample: 2,
            samples: n,
        },
        |_, _, x, _| {
            // The vehicle's 10 states come first; x[8], x[9]: the seat pad.
            let compression = LOWER_ABOVE_SEAT_M + occ.seat_static_compression_m() - (x[10] - x[8]);
            let force = seat.force(compression, x[9] - x[11]);
            if force <= 0.0 {
                unloaded += 1;
            } else if unloaded > 0 {
                landed_after = true;
            }
        },
    )
    .unwrap();
    // Measured: 290 ms unloaded in the 5 s (several lift-offs and landings).
    let ms = unloaded as f64 / 4.0;
    assert!(ms > 2.0 && landed_after, "unloaded for {ms} ms");
}

fn opts(effects: &[&str], subjects: usize, noise_free: bool) -> Options {
    Options {
        seed: 4,
        effects: effects.iter().map(|e| e.to_string()).collect(),
        params: Vec::new(),
        noise_free,
        subjects: Some(subjects),
        ..Options::base(4)
    }
}

#[test]
fn none_is_no_effect_and_bad_names_are_refused() {
    let a = generate(Session::Bump40, &opts(&[], 1, true)).unwrap();
    let b = generate(Session::Bump40, &opts(&["none"], 1, true)).unwrap();
    assert_eq!(a.dataset, b.dataset);
    assert!(generate(Session::Bump40, &opts(&["trunk"], 1, true)).is_err());
    assert!(generate(Session::Sth62, &opts(&[], 1, true)).is_err());
    let mut o = opts(&["muscle-reflex"], 1, true);
    o.params = vec![("k_spine".into(), 1.0)];
    let e = generate(Session::Bump40, &o).unwrap_err().to_string();
    assert!(e.contains("k_spine") && e.contains("reflex_gain"), "{e}");
}

#[test]
fn output_passes_the_contract_checker() {
    let gen = generate(Session::Bump40, &opts(&["seat-nonlinearity"], 2, false)).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let (out, key) = (tmp.path().join("set"), tmp.path().join("set.key.json"));
    datasets::output::write(&gen, &out, &key, false).unwrap();
    // The library reads it back, and the key as `wbv-key/1` with the truth
    // of the foam law for every subject.
    let ds = biodyn::dataset::read(&out).unwrap();
    assert_eq!(ds.trials.len(), 16);
    let k = biodyn::key::Key::from_json(&std::fs::read_to_string(&key).unwrap()).unwrap();
    let (effect, truth) = k.truth().unwrap();
    assert_eq!(effect, LibEffect::SeatNonlinearity);
    for s in ["S01", "S02"] {
        for p in [
            "k1",
            "k1_tangent",
            "seat_alpha",
            "seat_d_ref_m",
            "seat_preload_n",
        ] {
            assert!(truth[s][p].is_finite(), "{s} {p}");
        }
    }
    // A verbatim copy of shared/tools/check_dataset.py (the contract's
    // independent checker), so CI runs it too.
    let checker =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/check_dataset.py");
    match std::process::Command::new("python3")
        .arg(&checker)
        .arg(&out)
        .output()
    {
        Ok(o) => assert!(
            o.status.success(),
            "check_dataset.py: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
        Err(e) => eprintln!("skipped the contract checker: cannot run python3 ({e})"),
    }
}

/// The library's `seat-nonlinearity` (hardening foam about the static
/// compression under the trunk and head, `k1` its tangent there) against
/// the generator's preloaded foam with the same law and parameters, on a
/// 10 mm seat pulse that swings the foam far into its nonlinearity: they
/// agree to the integrators' and the input hold's tolerance. The symmetric
/// law (the library's before: no preload) misses by a tenth of the peak.
#[test]
fn library_preloaded_seat_foam_agrees_with_the_generator() {
    for alpha in [1.0, 4.0] {
        let occ = occupant(&[Effect::SeatNonlinearity], &[("seat_alpha", alpha)]);
        let mut lib = augment(&library_2dof(48_000.0), LibEffect::SeatNonlinearity).unwrap();
        lib.set_param("seat_alpha", alpha).unwrap();
        let load = lib.param("seat_load_n").unwrap();
        assert!((load / occ.seat_load_n() - 1.0).abs() < 1e-12);
        let d = against_library(&occ, &lib, 0.010, 2000.0);
        assert!(
            d < 1e-3,
            "α {alpha}: library vs generator {d:e} of the peak"
        );
        lib.set_param("seat_load_n", 0.0).unwrap();
        let symmetric = against_library(&occ, &lib, 0.010, 2000.0);
        assert!(symmetric > 0.1, "α {alpha}: symmetric law {symmetric}");
    }
}
