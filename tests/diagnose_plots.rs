//! `biodyn::plots::diagnosis` on a hand-built diagnosis (no fits): the
//! three SVGs are well-formed, carry their titles, legends and cell
//! values; bad plot data are refused; and `coordinator diagnose --plots`
//! refuses existing files before any work.

mod cli_support;
mod ipc_support;

use biodyn::diagnose::transient::analysis::{AmplitudeDrift, BandCoherence, Cell, Gap, Window};
use biodyn::diagnose::{Candidate, ChannelGap, Diagnosis, Holdout, PlotData, Remaining, Tests};
use biodyn::dsp::spectrum::WelchOptions;
use biodyn::model::effects::Effect;
use biodyn::plots::diagnosis::{self as plots, FILES};
use biodyn::plots::PlotError;
use std::collections::BTreeMap;

const CHANNELS: [&str; 2] = ["trunk", "head"];
const WINDOWS: [&str; 4] = ["pre-event", "impact", "first-rebound", "free-decay"];

fn channel_gap(significant: bool) -> ChannelGap {
    ChannelGap {
        pcc: 0.9,
        rmsd: 0.2,
        noise_floor_rmsd: 0.05,
        above_floor_fraction: 0.9,
        q: 30.0,
        q_critical: 2.0,
        significant,
        energy: 1.0,
        floor_energy: 0.1,
        subject_energy: vec![0.5, 0.5],
    }
}

/// Two subjects, two channels, 256 samples at 100 Hz; the base model
/// misses 20 % of the response, `trunk-flexibility` 5 %.
fn diagnosis() -> Diagnosis {
    let fs = 100.0;
    let time_s: Vec<f64> = (0..256).map(|i| i as f64 / fs - 0.5).collect();
    let response = |s: usize, k: usize| -> Vec<f64> {
        time_s
            .iter()
            .map(|&t| {
                if t < 0.0 {
                    0.0
                } else {
                    (1.0 + s as f64 + k as f64) * (-2.0 * t).exp() * (2.0 * 3.1 * t).sin()
                }
            })
            .collect()
    };
    let scaled = |f: f64| -> Vec<Vec<Vec<f64>>> {
        (0..2)
            .map(|s| {
                (0..2)
                    .map(|k| response(s, k).iter().map(|v| f * v).collect())
                    .collect()
            })
            .collect()
    };
    let welch = WelchOptions {
        nperseg: 64,
        noverlap: None,
    };
    let freq_hz: Vec<f64> = (0..=32).map(|k| k as f64 * fs / 64.0).collect();
    let plot_data = PlotData {
        channels: CHANNELS.iter().map(|c| c.to_string()).collect(),
        subjects: vec!["S01".into(), "S02".into()],
        time_s: time_s.clone(),
        fs_hz: fs,
        welch,
        freq_hz: freq_hz.clone(),
        measured: scaled(1.0),
        floor_se2: vec![vec![vec![1e-4; 256]; 2]; 2],
        floor_psd: vec![vec![vec![1e-6; 33]; 2]; 2],
        base: scaled(0.8),
        candidates: [(Effect::TrunkFlexibility, scaled(0.95))].into(),
    };
    // Ratios 37 (trunk, impact) and 0.50 (head, pre-event) are looked for.
    let window_map: Vec<Cell> = CHANNELS
        .iter()
        .flat_map(|c| {
            WINDOWS.iter().map(move |w| Cell {
                channel: c.to_string(),
                place: w.to_string(),
                residual_share: 0.25,
                above_floor_share: 0.25,
                ratio_to_floor: match (*c, *w) {
                    ("trunk", "impact") => 37.0,
                    ("head", "pre-event") => 0.5,
                    _ => 3.0,
                },
            })
        })
        .collect();
    let gap = Gap {
        channels: [
            ("head".to_string(), channel_gap(false)),
            ("trunk".to_string(), channel_gap(true)),
        ]
        .into(),
        windows: WINDOWS
            .iter()
            .enumerate()
            .map(|(i, w)| Window {
                name: w.to_string(),
                start_s: -0.5 + 0.5 * i as f64,
                end_s: 0.5 * i as f64,
            })
            .collect(),
        window_map,
        band_map: Vec::new(),
        top_windows: Vec::new(),
        top_bands: Vec::new(),
    };
    let coherence: BTreeMap<String, Vec<BandCoherence>> = CHANNELS
        .iter()
        .map(|c| {
            let b = biodyn::diagnose::transient::analysis::bands(&freq_hz)
                .iter()
                .map(|&(lo, hi)| BandCoherence {
                    band: format!("{lo:.0}-{hi:.0} Hz"),
                    coherence: 0.8,
                    coherent_fraction: 0.6,
                    coherence_critical: 0.3,
                })
                .collect();
            (c.to_string(), b)
        })
        .collect();
    let candidate = Candidate {
        rank: 1,
        effect: Effect::TrunkFlexibility.into(),
        extra_parameters: 2,
        parameters: BTreeMap::new(),
        channels: BTreeMap::new(),
        gap_closed_fraction: 0.9,
        gap_closed_interval: [0.8, 1.0],
        gap_closed_fraction_vs_floor: 0.7,
        lr_statistic: 50.0,
        lr_critical: 15.0,
        significant: true,
        score: 40.0,
        signature_flags: Vec::new(),
        remaining: Remaining {
            channels: BTreeMap::new(),
            top_windows: Vec::new(),
            top_bands: Vec::new(),
        },
    };
    Diagnosis {
        schema: "biodyn-diagnosis/2",
        dataset: "synthetic".into(),
        model: "bump-2dof".into(),
        verdict: "trunk-flexibility".parse().unwrap(),
        verdict_reason: String::new(),
        holdout: Holdout {
            scheme: String::new(),
            subjects: 2,
            skipped: Vec::new(),
            fit_trials: 4,
            test_trials: 4,
        },
        tests: Tests {
            alpha: 0.01,
            null_splits: 100,
            q_critical: BTreeMap::new(),
            n_eff: BTreeMap::new(),
            lr_critical: BTreeMap::new(),
            drift_t_critical: 2.8,
            name_min_gap_closed: 0.5,
            rules: Vec::new(),
        },
        gap,
        base_parameters: BTreeMap::new(),
        coherence,
        amplitude: AmplitudeDrift {
            params: Vec::new(),
            peak_input_range: [1.0, 2.0],
            t_critical: 2.8,
            significant: false,
        },
        candidates: vec![candidate],
        reference: None,
        pair: None,
        pair_test: None,
        runner_up: None,
        evaluations: 0,
        plot_data,
        contract: Default::default(),
    }
}

