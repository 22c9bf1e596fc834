//! `feeder startup` from the command line: the report (site figures beside ours, the
//! inconsistency statement), `startup.csv` with the recording columns
//! ([docs/site-data.md](../docs/site-data.md)), `startup.png`; the DEM fidelity runs the
//! coupled feeder DEM (slow, ignored by default); bad options are errors naming the option.
//! The physics asserted: the loaded running current against the motor's data sheet at its
//! shaft load, the steady running power balance from the motor's terminals to the belt with
//! the data sheets' efficiencies, the drive-train kinematics of the recorded speeds, and (DEM
//! fidelity) the coupled DEM's running shear within the seed's analytical band.

use std::process::Command;

fn feeder() -> Command {
    Command::new(env!("CARGO_BIN_EXE_feeder"))
}

#[test]
fn startup_writes_csv_png_and_prints_the_report() {
    let dir = tempfile::tempdir().unwrap();
    let out = feeder()
        .args(["startup", "--drive", "inprocess", "--quiet", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for needle in [
        "loaded running current",
        "empty running current",
        "power factor, loaded",
        "power factor, empty",
        "inrush peak",
        "belt breakaway",
        "time to full speed",
        "hopper shear force",
        "INCONSISTENT",
        "interface energy",
        "wall time",
        "site-level curve",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
    // every row that shows a seed figure beside ours gives their difference: the printed
    // diff % agrees with the printed figures to their printed precision
    let mut rows_checked = 0;
    for row in text.lines() {
        // `… ours seed ±diff …`: the first signed number preceded by two numbers
        let tok: Vec<&str> = row.split_whitespace().collect();
        let num = |w: &str| -> Option<(f64, i32)> {
            let decimals = w.split_once('.').map_or(0, |(_, d)| d.len()) as i32;
            w.parse().ok().map(|x| (x, decimals))
        };
        let Some(k) = (2..tok.len()).find(|&k| {
            (tok[k].starts_with('+') || tok[k].starts_with('-'))
                && num(tok[k]).is_some()
                && num(tok[k - 1]).is_some()
                && num(tok[k - 2]).is_some()
        }) else {
            continue;
        };
        let ((ours, dp_o), (seed, dp_s), (diff, _)) = (
            num(tok[k - 2]).unwrap(),
            num(tok[k - 1]).unwrap(),
            num(tok[k]).unwrap(),
        );
        // half a unit of the last printed digit of each figure, through the ratio, and of
        // the diff's own last digit
        let rounding = 50.0
            * (10f64.powi(-dp_o) / ours.abs() + 10f64.powi(-dp_s) / seed.abs())
            * (ours / seed).abs()
            + 0.006;
        let expect = (ours / seed - 1.0) * 100.0;
        assert!(
            (diff - expect).abs() <= rounding,
            "row {row:?}: diff {diff} % vs {expect:.3} % from its figures"
        );
        rows_checked += 1;
    }
    assert!(
        rows_checked >= 10,
        "{rows_checked} rows with a seed figure in\n{text}"
    );
    // CSV: reference-data §7 columns first, monotonic time, physical values
    let csv = std::fs::read_to_string(dir.path().join("startup.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with("t_s,i_motor_a,v_line_v,n_motor_rpm,v_belt_mps,p_kw,f_shear_kn"),
        "{header}"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() > 1000);
    assert!(rows.windows(2).all(|w| w[1][0] > w[0][0]));
    let col = |name: &str| {
        header
            .split(',')
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name} in {header}"))
    };
    let last = rows.last().unwrap();
    assert!(last[4] > 0.6 && last[4] < 0.70, "belt speed {}", last[4]);
    // kinematics of the drive train at steady running: the belt moves with the pulley
    // surface (91.57:1, Ø 0.820 m, no belt slip on the pulley) and the coupling's slip is
    // 1 − turbine / motor speed, in the 1.5–4 % of a fluid coupling at rated load
    let n_motor = last[col("n_motor_rpm")];
    let n_turbine = last[col("n_turbine_rpm")];
    let v_pulley = n_turbine / 91.57 * std::f64::consts::PI * 0.820 / 60.0;
    assert!(
        (last[4] / v_pulley - 1.0).abs() < 1e-3,
        "belt {} vs pulley {v_pulley} m/s",
        last[4]
    );
    let slip = 1.0 - n_turbine / n_motor;
    assert!(
        (slip - last[col("coupling_slip")]).abs() < 1e-3,
        "slip {slip}"
    );
    assert!((0.015..0.04).contains(&slip), "coupling slip {slip}");
    // power balance at steady running: electrical input × motor efficiency (data sheet
    // 0.950–0.956 between 50 and 100 % load) × coupling (1 − slip) × gearbox 0.97 (seed
    // Table 16) = belt force × belt speed; 1.5 %: the efficiency spread over the load range
    // (0.6 %) plus friction, windage and the belt's residual acceleration
    let p_el_w = last[col("p_kw")] * 1e3;
    let p_belt_w = last[col("f_belt_kn")] * 1e3 * last[4];
    for eta_motor in [0.950, 0.956] {
        let p_chain = p_el_w * eta_motor * (1.0 - slip) * 0.97;
        assert!(
            (p_chain / p_belt_w - 1.0).abs() < 0.015,
            "electrical {p_el_w} W through the chain {p_chain} W vs belt {p_belt_w} W"
        );
    }
    // The running current against the motor's own data sheet at the shaft load it drives
    // (not against the site's 132 A, from which the calibrated shear was back-calculated):
    // I = P_out / (η·√3·V·pf), η 95.6 / 95.5 % and pf 0.83 / 0.86 at 75 / 100 % load
    // (reference-data §8) linear in between. Tolerance: 0.7 % for that interpolation (a
    // parabola through the 50/75/100 % points bends pf by that much at 90 % load) plus 1.2 %,
    // the fitted circuit's largest residual at those points (rated current, 1.1 %).
    let w_m = n_motor * std::f64::consts::PI / 30.0;
    let p_out = last[col("torque_coupling_nm")] * w_m;
    let x = p_out / 110e3;
    assert!((0.75..=1.0).contains(&x), "shaft load {x} of rated");
    let k = (x - 0.75) / 0.25;
    let (eta, pf) = (0.956 - 0.001 * k, 0.83 + 0.03 * k);
    let i_sheet = p_out / (eta * 3f64.sqrt() * last[col("v_line_v")] * pf);
    assert!(
        (last[col("i_motor_a")] / i_sheet - 1.0).abs() < 0.007 + 0.012,
        "running current {} A vs {i_sheet:.1} A from the data sheet at {x:.3} of rated load",
        last[col("i_motor_a")]
    );
    // the running shear is the shipped curve's full-speed level (the DEM-calibrated table)
    let table: toml::Value = toml::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/models/load_surrogate.toml"
        ))
        .unwrap(),
    )
    .unwrap();
    let level = table["dynamic_shear_kn"].as_float().unwrap();
    assert!(
        (last[6] - level).abs() < 0.01 * level,
        "running shear {} vs {level}",
        last[6]
    );
    assert!(dir.path().join("startup_empty.csv").exists());
    // PNG: the signature and a plausible size
    let png = std::fs::read(dir.path().join("startup.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(png.len() > 20_000, "{} bytes", png.len());
}

/// The coupled feeder DEM (fill and settle unless cached in out/dem-<scenario>, then a 9 s
/// start-up: 28 min measured on 2 shared cores with the fill). Slow: run by `tests/run --slow`.
#[test]
#[ignore = "DEM fidelity: minutes of wall time (tests/run --slow)"]
fn dem_fidelity_couples_the_feeder_dem() {
    let dir = tempfile::tempdir().unwrap();
    let t_end = 9.0;
    let out = feeder()
        .args([
            "startup",
            "--fidelity",
            "dem",
            "--drive",
            "inprocess",
            "--quiet",
        ])
        .args(["--t-end", &t_end.to_string(), "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("feeder DEM in process"), "{text}");
    let csv = std::fs::read_to_string(dir.path().join("startup.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let (t, v, f) = (col("t_s"), col("v_belt_mps"), col("f_shear_kn"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    // the window: the last 2 s, with the belt at running speed throughout (≥ 95 % of the
    // zero-slip 0.70 m/s; the drive's slips keep it ≈ 3 % below)
    let win: Vec<&Vec<f64>> = rows.iter().filter(|r| r[t] >= t_end - 2.0).collect();
    assert!(win.len() > 100, "{} rows in the last 2 s", win.len());
    let v_min = win.iter().map(|r| r[v]).fold(f64::INFINITY, f64::min);
    assert!(v_min > 0.95 * 0.70, "belt at {v_min} m/s in the last 2 s");
    // The DEM shear at steady running within the seed's analytical band, Method 2
    // seed-literal 81.24 kN to Method 1 94.31 kN (reference-data §3), widened by twice the
    // scatter of one run's 2-s mean: the calibration runs' 15–18 s means have a block SE of
    // 3.15 kN on average (six runs, docs/calibrate.md), a 1-s block SD of 3.15·√3 = 5.45 kN,
    // so 3.85 kN for 2 s; the fill-to-fill SD (1.87 kN) is inside it.
    let shear = win.iter().map(|r| r[f]).sum::<f64>() / win.len() as f64;
    let widen = 2.0 * 3.15 * 3f64.sqrt() / 2f64.sqrt();
    let (lo, hi) = (81.24 - widen, 94.31 + widen);
    eprintln!("DEM shear over the last 2 s: {shear:.2} kN (band {lo:.2}–{hi:.2} kN)");
    assert!(
        (lo..=hi).contains(&shear),
        "DEM shear {shear:.2} kN over the last 2 s outside {lo:.2}–{hi:.2} kN"
    );
}

/// `--fidelity dem --load-fmu`: the same coupled DEM start-up through FeederLoadDEM.fmu (the
/// Rust `fmi` crate importing it) as with the DEM in process — the FMU wraps the same model
/// and the same cached fill, so the CSVs agree to the last digit. Slow (two 2.5 s DEM runs at
/// G 1e8, ≈ 2 min; the fill is computed once if missing): `tests/run --slow`.
#[test]
#[ignore = "DEM fidelity: minutes of wall time (tests/run --slow)"]
fn dem_through_its_fmu_equals_dem_in_process() {
    let run = |fmu: bool| -> String {
        let dir = tempfile::tempdir().unwrap();
        let mut c = feeder();
        c.args(["startup", "--fidelity", "dem", "--quiet", "--t-end", "2.5"]);
        if fmu {
            c.arg("--load-fmu");
        }
        let out = c.arg("--out").arg(dir.path()).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            out.status.success(),
            "{text}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        if fmu {
            assert!(text.contains("FeederLoadDEM FMU"), "{text}");
        }
        std::fs::read_to_string(dir.path().join("startup.csv")).unwrap()
    };
    let (a, b) = (run(true), run(false));
    assert!(a.lines().count() > 1000);
    assert_eq!(a, b, "FMU and in-process DEM start-ups differ");
}

#[test]
fn bad_options_are_errors_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    for (args, needle) in [
        (vec!["--macro-step=-0.001"], "--macro-step"),
        (vec!["--t-end", "1"], "--t-end"),
        (vec!["--scheme", "newton"], "scheme"),
        (vec!["--drive", "remote"], "drive"),
        (vec!["--check-rejection", "0"], "--check-rejection"),
        (vec!["--check-rejection=-5"], "--check-rejection"),
    ] {
        let out = feeder()
            .args(["startup", "--drive", "inprocess", "--quiet", "--out"])
            .arg(dir.path())
            .args(&args)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        // refused before any run: nothing written
        assert!(!dir.path().join("startup.csv").exists(), "{args:?}");
    }
    // a missing scenario file is named
    let out = feeder()
        .args([
            "startup",
            "/nonexistent/cv.toml",
            "--drive",
            "inprocess",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/cv.toml"));
}

/// `--load-curve`: a constant 60 kN table is what the drive sees (the shear row reads 60 kN),
/// and the running current lies between the no-shear current (resistance alone ≈ the seed's
/// 47 kN empty force → ≈ 62 A, reference-data §8 consistency row) and the site's 132 A at 90.89 kN.
#[test]
fn load_curve_option_replaces_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let curve = dir.path().join("constant_60kn.toml");
    std::fs::write(
        &curve,
        "label = \"constant 60 kN (test)\"\ndynamic_shear_kn = 60.0\nbreakaway_factor = 1.0\n\
         breakaway_speed_mps = 0.02\nspeed_mps = [0.0, 1.0]\naccel_mps2 = [0.0]\n\
         force_kn = [[60.0], [60.0]]\n",
    )
    .unwrap();
    let out = feeder()
        .args([
            "startup",
            "--drive",
            "inprocess",
            "--quiet",
            "--no-site-curve",
        ])
        .arg("--load-curve")
        .arg(&curve)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let first_num = |key: &str| -> f64 {
        let row = text.lines().find(|l| l.contains(key)).unwrap();
        row.split_whitespace()
            .find_map(|w| w.parse().ok())
            .unwrap_or_else(|| panic!("{row}"))
    };
    assert!(
        (first_num("hopper shear force") - 60.0).abs() < 0.01,
        "{text}"
    );
    let i = first_num("loaded running current");
    assert!(i > 65.0 && i < 125.0, "{i} A\n{text}");
    assert!(!text.contains("site-level curve"), "{text}");
    // a missing curve file is named
    let out = feeder()
        .args(["startup", "--drive", "inprocess", "--quiet"])
        .args(["--load-curve", "/nonexistent/curve.toml", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/curve.toml"));
}
