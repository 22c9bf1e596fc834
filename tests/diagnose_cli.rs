//! `feeder diagnose` end to end: CSV + sidecar in, report, JSON of the issue's shape and a
//! PNG out; bad input gives an error naming the line and column; the seed's site data.

use std::process::Command;

use feeder::diagnose_cli as cli;
use feeder_diagnose::generate;

fn feeder() -> Command {
    Command::new(env!("CARGO_BIN_EXE_feeder"))
}

#[test]
fn json_has_the_issue_shape_and_plot_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let model = cli::load_model(None).unwrap();
    let case = generate::cases()
        .into_iter()
        .find(|c| c.name == "control_empty")
        .unwrap();
    let rec = generate::generate(&model, &case).unwrap();
    let csv = dir.path().join("rec.csv");
    std::fs::write(&csv, rec.to_csv()).unwrap();
    // sidecar: instrument only (switch-on and mode left to the diagnosis)
    std::fs::write(
        dir.path().join("rec.toml"),
        "device = \"clamp\"\naveraging = \"rms\"\n",
    )
    .unwrap();
    let json = dir.path().join("out.json");
    let png = dir.path().join("out.png");
    let out = feeder()
        .args([
            "diagnose",
            csv.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ])
        .args(["--plot", png.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("Calibrated machine"), "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "switch_on_s",
        "mode",
        "rms_before_a",
        "rms_after_a",
        "calibrated",
        "findings",
        "unexplained",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["mode"], "empty");
    assert!(v["findings"].as_array().unwrap().is_empty());
    assert!((v["switch_on_s"].as_f64().unwrap() - case.switch_on_s).abs() < 0.02);
    let png_bytes = std::fs::read(&png).unwrap();
    assert_eq!(&png_bytes[1..4], b"PNG");
}

#[test]
fn bad_recording_names_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("bad.csv");
    std::fs::write(&csv, "t_s,i_motor_a\n0,1\n0.1,\n0.2,3\n").unwrap();
    let out = feeder()
        .args(["diagnose", csv.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 3") && err.contains("i_motor_a"), "{err}");
    std::fs::write(&csv, "t_s,v_line_v\n0,1\n0.1,2\n").unwrap();
    let out = feeder()
        .args(["diagnose", csv.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("i_motor_a"));
}

/// The seed's site figures through the model: what the constant cos φ = 0.85 leaves out.
#[test]
fn seed_site_data_shows_the_light_load_power_factor() {
    let model = cli::load_model(None).unwrap();
    let fig = feeder_diagnose::site::SiteFigures::read(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/recordings/seed_site.toml"
    )))
    .unwrap();
    let c = feeder_diagnose::site::check(&model, &fig).unwrap();
    // the seed's own formula, recomputed: √3·525·45·0.85 = 34.78 kW (reference-data §4)
    assert!(
        (c.seed_formula_kw[1] - 34.78).abs() < 0.01,
        "{:?}",
        c.seed_formula_kw
    );
    // no-load current of the data-sheet motor: 0.25–0.35 × 147 A (reference-data §8)
    assert!(c.no_load_current_a > 0.25 * 147.0 && c.no_load_current_a < 0.35 * 147.0 + 2.0);
    // at 45 A the power factor is far below 0.85 for every no-load current in that range
    for m in &c.magnetizing_range {
        assert!(m.empty.power_factor < 0.75, "{m:?}");
        // so the empty power is well below the seed's 34.98 kW and so is the resistance
        assert!(m.empty.power_kw < 0.7 * 34.98, "{m:?}");
        assert!(m.empty.force_kn < 0.7 * 47.01, "{m:?}");
        assert!(m.shear_kn > 90.89, "{m:?}");
    }
    // with the seed's 47.01 kN empty resistance the motor would draw clearly more than 45 A
    assert!(c.current_at_seed_empty_force_a > 50.0);
    // near rated load 0.85 is about right: within 0.05 of the model's power factor
    assert!((c.startup.power_factor - 0.85).abs() < 0.05);
    let text = feeder_diagnose::site::report(&c);
    assert!(
        text.contains("magnetizing") && text.contains("power factor"),
        "{text}"
    );
}