/// Checks that `svg` is one `<svg>` element whose tags all nest and close.
fn assert_well_formed(name: &str, svg: &str) {
    let body = svg.trim();
    assert!(body.starts_with("<svg"), "{name}: does not start with <svg");
    assert!(body.ends_with("</svg>"), "{name}: does not end with </svg>");
    let mut stack: Vec<&str> = Vec::new();
    let mut rest = body;
    while let Some(open) = rest.find('<') {
        let close = rest[open..].find('>').expect("tag closes") + open;
        let tag = &rest[open + 1..close];
        if let Some(end) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop(),
                Some(end.trim()),
                "{name}: </{end}> does not match"
            );
        } else if !tag.ends_with('/') && !tag.starts_with('?') && !tag.starts_with('!') {
            stack.push(tag.split_whitespace().next().expect("tag name"));
        }
        rest = &rest[close + 1..];
        if stack.is_empty() {
            assert!(rest.trim().is_empty(), "{name}: content after </svg>");
        }
    }
    assert!(stack.is_empty(), "{name}: unclosed {stack:?}");
}

#[test]
fn plots_render_well_formed_with_their_titles_legends_and_values() {
    let svgs = plots::render(&diagnosis()).unwrap();
    assert_eq!(svgs.iter().map(|s| s.name).collect::<Vec<_>>(), FILES);
    let expect: [&[&str]; 3] = [
        &[
            "Held-out residual energy / noise-floor energy: bump-2dof on synthetic",
            "time window (s after the onset",
            "impact (0.00 to 0.50 s)",
            "trunk (gap)",
            "\n37\n</text>",
            "\n0.50\n</text>",
            "residual / floor energy (ratio)",
            "colour scale",
        ],
        &[
            "Held-out residual spectra and input-residual coherence",
            "trunk: residual PSD",
            "head: coherence with the seat input (base model)",
            "frequency (Hz)",
            "PSD ((m/s²)²/Hz)",
            "residual, base model",
            "noise floor",
            "residual, base + trunk-flexibility (verdict)",
            "coherence significance level (alpha = 0.01)",
        ],
        &[
            "Held-out test-half averages: measured vs bump-2dof vs trunk-flexibility",
            "S02, head",
            "time after onset (s)",
            "acceleration (m/s²)",
            "measured ± 2 SE (noise floor)",
            "measured (test-half average)",
            "base model bump-2dof",
            "base + trunk-flexibility (verdict)",
        ],
    ];
    for (svg, texts) in svgs.iter().zip(expect) {
        assert_well_formed(svg.name, &svg.text);
        for t in texts {
            assert!(svg.text.contains(t), "{} lacks {t:?}", svg.name);
        }
    }
}

#[test]
fn bad_data_is_an_error_naming_the_series() {
    let mut short = diagnosis();
    short.plot_data.base[1][0].pop();
    match plots::render(&short) {
        Err(e @ PlotError::Data(_)) => assert!(e.to_string().contains("base"), "{e}"),
        other => panic!("expected Data, got {other:?}"),
    }
}

#[test]
fn cli_refuses_existing_plots_before_the_diagnosis() {
    cli_support::refuses_an_existing_plot(&["diagnose"], FILES[1]);
}
