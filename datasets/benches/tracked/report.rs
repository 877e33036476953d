//! The baselines of the tracked workloads: written by `--update`, compared
//! by `--check` (instruction counts gate, wall times inform), and the
//! history's plots.

use crate::Workload;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::ExitCode;

/// An instruction-count rise above this fails the check.
const THRESHOLD_PERCENT: f64 = 3.0;

/// The vector extensions the kernels dispatch on.
const EXTENSIONS: [&str; 3] = ["avx2", "avx512f", "fma"];

/// One group's baseline file.
#[derive(Serialize, Deserialize)]
struct Baseline {
    group: String,
    commit: String,
    cpu_model: String,
    vector_extensions: BTreeMap<String, bool>,
    tools: String,
    threshold_percent: f64,
    benches: Vec<Figures>,
}

/// One workload's figures.
#[derive(Serialize, Deserialize, Clone)]
struct Figures {
    name: String,
    unit: String,
    units_per_run: f64,
    instructions_per_run: u64,
    instructions_per_unit: f64,
    gated: bool,
    /// Criterion's median wall time of one run and its 95 % interval (ns).
    wall_median_ns: Option<f64>,
    wall_ci_ns: Option<[f64; 2]>,
    wall_ns_per_unit: Option<f64>,
}

/// The CPU model and which of [`EXTENSIONS`] it has (`/proc/cpuinfo`).
fn cpu() -> (String, BTreeMap<String, bool>) {
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |key: &str| {
        info.lines()
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == key))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
            .unwrap_or_default()
    };
    let flags = field("flags");
    let flags: Vec<&str> = flags.split_whitespace().collect();
    let ext = EXTENSIONS
        .iter()
        .map(|e| (e.to_string(), flags.contains(e)))
        .collect();
    (field("model name"), ext)
}

fn describe(model: &str, ext: &BTreeMap<String, bool>) -> String {
    let on: Vec<&str> = ext
        .iter()
        .filter(|(_, v)| **v)
        .map(|(k, _)| k.as_str())
        .collect();
    format!("{model} [{}]", on.join(" "))
}

/// Criterion's median and its interval for one workload, if it was timed.
fn wall(dir: &Path, w: &Workload) -> Option<(f64, [f64; 2])> {
    let path = dir.join(w.group).join(w.name).join("new/estimates.json");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    let m = &v["median"];
    let ci = &m["confidence_interval"];
    Some((
        m["point_estimate"].as_f64()?,
        [ci["lower_bound"].as_f64()?, ci["upper_bound"].as_f64()?],
    ))
}

/// The figures measured now: `counts` has a line `name runs units
/// instructions` per workload (the script's callgrind totals).
fn measured(counts: &str, wall_dir: &Path, all: &[Workload]) -> Result<Vec<Figures>, String> {
    let text = std::fs::read_to_string(counts).map_err(|e| format!("reading {counts}: {e}"))?;
    let mut out = Vec::new();
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let bad = || format!("{counts}: malformed line '{line}'");
        let [name, runs, units, total] = f[..] else {
            return Err(bad());
        };
        let w = all
            .iter()
            .find(|w| w.name == name)
            .ok_or_else(|| format!("{counts}: unknown workload '{name}'"))?;
        let runs: u64 = runs.parse().map_err(|_| bad())?;
        let units: f64 = units.parse().map_err(|_| bad())?;
        let total: u64 = total.parse().map_err(|_| bad())?;
        let per_run = total / runs.max(1);
        let wall = wall(wall_dir, w);
        out.push(Figures {
            name: name.to_string(),
            unit: w.unit.to_string(),
            units_per_run: units,
            instructions_per_run: per_run,
            instructions_per_unit: per_run as f64 / units,
            gated: w.gated,
            wall_median_ns: wall.map(|w| w.0),
            wall_ci_ns: wall.map(|w| w.1),
            wall_ns_per_unit: wall.map(|w| w.0 / units),
        });
    }
    Ok(out)
}

