//! Scenario files: the built-ins load, bad input is an error naming the key and the file.

use std::path::{Path, PathBuf};

use feeder_model::scenario::{BUILTINS, Origin, Scenario, ScenarioError};

/// The default scenario text with `from` replaced by `to` (each must occur exactly once).
fn edited(from: &str, to: &str) -> String {
    let text = BUILTINS[1].text;
    assert_eq!(
        text.matches(from).count(),
        1,
        "test setup: {from:?} not unique in cv014.toml"
    );
    text.replace(from, to)
}

/// Write `text` to a temporary scenario file and load it; returns the error text and the path.
fn load_err(text: &str) -> (String, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad_scenario.toml");
    std::fs::write(&path, text).unwrap();
    let err = Scenario::load(&path).expect_err("bad scenario must not load");
    (err.to_string(), path)
}

fn assert_names(err: &str, path: &Path, key: &str) {
    assert!(
        err.contains(&path.display().to_string()),
        "error does not name the file: {err}"
    );
    assert!(err.contains(key), "error does not name `{key}`: {err}");
}

#[test]
fn builtins_load_and_match_the_files_on_disk() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for b in BUILTINS {
        let on_disk = std::fs::read_to_string(root.join(b.file)).unwrap();
        assert_eq!(on_disk, b.text, "{} embedded copy differs", b.file);
        let s = Scenario::load(&root.join(b.file)).unwrap();
        assert!(!s.meta.name.is_empty());
    }
    let s = Scenario::default_builtin().unwrap();
    assert_eq!(s.origin, Origin::Builtin("models/cv014.toml"));
    assert_eq!(s.meta.name, "CV014 after alteration");
}

#[test]
fn typed_values_are_si() {
    let s = Scenario::default_builtin().unwrap();
    let h = s.hopper.as_ref().unwrap();
    assert!((h.half_angle_rad - 30f64.to_radians()).abs() < 1e-15);
    let f = s.feeder.as_ref().unwrap();
    assert!((f.design_capacity_kg_s - 3000.0 / 3.6).abs() < 1e-9);
    assert_eq!(f.inclination_rad, 0.0);
    let site = s.site.as_ref().unwrap();
    assert!((site.printed_startup_power_w.unwrap() - 102_600.0).abs() < 1e-6);
}

#[test]
fn drive_file_resolves_next_to_the_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    std::fs::write(&path, BUILTINS[1].text).unwrap();
    let s = Scenario::load(&path).unwrap();
    assert_eq!(s.drive_file, dir.path().join("drive_110kw.toml"));
    // Default when the key is absent.
    let text = edited("drive_file = \"drive_110kw.toml\"\n", "");
    std::fs::write(&path, text).unwrap();
    assert_eq!(
        Scenario::load(&path).unwrap().drive_file,
        dir.path().join("drive_110kw.toml")
    );
}

#[test]
fn negative_length_names_the_key() {
    let (err, path) = load_err(&edited("length_m = 16.0 ", "length_m = -16.0 "));
    assert_names(&err, &path, "feeder.length_m");
}

#[test]
fn friction_angle_of_90_degrees_or_more_names_the_key() {
    for bad in ["90.0", "95.0"] {
        let (err, path) = load_err(&edited(
            "wall_friction_angle_deg = 46.0",
            &format!("wall_friction_angle_deg = {bad}"),
        ));
        assert_names(&err, &path, "material.wall_friction_angle_deg");
    }
    let (err, path) = load_err(&edited(
        "effective_friction_angle_deg = 57.0",
        "effective_friction_angle_deg = 90.0",
    ));
    assert_names(&err, &path, "material.effective_friction_angle_deg");
}

#[test]
fn efficiency_outside_0_1_names_the_key() {
    for bad in ["0.0", "1.2", "-0.5"] {
        let (err, path) = load_err(&edited(
            "coupling_efficiency = 0.96",
            &format!("coupling_efficiency = {bad}"),
        ));
        assert_names(&err, &path, "design.coupling_efficiency");
    }
}

#[test]
fn missing_field_names_the_key() {
    let (err, path) = load_err(&edited("half_angle_deg = 30.0", ""));
    assert_names(&err, &path, "half_angle_deg");
    assert!(err.contains("missing"), "{err}");
}

#[test]
fn unknown_key_names_the_key() {
    let (err, path) = load_err(&edited("gearbox_efficiency = 0.97 ", "gearbox_eff = 0.97 "));
    assert_names(&err, &path, "gearbox_eff");
    assert!(err.contains("unknown field"), "{err}");
    // An unknown table too.
    let (err, path) = load_err(&format!("{}\n[dme]\nx = 1\n", BUILTINS[1].text));
    assert_names(&err, &path, "dme");
}

#[test]
fn wall_friction_above_internal_friction_is_rejected() {
    let (err, path) = load_err(&edited(
        "wall_friction_angle_deg = 46.0",
        "wall_friction_angle_deg = 60.0",
    ));
    assert_names(&err, &path, "material.wall_friction_angle_deg");
}

#[test]
fn unreadable_file_is_an_io_error() {
    let err = Scenario::load(Path::new("/nonexistent/scenario.toml")).unwrap_err();
    assert!(matches!(err, ScenarioError::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/scenario.toml"));
}
