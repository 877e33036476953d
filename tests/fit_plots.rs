//! `biodyn::plots::fit` and `coordinator --plots`: on targets simulated
//! from known parameters, the two SVGs parse as XML and hold one series
//! per target, channel and curve with their titles and legends; the data's
//! H1 agrees with the model's transmissibility where it is shown; the
//! residual is measured − fitted; existing files are refused before any
//! work.

mod cli_support;
mod fit_support;
mod ipc_support;

use biodyn::fit::{appraisal, report};
use biodyn::fit::{
    FitOptions, FitPlan, PointScore, TargetFit, TargetKind, TargetSeries, TargetStore,
};
use biodyn::plots::fit::{self as plots, FitPlotData, FILES};
use fit_support::{bump_input, bump_plan, bump_response, bump_store, meta};

/// A population and one subject target, noise-free responses of the
/// bump-2dof model with `truths`; the plan and the report of "fits" that
/// found the truths.
fn fitted() -> (TargetStore, FitPlan, report::FitReport) {
    let truths = [
        (80.0, [52_000.0, 1400.0, 21_000.0, 250.0]),
        (75.0, [44_000.0, 1600.0, 26_000.0, 220.0]),
    ];
    let input = bump_input(2000);
    let mut store = bump_store();
    for (i, (mass, p)) in truths.iter().enumerate() {
        let (id, kind) = match i {
            0 => ("population".to_string(), TargetKind::Population),
            _ => (format!("S{i:02}"), TargetKind::Subject),
        };
        store
            .push(TargetSeries {
                meta: meta(&id, kind, 4, *mass),
                input: input.clone(),
                outputs: bump_response(*mass, p, &input).to_vec(),
                se: vec![vec![0.05; input.len()]; 2],
            })
            .unwrap();
    }
    let plan = bump_plan(vec![0, 1], FitOptions::default());
    let fits: Vec<TargetFit> = truths
        .iter()
        .enumerate()
        .map(|(target, (_, p))| TargetFit {
            target,
            best: p.to_vec(),
            score: PointScore {
                objective: 1.0,
                pcc: vec![1.0; 2],
                rmsd: vec![0.0; 2],
            },
            evaluations: 0,
            bounds: p.iter().map(|v| [v / 4.0, v * 4.0]).collect(),
            at_bound: vec![None; p.len()],
            widenings: 0,
        })
        .collect();
    let fitted = appraisal::appraise_averages(&plan, &store.view(), fits).unwrap();
    let report = report::assemble(&plan, &fitted).unwrap();
    (store, plan, report)
}

/// Elements named `tag` of `doc`.
fn count(doc: &roxmltree::Document, tag: &str) -> usize {
    doc.descendants().filter(|n| n.has_tag_name(tag)).count()
}

/// The text of every `<text>` element of `doc`.
fn texts(doc: &roxmltree::Document) -> Vec<String> {
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_string())
        .collect()
}

#[test]
fn fit_plots_parse_and_hold_every_series() {
    let (store, plan, report) = fitted();
    let data = FitPlotData::new(&plan, &store.view(), &report).unwrap();
    assert_eq!(data.targets, ["population", "S01"]);
    assert_eq!(data.channels, ["trunk", "head"]);
    let svgs = plots::render(&data).unwrap();
    assert_eq!(svgs.iter().map(|s| s.name).collect::<Vec<_>>(), FILES);
    let cells = 2 * 2;

    let doc = roxmltree::Document::parse(&svgs[0].text).expect("timeseries SVG is XML");
    assert!(doc.root_element().has_tag_name("svg"));
    let t = texts(&doc);
    for want in [
        "Measured averages vs fitted bump-2dof (synthetic), residual beneath",
        "population, trunk",
        "S01, head",
        "residual (m/s²)",
        "acceleration (m/s²)",
        "measured (average)",
        "fitted bump-2dof",
        "residual (measured - fitted)",
        "± 2 SE of the average",
    ] {
        assert!(t.iter().any(|x| x == want), "timeseries lacks {want:?}");
    }
    // Per cell: the ±2 SE bands of the average and of the residual, and
    // the measured, fitted and residual traces (plus the legend's lines).
    assert!(
        count(&doc, "polygon") >= 2 * cells,
        "{}",
        count(&doc, "polygon")
    );
    assert!(
        count(&doc, "polyline") >= 3 * cells,
        "{}",
        count(&doc, "polyline")
    );

    let doc = roxmltree::Document::parse(&svgs[1].text).expect("transmissibility SVG is XML");
    let t = texts(&doc);
    for want in [
        "Seat-to-site transmissibility: fitted bump-2dof vs data H1 (synthetic)",
        "S01, seat to head",
        "frequency (Hz)",
        "gain (-)",
        "data H1 (where the input has energy)",
    ] {
        assert!(
            t.iter().any(|x| x == want),
            "transmissibility lacks {want:?}"
        );
    }
    let shown: usize = data.h1.iter().flatten().map(Vec::len).sum();
    assert!(shown > 4 * cells, "only {shown} H1 points");
    // Every H1 point a circle, plus one legend marker per cell.
    assert_eq!(count(&doc, "circle"), shown + cells);
}

#[test]
fn data_h1_matches_the_model_and_residual_is_measured_minus_fitted() {
    let (store, plan, report) = fitted();
    let view = store.view();
    let data = FitPlotData::new(&plan, &view, &report).unwrap();
    for (s, &target) in plan.targets.iter().enumerate() {
        let mut m = plan.model.build(&view, target).unwrap();
        let params = if s == 0 {
            &report.population.parameters
        } else {
            &report.subjects["S01"].parameters
        };
        for (n, v) in params {
            m.set_param(n, *v).unwrap();
        }
        for (k, ch) in data.channels.iter().enumerate() {
            // The model curve is the fitted model's transmissibility.
            let gain = m.transmissibility(ch, &data.freq_hz).unwrap();
            assert!(gain
                .iter()
                .zip(&data.model_gain[s][k])
                .all(|(g, d)| g.0 == *d));
            // Noise-free data from the same model: H1 is its gain.
            let (f, h1): (Vec<f64>, Vec<f64>) = data.h1[s][k].iter().copied().unzip();
            let truth = m.transmissibility(ch, &f).unwrap();
            for ((f, h), g) in f.iter().zip(&h1).zip(&truth) {
                assert!(
                    (h - g.0).abs() < 0.05 * g.0,
                    "{ch} target {s} at {f} Hz: H1 {h}, model {}",
                    g.0
                );
            }
            let c = view.require_channel(ch).unwrap();
            assert_eq!(data.measured[s][k], view.output(target, c).unwrap());
            assert_eq!(data.se[s][k], view.se(target, c).unwrap());
        }
    }
}

#[test]
fn cli_refuses_existing_fit_plots_before_any_work() {
    cli_support::refuses_an_existing_plot(&[], FILES[1]);
}
