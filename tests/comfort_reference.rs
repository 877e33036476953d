//! `biodyn::comfort` against an independent computation with scipy
//! (tests/fixtures/make_comfort_reference.py -> comfort_reference.json):
//! analog and digital weighting factors, and a_w, VDV, MTVV and crest factor
//! of synthetic and real signals.

use biodyn::comfort::{assess, Weighting};
use serde_json::Value;
use std::f64::consts::PI;

fn fixture() -> Value {
    let path = format!(
        "{}/tests/fixtures/comfort_reference.json",
        env!("CARGO_MANIFEST_DIR")
    );
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

fn sines(fs: f64, secs: f64, comps: &[(f64, f64)]) -> Vec<f64> {
    (0..(fs * secs).round() as usize)
        .map(|n| {
            let t = n as f64 / fs;
            comps
                .iter()
                .fold(0.0, |s, (f, a)| s + a * (2.0 * PI * f * t).sin())
        })
        .collect()
}

fn pairs(v: &Value) -> Vec<(f64, f64)> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect()
}

fn signal(fx: &Value, name: &str, fs: f64) -> Vec<f64> {
    let s = &fx["signals"];
    match name {
        "sines" | "slow" => sines(
            fs,
            s[name]["secs"].as_f64().unwrap(),
            &pairs(&s[name]["components_hz_amp"]),
        ),
        "shock" => {
            let mut x = sines(fs, 6.0, &[(5.0, 0.1)]);
            for (n, v) in x.iter_mut().enumerate() {
                let t = n as f64 / fs;
                for t0 in [3.0, 4.5] {
                    if t >= t0 && t < t0 + 0.08 {
                        *v += 5.0 * (PI * (t - t0) / 0.08).sin();
                    }
                }
            }
            x
        }
        "tram" => floats(&s["tram"]),
        other => panic!("unknown fixture signal {other}"),
    }
}

#[test]
fn weighting_factors_match_scipy_freqs_and_freqz() {
    let fx = fixture();
    for r in fx["responses"].as_array().unwrap() {
        let w: Weighting = r["weighting"].as_str().unwrap().parse().unwrap();
        let freqs = floats(&r["freqs_hz"]);
        for (f, want) in freqs.iter().zip(floats(&r["analog"])) {
            let got = w.analog_magnitude(*f);
            assert!(rel(got, want) < 1e-10, "{w} analog {f} Hz: {got} vs {want}");
        }
        for fs in [500.0, 1000.0] {
            let filter = w.design(fs).unwrap();
            let key = format!("digital_{}", fs as u32);
            for (f, want) in freqs.iter().zip(floats(&r[&key])) {
                let got = filter.magnitude(*f);
                assert!(
                    rel(got, want) < 1e-8,
                    "{w} digital fs {fs} {f} Hz: {got} vs {want}"
                );
            }
        }
    }
}

#[test]
fn metrics_match_scipy_sosfilt_and_numpy() {
    let fx = fixture();
    let cases = fx["cases"].as_array().unwrap();
    assert!(cases.len() >= 10);
    for c in cases {
        let name = c["signal"].as_str().unwrap();
        let fs = c["fs"].as_f64().unwrap();
        let w: Weighting = c["weighting"].as_str().unwrap().parse().unwrap();
        let a = assess(&signal(&fx, name, fs), fs, w).unwrap();
        let m = a.metrics;
        for (what, got, want) in [
            ("a_w", m.a_w, c["a_w"].as_f64().unwrap()),
            ("vdv", m.vdv, c["vdv"].as_f64().unwrap()),
            ("mtvv", m.mtvv, c["mtvv"].as_f64().unwrap()),
            (
                "crest_factor",
                m.crest_factor.unwrap(),
                c["crest_factor"].as_f64().unwrap(),
            ),
        ] {
            assert!(
                rel(got, want) < 1e-8,
                "{name} {w} {what}: {got} vs scipy {want}"
            );
        }
    }
}
