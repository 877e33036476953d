//! ARMAX estimates against independent prediction-error implementations (SIPPY's IPOPT-based
//! ARMAX and scipy `least_squares` on lfilter residuals), computed once by
//! `tests/fixtures/armax/make_reference.py` and committed as `reference.json`.

use biodyn::armax::{fit, ArmaxData, ArmaxOptions, Orders, Termination};
use serde::Deserialize;

#[derive(Deserialize)]
struct Reference {
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    name: String,
    orders: Orders,
    u: Vec<f64>,
    y: Vec<f64>,
    sippy_opt_parameters: Option<Vec<f64>>,
    sippy_opt_loss: Option<f64>,
    scipy_lm_parameters: Vec<f64>,
    scipy_lm_loss: f64,
}

fn reference() -> Reference {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/armax/reference.json"
    );
    let text = std::fs::read_to_string(path).expect("fixture reference.json is committed");
    serde_json::from_str(&text).expect("reference.json parses")
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn agrees_with_scipy_and_sippy_prediction_error_estimates() {
    for case in reference().cases {
        let data = [ArmaxData::from_channels(case.u, case.y).unwrap()];
        // Seed 003's tolerance (1e-6 %) stops once the loss is flat to 1e-8: parameters then sit
        // within a tiny fraction of a standard error of the optimum.
        let seed = fit(&data, case.orders, &ArmaxOptions::default()).unwrap();
        let d_seed = max_abs_diff(&seed.parameters, &case.scipy_lm_parameters);
        let se_min = seed
            .std_errors
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        println!(
            "{}: default tolerance: max |θ - θ_scipy| = {d_seed:.2e} (smallest SE {se_min:.2e}), {} iterations",
            case.name, seed.iterations
        );
        assert!(d_seed < 0.05 * se_min, "{}: {d_seed}", case.name);
        // A tight tolerance reaches the optimum the references found.
        let tight = ArmaxOptions {
            tolerance_percent: 1e-12,
            ..ArmaxOptions::default()
        };
        let est = fit(&data, case.orders, &tight).unwrap();
        assert_eq!(est.termination, Termination::Converged, "{}", case.name);
        let d_scipy = max_abs_diff(&est.parameters, &case.scipy_lm_parameters);
        let rel_loss = (est.loss - case.scipy_lm_loss).abs() / case.scipy_lm_loss;
        println!(
            "{}: max |θ - θ_scipy| = {d_scipy:.2e}, relative loss difference {rel_loss:.2e}, {} iterations",
            case.name, est.iterations
        );
        assert!(d_scipy < 1e-6, "{}: {d_scipy}", case.name);
        assert!(rel_loss < 1e-10, "{}: {rel_loss}", case.name);
        if let (Some(p), Some(loss)) = (case.sippy_opt_parameters, case.sippy_opt_loss) {
            let d_sippy = max_abs_diff(&est.parameters, &p);
            println!(
                "{}: max |θ - θ_sippy| = {d_sippy:.2e}, loss {:.12} vs SIPPY {loss:.12}",
                case.name, est.loss
            );
            assert!(d_sippy < 1e-6, "{}: {d_sippy}", case.name);
            assert!(est.loss <= loss * (1.0 + 1e-10), "{}", case.name);
        }
    }
}
