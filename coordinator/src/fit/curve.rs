//! `coordinator fit --transmissibility FILE.csv`: fits a library model to a
//! measured or published seat-to-segment transmissibility curve in the
//! frequency domain ([`biodyn::transmissibility::fit_curve`]) and prints how
//! close the published and the fitted parameters get. In-process: one fit is
//! milliseconds, so no workers are started.

use super::FitArgs;
use crate::shared::write_out;
use anyhow::{bail, Context};
use biodyn::contract::{Contract, DataModel, SiteMap};
use biodyn::model::library;
use biodyn::transmissibility::{fit_curve, Curve, CurveFit, CurveFitOptions, Quality};
use serde::Serialize;
use std::path::Path;
use std::process::ExitCode;

/// The JSON report.
#[derive(Serialize)]
struct Report<'a> {
    schema: &'static str,
    file: String,
    citation: &'a str,
    #[serde(flatten)]
    fit: &'a CurveFit,
    /// The site the curve is compared with and the dofs it reads; the
    /// model's masses (published: a curve names no subject).
    #[serde(flatten)]
    contract: &'a Contract,
}

fn quality_row(name: &str, q: &Quality) -> String {
    format!(
        "{name:>10} {:>9.3} {:>9.3} {:>10.4} {:>10.4} {:>10}",
        q.peak_hz,
        q.peak_gain,
        q.rms_magnitude_error,
        q.max_magnitude_error,
        q.rms_phase_error_deg
            .map_or_else(|| "-".into(), |p| format!("{p:.2}"))
    )
}

fn table(file: &str, fit: &CurveFit) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} seat-to-{} fitted to {file}: {} points, {}–{} Hz, {}",
        fit.model,
        fit.site,
        fit.points,
        fit.band_hz.0,
        fit.band_hz.1,
        if fit.phase_fitted {
            format!("magnitude and phase (weight {})", fit.phase_weight)
        } else {
            "magnitude only".to_string()
        }
    );
    let _ = writeln!(
        s,
        "target peak {:.3} at {:.2} Hz; best of {} starts: start {} ({}), {} evaluations",
        fit.target_peak.magnitude,
        fit.target_peak.freq_hz,
        fit.starts,
        fit.best_start,
        fit.termination,
        fit.evaluations
    );
    let _ = writeln!(
        s,
        "\n{:>10} {:>9} {:>9} {:>10} {:>10} {:>10}",
        "", "peak Hz", "gain", "RMS |H|", "max |H|", "RMS deg"
    );
    let _ = writeln!(s, "{}", quality_row("published", &fit.published));
    let _ = writeln!(s, "{}", quality_row("fitted", &fit.fitted));
    let _ = writeln!(
        s,
        "\n{:>8} {:>14} {:>14} {:>8} {:>9}",
        "param", "published", "fitted", "ratio", "rel. SE"
    );
    for p in &fit.parameters {
        let _ = writeln!(
            s,
            "{:>8} {:>14.6e} {:>14.6e} {:>8.3} {:>9}  {}{}",
            p.name,
            p.published,
            p.fitted,
            p.fitted / p.published,
            p.relative_se
                .map_or_else(|| "undeterm.".into(), |v| format!("{v:.3}")),
            p.unit,
            if p.at_bound {
                "  (at the ×/÷ 100 bound)"
            } else {
                ""
            }
        );
    }
    s
}

/// `coordinator fit --transmissibility FILE`.
pub fn run(args: &FitArgs, file: &Path) -> anyhow::Result<ExitCode> {
    if !args.effects.is_empty() {
        bail!(
            "--transmissibility fits a library model as it is: --effect is not supported with it"
        );
    }
    let name = file.display().to_string();
    let curve = Curve::read(file)?;
    let (model, masses) = library::by_name_with_masses(args.model.as_str(), None)?;
    let contract = Contract {
        data_model: DataModel {
            sites: SiteMap::default().uses(&[args.site.to_string()], &model),
            masses,
            ..DataModel::default()
        },
        warnings: Vec::new(),
    };
    let opts = CurveFitOptions {
        free: args.free.iter().map(|n| n.to_string()).collect(),
        phase_weight: args.phase_weight,
        spread: args.span,
        ..CurveFitOptions::default()
    };
    let started = std::time::Instant::now();
    let fit = fit_curve(&model, args.site.as_str(), &curve, &name, &opts)
        .with_context(|| format!("cannot fit {} to {name}", args.model))?;
    print!("{}{}", table(&name, &fit), contract.to_table());
    eprintln!("took {:.3} s", started.elapsed().as_secs_f64());
    if let Some(out) = &args.out {
        let report = Report {
            schema: "biodyn-transmissibility-fit/1",
            file: name,
            citation: &model.citation,
            fit: &fit,
            contract: &contract,
        };
        let json = serde_json::to_string_pretty(&report)?;
        write_out(out, &(json + "\n"), args.force)?;
        eprintln!("report written to {}", out.display());
    }
    Ok(ExitCode::SUCCESS)
}
