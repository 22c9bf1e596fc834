//! The drive through `FeederDrive.fmu` (Rust `fmi` crate) and in process agree, and so do the
//! surrogate through `FeederLoadSurrogate.fmu` and in process: the FMUs wrap the same code, so
//! the traces must match to rounding (1e-6 relative here; the acceptance is 1 %). The FMUs are
//! built from the current sources with the fmu crate's packager (`feeder fmu build`) into
//! `target/fmu-test-cosim/`, so the test checks what would be shipped.

use std::path::PathBuf;
use std::sync::OnceLock;

use feeder_cosim::{
    self as cosim, CoSimRun, DriveSetup, FmuDrive, FmuSurrogateLoad, InProcessDrive, MasterOptions,
    SurrogateLoad,
};

fn fmu_dir() -> PathBuf {
    static D: OnceLock<PathBuf> = OnceLock::new();
    D.get_or_init(|| {
        let root = fmu::package::default_workspace_root();
        let dir = fmu::package::target_dir(&root).join("fmu-test-cosim");
        fmu::package::build_all(&root, Some(&dir)).expect("feeder fmu build");
        dir
    })
    .clone()
}

fn setup() -> DriveSetup {
    let mut p = drivetrain::DriveParams::default();
    p.resolve().unwrap();
    DriveSetup {
        params: p,
        resistance_n: 45.82e3,
        load_mass_kg_m: 1190.0,
    }
}

fn opts() -> MasterOptions {
    MasterOptions {
        t_end_s: 7.0,
        ..MasterOptions::default()
    }
}

fn max_rel_diff(a: &CoSimRun, b: &CoSimRun, f: impl Fn(&cosim::CoSimSample) -> f64) -> f64 {
    assert_eq!(a.samples.len(), b.samples.len());
    let scale = a
        .samples
        .iter()
        .map(&f)
        .fold(0.0, |m: f64, x| m.max(x.abs()));
    a.samples
        .iter()
        .zip(&b.samples)
        .map(|(x, y)| (f(x) - f(y)).abs() / scale)
        .fold(0.0, f64::max)
}

#[test]
fn fmu_path_and_in_process_path_agree() {
    let dir = fmu_dir();
    let s = setup();
    let mut d_fmu = FmuDrive::new(&dir.join("FeederDrive.fmu"), &s).unwrap();
    let mut d_in = InProcessDrive::new(&s).unwrap();
    let mut l1 = SurrogateLoad::load(None, true).unwrap();
    let mut l2 = SurrogateLoad::load(None, true).unwrap();
    let a = cosim::run(&mut d_fmu, &mut l1, &opts(), None).unwrap();
    let b = cosim::run(&mut d_in, &mut l2, &opts(), None).unwrap();
    assert!(a.drive.contains("FeederDrive FMU"), "{}", a.drive);
    for (name, d) in [
        ("current", max_rel_diff(&a, &b, |x| x.drive.i_rms_a)),
        ("belt speed", max_rel_diff(&a, &b, |x| x.drive.v_belt_mps)),
        ("shear", max_rel_diff(&a, &b, |x| x.f_load_n)),
        ("power", max_rel_diff(&a, &b, |x| x.drive.p_w)),
    ] {
        assert!(d < 1e-6, "{name}: FMU vs in-process differ by {d:e}");
    }
    // the run did something: belt moving at the end, above 0.6 m/s
    assert!(a.last().drive.v_belt_mps > 0.6);
    // the surrogate through its FMU gives the same coupled run
    let mut d_in = InProcessDrive::new(&s).unwrap();
    let mut l_fmu = FmuSurrogateLoad::new(&dir.join("FeederLoadSurrogate.fmu")).unwrap();
    let c = cosim::run(&mut d_in, &mut l_fmu, &opts(), None).unwrap();
    assert!(max_rel_diff(&b, &c, |x| x.drive.i_rms_a) < 1e-6);
    assert!(max_rel_diff(&b, &c, |x| x.f_load_n) < 1e-6);
}

#[test]
fn a_missing_fmu_is_a_clear_error() {
    let s = setup();
    let e = FmuDrive::new(std::path::Path::new("/nonexistent/FeederDrive.fmu"), &s).unwrap_err();
    assert!(
        e.to_string().contains("/nonexistent/FeederDrive.fmu"),
        "{e}"
    );
}

#[test]
fn step_rejection_through_fmu_states_equals_the_in_process_run() {
    // the site-level table's breakaway drop (23 kN) makes the master undo and repeat steps:
    // through fmi2GetFMUstate / fmi2SetFMUstate on both FMUs, by cloning in process. A state
    // that did not restore exactly (a step applied twice, the acceleration filter not rolled
    // back) would part the two traces.
    let dir = fmu_dir();
    let s = setup();
    let site = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/load_surrogate_site.toml"
    ));
    let o = MasterOptions {
        reject_force_jump_n: Some(500.0),
        ..opts()
    };
    let mut d_fmu = FmuDrive::new(&dir.join("FeederDrive.fmu"), &s).unwrap();
    let mut l_fmu = FmuSurrogateLoad::new(&dir.join("FeederLoadSurrogate.fmu")).unwrap();
    // both FMUs (the surrogate FMU ships the DEM-calibrated table, whose force rises by up
    // to 0.4 kN per 2 ms step: a 100 N threshold splits those steps)
    let fine = MasterOptions {
        reject_force_jump_n: Some(100.0),
        ..opts()
    };
    let a = cosim::run(&mut d_fmu, &mut l_fmu, &fine, None).unwrap();
    let mut d_in = InProcessDrive::new(&s).unwrap();
    let mut l_in = SurrogateLoad::load(None, true).unwrap();
    let b = cosim::run(&mut d_in, &mut l_in, &fine, None).unwrap();
    assert!(a.rejected > 0);
    assert_eq!(a.rejected, b.rejected);
    assert_eq!(a.sub_steps, b.sub_steps);
    assert!(max_rel_diff(&a, &b, |x| x.drive.i_rms_a) < 1e-6);
    assert!(max_rel_diff(&a, &b, |x| x.f_load_n) < 1e-6);
    // the FMU drive with the site table in process: rejections happen, traces still agree
    let mut d_fmu = FmuDrive::new(&dir.join("FeederDrive.fmu"), &s).unwrap();
    let mut d_in = InProcessDrive::new(&s).unwrap();
    let mut l1 = SurrogateLoad::load(Some(site), false).unwrap();
    let mut l2 = SurrogateLoad::load(Some(site), false).unwrap();
    let c = cosim::run(&mut d_fmu, &mut l1, &o, None).unwrap();
    let d = cosim::run(&mut d_in, &mut l2, &o, None).unwrap();
    assert!(c.rejected > 0, "the breakaway drop is rejected");
    assert_eq!(c.rejected, d.rejected);
    assert!(max_rel_diff(&c, &d, |x| x.drive.i_rms_a) < 1e-6);
    assert!(max_rel_diff(&c, &d, |x| x.drive.v_belt_mps) < 1e-6);
}
