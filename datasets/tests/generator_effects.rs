//! Each effect of EFFECTS.md changes the recordings where the catalogue says
//! it shows, and not elsewhere: the same seed with and without the effect,
//! noise-free, first subject of bump40 (8 trials).

use datasets::generate::{generate, Generated, Options};
use datasets::session::Session;
use realfft::RealFftPlanner;

fn run(effects: &[&str]) -> Generated {
    run_with(effects, &[])
}

fn run_with(effects: &[&str], params: &[(&str, f64)]) -> Generated {
    let opts = Options {
        seed: 11,
        effects: effects.iter().map(|e| e.to_string()).collect(),
        params: params.iter().map(|(n, v)| (n.to_string(), *v)).collect(),
        noise_free: true,
        subjects: Some(1),
        ..Options::base(11)
    };
    generate(Session::Bump40, &opts).expect("generation")
}

/// Channel `c` of trial `t`.
fn ch(g: &Generated, t: usize, c: usize) -> &[f64] {
    &g.dataset.trials[t].channels[c]
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

fn diff(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(a, b)| a - b).collect()
}

/// Share of the energy of `x` (sampled at 1 kHz) between `lo` and `hi` Hz.
fn band_share(x: &[f64], lo: f64, hi: f64) -> f64 {
    let mut buf = x.to_vec();
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(buf.len());
    let mut spec = fft.make_output_vec();
    fft.process(&mut buf, &mut spec).expect("fft");
    let df = 1000.0 / x.len() as f64;
    let total: f64 = spec.iter().map(|c| c.norm_sqr()).sum();
    let inside: f64 = spec
        .iter()
        .enumerate()
        .filter(|(k, _)| (lo..=hi).contains(&(*k as f64 * df)))
        .map(|(_, c)| c.norm_sqr())
        .sum();
    inside / total
}

/// Sample index of the front axle reaching the bump in trial `t`.
fn event(g: &Generated, t: usize) -> usize {
    let s = g.key.trials[t].excitation["front_axle_at_bump_s"]
        .as_f64()
        .expect("event time");
    (s * 1000.0).round() as usize
}

const SEAT: usize = 0;
const TRUNK: usize = 1;
const HEAD: usize = 2;

#[test]
fn none_is_the_base_model() {
    let (a, b) = (run(&[]), run(&["none"]));
    assert_eq!(a.dataset, b.dataset);
}

#[test]
fn trunk_flexibility_shows_in_the_trunk_between_4_and_16_hz() {
    let (base, eff) = (run(&[]), run(&["trunk-flexibility"]));
    for t in 0..8 {
        assert_eq!(
            ch(&base, t, SEAT),
            ch(&eff, t, SEAT),
            "the seat is the input"
        );
        let d = diff(ch(&eff, t, TRUNK), ch(&base, t, TRUNK));
        let rel = rms(&d) / rms(ch(&base, t, TRUNK));
        assert!(rel > 0.05, "trial {t}: trunk changed by {rel}");
        let share = band_share(&d, 4.0, 16.0);
        assert!(
            share > 0.5,
            "trial {t}: {share} of the trunk change in 4-16 Hz"
        );
    }
}

#[test]
fn seat_nonlinearity_shows_at_the_impact_only() {
    let (base, eff) = (run(&[]), run(&["seat-nonlinearity"]));
    for t in 0..8 {
        assert_eq!(ch(&base, t, SEAT), ch(&eff, t, SEAT));
        let e = event(&base, t);
        for c in [TRUNK, HEAD] {
            let d = diff(ch(&eff, t, c), ch(&base, t, c));
            let before = rms(&d[..e - 50]);
            let impact = rms(&d[e..e + 600]);
            assert!(
                impact > 0.02 * rms(&ch(&base, t, c)[e..e + 600]),
                "trial {t} ch {c}: impact change {impact}"
            );
            assert!(
                before < 0.05 * impact,
                "trial {t} ch {c}: before {before} vs impact {impact}"
            );
        }
    }
}

#[test]
fn muscle_reflex_shows_in_the_head_more_than_the_trunk() {
    let (base, eff) = (run(&[]), run(&["muscle-reflex"]));
    for t in 0..8 {
        assert_eq!(ch(&base, t, SEAT), ch(&eff, t, SEAT));
        let rel = |c: usize| rms(&diff(ch(&eff, t, c), ch(&base, t, c))) / rms(ch(&base, t, c));
        assert!(rel(HEAD) > 0.05, "trial {t}: head changed by {}", rel(HEAD));
        assert!(
            rel(TRUNK) < 0.5 * rel(HEAD),
            "trial {t}: trunk {} head {}",
            rel(TRUNK),
            rel(HEAD)
        );
    }
}

#[test]
fn head_rotation_shows_in_the_head_at_low_frequency() {
    let (base, eff) = (run(&[]), run(&["head-rotation"]));
    for t in 0..8 {
        assert_eq!(ch(&base, t, SEAT), ch(&eff, t, SEAT));
        let dh = diff(ch(&eff, t, HEAD), ch(&base, t, HEAD));
        let rel = |c: usize| rms(&diff(ch(&eff, t, c), ch(&base, t, c))) / rms(ch(&base, t, c));
        assert!(rel(HEAD) > 0.02, "trial {t}: head changed by {}", rel(HEAD));
        assert!(
            rel(TRUNK) < 0.5 * rel(HEAD),
            "trial {t}: trunk {} head {}",
            rel(TRUNK),
            rel(HEAD)
        );
        let share = band_share(&dh, 1.0, 6.0);
        assert!(
            share > 0.5,
            "trial {t}: {share} of the head change in 1-6 Hz"
        );
    }
}

#[test]
fn seat_separation_shows_only_after_the_impact() {
    // With the full body weight as preload the 0.7 g bump never unloads the
    // seat; a preload of 150 N (most of the weight carried by feet and
    // backrest) lets the occupant lift off at the rebound.
    let (base, eff) = (
        run(&[]),
        run_with(&["seat-separation"], &[("seat_preload_n", 150.0)]),
    );
    for t in 0..8 {
        assert_eq!(ch(&base, t, SEAT), ch(&eff, t, SEAT));
        let e = event(&base, t);
        for c in [TRUNK, HEAD] {
            let d = diff(ch(&eff, t, c), ch(&base, t, c));
            assert!(
                rms(&d[..e]) < 1e-3,
                "trial {t} ch {c}: changed before the bump"
            );
            assert!(
                rms(&d[e..e + 1000]) > 0.05,
                "trial {t} ch {c}: no change after the bump"
            );
        }
    }
}

#[test]
fn several_effects_at_once_are_all_in_the_key() {
    let g = run(&["trunk-flexibility", "muscle-reflex"]);
    let names: Vec<&str> = g.key.effects.iter().map(|e| e.name.name()).collect();
    assert_eq!(names, ["trunk-flexibility", "muscle-reflex"]);
    assert!(g.key.effects[0].params.contains_key("k_spine"));
    assert!(g.key.effects[1].params.contains_key("reflex_delay_s"));
    assert!(g.key.trials[0].params.contains_key("reflex_gain"));
}
