//! `feeder startup` from the command line: the report (site figures beside ours, the
//! inconsistency statement), `startup.csv` with the SPEC §7 columns, `startup.png`; the DEM
//! fidelity runs the coupled feeder DEM (slow, ignored by default); bad options are errors
//! naming the option.
//! Targets from issue 7 / SPEC §4: loaded current within ± 5 % of 132 A without tuning.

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
        "132.00",
        "45.000",
        "90.890",
        "INCONSISTENT",
        "interface energy",
        "wall time",
        "site-level curve",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
    // the loaded running current row: ours, 132.00, diff within ± 5 %
    let row = text
        .lines()
        .find(|l| l.contains("loaded running current"))
        .unwrap();
    let nums: Vec<f64> = row
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    assert!(nums.len() >= 3, "{row}");
    assert_eq!(nums[1], 132.0);
    assert!((nums[0] / 132.0 - 1.0).abs() < 0.05, "{row}");
    // CSV: SPEC §7 columns first, monotonic time, physical values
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
    let last = rows.last().unwrap();
    assert!(last[4] > 0.6 && last[4] < 0.70, "belt speed {}", last[4]);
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

/// The coupled feeder DEM (minutes: fill and settle, then the start-up). Slow: run by
/// `tests/run --slow`.
#[test]
#[ignore = "DEM fidelity: minutes of wall time (tests/run --slow)"]
fn dem_fidelity_couples_the_feeder_dem() {
    let dir = tempfile::tempdir().unwrap();
    let out = feeder()
        .args([
            "startup",
            "--fidelity",
            "dem",
            "--drive",
            "inprocess",
            "--quiet",
        ])
        .args(["--t-end", "8", "--out"])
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
    // the belt moved against a DEM shear of the right order (tens of kN), energy consistent
    let csv = std::fs::read_to_string(dir.path().join("startup.csv")).unwrap();
    let last: Vec<f64> = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(last[4] > 0.3, "belt speed {}", last[4]);
    assert!(last[6] > 10.0 && last[6] < 300.0, "shear {} kN", last[6]);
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
/// 47 kN empty force → ≈ 62 A, SPEC §8 consistency row) and the site's 132 A at 90.89 kN.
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
