//! The `feeder calc` binary: the done criterion on the default scenario.

use std::process::Command;

fn feeder(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_feeder"))
        .args(args)
        // Run from elsewhere: the default scenario is embedded in the binary.
        .current_dir(std::env::temp_dir())
        .output()
        .expect("run feeder")
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("JSON key {key} missing or not a number: {v}"))
}

fn close(key: &str, ours: f64, seed: f64, rel: f64) {
    assert!(
        ((ours - seed) / seed).abs() <= rel,
        "{key}: {ours} vs {seed} (tolerance {} %)",
        rel * 100.0
    );
}

#[test]
fn calc_json_on_the_default_scenario_meets_the_done_criterion() {
    let out = feeder(&["calc", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
    // Issue 2 "Done when": seed figures to 0.1 %, the corrected Method 2 to 0.5 %.
    close("method1_kn", num(&v, "method1_kn"), 94.31, 1e-3);
    close(
        "method2_literal_kn",
        num(&v, "method2_literal_kn"),
        81.24,
        1e-3,
    );
    close(
        "method2_corrected_kn",
        num(&v, "method2_corrected_kn"),
        86.8,
        5e-3,
    );
    close("design_shear_kn", num(&v, "design_shear_kn"), 93.43, 1e-3);
    close("fe_max_kn", num(&v, "fe_max_kn"), 139.25, 1e-3);
    close(
        "absorbed_power_kw",
        num(&v, "absorbed_power_kw"),
        97.5,
        1e-3,
    );
    close("motor_power_kw", num(&v, "motor_power_kw"), 104.8, 1e-3);
    close(
        "conveyor_resistance_kn",
        num(&v, "conveyor_resistance_kn"),
        45.82,
        1e-3,
    );
    close(
        "site_shear_seed_kn",
        num(&v, "site_shear_seed_kn"),
        90.89,
        1e-3,
    );
    close(
        "site_shear_recomputed_kn",
        num(&v, "site_shear_recomputed_kn"),
        90.89 / 1.0056,
        1e-3,
    );
    let cap = v["capacity"].as_array().expect("capacity list");
    let measured: Vec<f64> = cap
        .iter()
        .map(|c| c["measured_tph"].as_f64().unwrap())
        .collect();
    assert_eq!(measured, [2374.0, 2995.0, 3093.0]);
    for (c, spec) in cap.iter().zip([3022.0, 3786.0, 4275.0]) {
        assert!(c["case"].is_string());
        close(
            "estimate_tph",
            c["estimate_tph"].as_f64().unwrap(),
            spec,
            1e-3,
        );
    }
    assert_eq!(v["selected_chain"], "corrected");
    // Corrected chain keys exist beside the seed chain.
    assert!(num(&v, "design_shear_corrected_kn") > num(&v, "design_shear_kn"));
    assert!(num(&v, "conveyor_resistance_din22101_kn") > 0.0);
}

#[test]
fn seed_literal_flag_selects_the_seed_chain() {
    let out = feeder(&["calc", "--json", "--seed-literal"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["selected_chain"], "seed_literal");
    close(
        "selected design shear",
        num(&v["selected"], "design_shear_kn"),
        93.43,
        1e-3,
    );
}

#[test]
fn calc_table_names_the_built_in_scenario_and_the_seed_values() {
    let out = feeder(&["calc"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("built-in models/cv014.toml"), "{text}");
    for seed in ["94.310", "81.240", "93.430", "139.25", "104.80", "90.890"] {
        assert!(
            text.contains(seed),
            "table lacks the seed figure {seed}:\n{text}"
        );
    }
    assert!(text.contains("3·Bs"));
}

#[test]
fn calc_on_a_bad_file_fails_naming_key_and_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("neg.toml");
    let text = feeder_model::scenario::BUILTINS[1]
        .text
        .replace("length_m = 16.0 ", "length_m = -1.0 ");
    std::fs::write(&path, text).unwrap();
    let out = feeder(&["calc", path.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("feeder.length_m") && err.contains("neg.toml"),
        "{err}"
    );
}
