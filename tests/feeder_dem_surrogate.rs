//! The DEM load-surrogate table is readable by the FMU's parser and reproduces
//! the run it was tabulated from.

use feeder_dem::output::Row;
use feeder_dem::{Sample, surrogate};
use fmu::models::load_surrogate::ShearTable;

/// A synthetic start-up: breakaway 120 kN below 0.004 m/s, then f = 60 + 20·v kN on the ramp
/// (0 → 0.7 m/s over 4 s), 74 kN steady.
fn rows() -> Vec<Row> {
    let mut out = vec![];
    let mut t: f64 = 10.0;
    while t < 18.0 {
        let v = ((t - 10.0) / 4.0).clamp(0.0, 1.0) * 0.7;
        let stage = if t < 14.0 { "ramp" } else { "steady" };
        let f = if stage == "steady" {
            74.0
        } else if v < 0.004 {
            120.0
        } else {
            60.0 + 20.0 * v
        };
        out.push(Row {
            s: Sample {
                t_s: t,
                belt_speed_m_s: v,
                shear_belt_n: f * 1e3,
                ..Default::default()
            },
            stage,
            gate_flow_tph: 0.0,
            discharge_flow_tph: 0.0,
            gate_speed_m_s: 0.0,
            gate_density_kg_m3: 0.0,
        });
        t += 0.001;
    }
    out
}

#[test]
fn table_parses_in_the_fmu_and_follows_the_run() {
    let s = surrogate::tabulate(&rows(), 0.7, 4.0);
    assert!((s.dynamic_shear_kn - 74.0).abs() < 1e-9);
    assert!((s.breakaway_factor - 120.0 / 74.0).abs() < 1e-9);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("load_surrogate.toml");
    surrogate::write(&p, &s, "synthetic").unwrap();
    let t = ShearTable::parse(&std::fs::read_to_string(&p).unwrap(), "test").unwrap();
    assert!(t.label.contains("DEM-calibrated"));
    assert_eq!(t.speed_mps.len(), surrogate::SPEED_AXIS_M_S.len());
    for (i, &v) in t.speed_mps.iter().enumerate() {
        let expect = if v < 0.01 {
            120.0
        } else if v >= surrogate::PLATEAU_FROM_FRACTION * 0.7 {
            74.0 // the steady plateau from 92 % of full speed up
        } else {
            60.0 + 20.0 * v // bin means of a linear curve over a symmetric window
        };
        for f in &t.force_n[i] {
            assert!(
                (f / 1e3 - expect).abs() < 0.05,
                "v {v}: {f} N vs {expect} kN"
            );
        }
    }
}
