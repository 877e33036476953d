//! The half-car against an independent integration (scipy DOP853 at
//! rtol 1e-11 on the analytic profile; `fixtures/make_halfcar.py`).

use datasets::profile::Profile;
use datasets::vehicle::{Drive, HalfCar};

#[test]
fn half_car_matches_scipy_over_a_small_bump() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/halfcar_bump.json"
    ))
    .unwrap();
    let r: serde_json::Value = serde_json::from_str(&text).unwrap();
    let num = |k: &str| r[k].as_f64().unwrap();
    let series = |k: &str| {
        r[k].as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect::<Vec<_>>()
    };
    let (floor, seat) = (series("floor"), series("seat"));
    let car = HalfCar::compact_car();
    let mut p = Profile::flat(-10.0, 30.0, 0.0005);
    p.add_haversine(0.0, num("length_m"), num("height_m"));
    let fs = 4000.0;
    let step = (num("dt_s") * fs).round() as usize;
    let ride =
        Drive::new(&car, &p, num("speed_m_s"), num("front_start_m")).run(fs, seat.len() * step);
    let peak = seat.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (i, (&f, &s)) in floor.iter().zip(&seat).enumerate() {
        let (gf, gs) = (ride.floor[i * step], ride.seat[i * step]);
        assert!((gf - f).abs() < 2e-3 * peak, "floor at {i}: {gf} vs {f}");
        assert!((gs - s).abs() < 2e-3 * peak, "seat at {i}: {gs} vs {s}");
    }
}