fn ms(ns: Option<f64>) -> String {
    ns.map_or("—".into(), |v| format!("{:.3} ms", v / 1e6))
}

fn percent(now: f64, then: f64) -> f64 {
    100.0 * (now / then - 1.0)
}

/// `report --counts FILE --wall DIR --baselines DIR --commit C --tools T
/// (--update | --check)`.
pub fn main(args: &[&str], all: &[Workload]) -> Result<ExitCode, String> {
    let opt = |key: &str| {
        args.iter()
            .position(|a| *a == key)
            .and_then(|i| args.get(i + 1).copied())
            .ok_or_else(|| format!("report: {key} is required"))
    };
    let update = args.contains(&"--update");
    if update == args.contains(&"--check") {
        return Err("report: one of --update and --check".into());
    }
    let figures = measured(opt("--counts")?, Path::new(opt("--wall")?), all)?;
    let dir = Path::new(opt("--baselines")?);
    let (model, ext) = cpu();
    let mut groups: Vec<&str> = all.iter().map(|w| w.group).collect();
    groups.dedup();
    let mut failed = false;
    for group in groups {
        let now: Vec<Figures> = figures
            .iter()
            .filter(|f| all.iter().any(|w| w.name == f.name && w.group == group))
            .cloned()
            .collect();
        let path = dir.join(format!("{group}.json"));
        if update {
            let b = Baseline {
                group: group.to_string(),
                commit: opt("--commit")?.to_string(),
                cpu_model: model.clone(),
                vector_extensions: ext.clone(),
                tools: opt("--tools")?.to_string(),
                threshold_percent: THRESHOLD_PERCENT,
                benches: now,
            };
            let text = serde_json::to_string_pretty(&b).map_err(|e| e.to_string())? + "\n";
            std::fs::write(&path, text).map_err(|e| format!("writing {}: {e}", path.display()))?;
            println!("wrote {}", path.display());
            continue;
        }
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("no baseline file {}: {e}", path.display()))?;
        let b: Baseline =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        println!(
            "\n## {group}: baseline of commit {} on {} ({})",
            b.commit,
            describe(&b.cpu_model, &b.vector_extensions),
            b.tools
        );
        if b.cpu_model != model || b.vector_extensions != ext {
            println!(
                "no baseline for this CPU: this machine is {}; instruction counts not compared",
                describe(&model, &ext)
            );
            continue;
        }
        println!(
            "| bench | instructions per run: baseline | now | change | per unit now | \
             wall median: baseline | now [95 % CI] | change | verdict |"
        );
        println!("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |");
        for f in &now {
            let Some(then) = b.benches.iter().find(|t| t.name == f.name) else {
                println!(
                    "| {} | — | {} | new | {:.2} per {} | — | {} | — | no baseline |",
                    f.name,
                    f.instructions_per_run,
                    f.instructions_per_unit,
                    f.unit,
                    ms(f.wall_median_ns)
                );
                continue;
            };
            let change = percent(
                f.instructions_per_run as f64,
                then.instructions_per_run as f64,
            );
            let verdict = if !f.gated {
                "information (not gated)"
            } else if change > b.threshold_percent {
                failed = true;
                "REGRESSION"
            } else if change < -b.threshold_percent {
                "faster (update the baseline?)"
            } else {
                "ok"
            };
            let wall_change = match (f.wall_median_ns, then.wall_median_ns) {
                (Some(a), Some(b)) => format!("{:+.1} %", percent(a, b)),
                _ => "—".into(),
            };
            let ci = f.wall_ci_ns.map_or(String::new(), |[l, h]| {
                format!(" [{:.3}, {:.3}]", l / 1e6, h / 1e6)
            });
            println!(
                "| {} | {} | {} | {change:+.2} % | {:.2} per {} | {} | {}{ci} | {wall_change} | {verdict} |",
                f.name,
                then.instructions_per_run,
                f.instructions_per_run,
                f.instructions_per_unit,
                f.unit,
                ms(then.wall_median_ns),
                ms(f.wall_median_ns),
            );
        }
    }
    if update {
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "\nwall times are information only (this machine is shared); instruction counts \
         gate at +{THRESHOLD_PERCENT} %"
    );
    if failed {
        println!("FAILED: an instruction count rose above the threshold (table above)");
        Ok(ExitCode::FAILURE)
    } else {
        println!("passed");
        Ok(ExitCode::SUCCESS)
    }
}

/// `plot CSV DIR`: one SVG per bench of the history's CSV (`order, commit,
/// bench, instructions_per_run, units_per_run, instructions_per_unit`),
/// instructions per unit against the commits, oldest first. Hand-written
/// SVG: a polyline and its points, the commits under the axis.
pub fn plot(csv: &str, dir: &str) -> Result<(), String> {
    let text = std::fs::read_to_string(csv).map_err(|e| format!("reading {csv}: {e}"))?;
    let mut series: BTreeMap<String, Vec<(usize, String, f64)>> = BTreeMap::new();
    for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let [order, commit, bench, _, _, per_unit] = f[..] else {
            return Err(format!("{csv}: malformed line '{line}'"));
        };
        let bad = || format!("{csv}: malformed line '{line}'");
        series.entry(bench.to_string()).or_default().push((
            order.parse().map_err(|_| bad())?,
            commit.to_string(),
            per_unit.parse().map_err(|_| bad())?,
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{dir}: {e}"))?;
    for (bench, mut points) in series {
        points.sort_by_key(|p| p.0);
        let path = Path::new(dir).join(format!("{bench}.svg"));
        std::fs::write(&path, svg(&bench, &points))
            .map_err(|e| format!("writing {}: {e}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn svg(bench: &str, points: &[(usize, String, f64)]) -> String {
    let (w, h, left, right, top, bottom) = (900.0, 420.0, 90.0, 20.0, 40.0, 110.0);
    let lo = points.iter().map(|p| p.2).fold(f64::INFINITY, f64::min);
    let hi = points.iter().map(|p| p.2).fold(f64::NEG_INFINITY, f64::max);
    // At least ±2 % around the values, so that a flat history looks flat.
    let pad = ((hi - lo) * 0.1).max(0.02 * hi.abs());
    let (lo, hi) = (lo - pad, hi + pad);
    let n = points.len().max(2) - 1;
    let x = |i: usize| left + (w - left - right) * i as f64 / n as f64;
    let y = |v: f64| top + (h - top - bottom) * (hi - v) / (hi - lo);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" \
         font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"{w}\" height=\"{h}\" \
         fill=\"white\"/>\n<text x=\"{left}\" y=\"20\" font-size=\"14\">{bench}: \
         instructions per unit of work (callgrind), oldest commit left</text>\n"
    );
    for k in 0..=4 {
        let v = lo + (hi - lo) * k as f64 / 4.0;
        s += &format!(
            "<line x1=\"{left}\" x2=\"{}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"#ddd\"/>\
             <text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{v:.3}</text>\n",
            w - right,
            left - 6.0,
            y(v) + 4.0,
            y = y(v)
        );
    }
    let line: Vec<String> = points
        .iter()
        .enumerate()
        .map(|(i, p)| format!("{:.1},{:.1}", x(i), y(p.2)))
        .collect();
    s += &format!(
        "<polyline fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"2\" points=\"{}\"/>\n",
        line.join(" ")
    );
    for (i, p) in points.iter().enumerate() {
        let short: String = p.1.chars().take(7).collect();
        s += &format!(
            "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"3\" fill=\"#1f77b4\"><title>{short}: \
             {:.3}</title></circle>\n<text transform=\"translate({:.1},{}) rotate(60)\">{short}</text>\n",
            x(i),
            y(p.2),
            p.2,
            x(i) - 3.0,
            h - bottom + 12.0
        );
    }
    s + "</svg>\n"
}
