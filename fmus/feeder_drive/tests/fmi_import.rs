//! The Rust `fmi` crate (0.8) imports `FeederDrive.fmu` and steps it — the way the project's
//! co-simulation master loads the drive. The archive is written from the library
//! cargo just built for this test (same packager as `feeder fmu build`), and the FMU's
//! trace must equal the drivetrain stepped in process with the same inputs.

use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common};
use fmi::traits::FmiImport;

/// Site horizontal shear force [N] (reference-data §4) and calculated resistance (reference-data §3).
const SHEAR_N: f64 = 90.89e3;
const RESISTANCE_N: f64 = 45.82e3;

fn write_fmu(dir: &Path, name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> → target/<profile>, where cargo put libfeeder_drive.so
    let lib_dir = exe.parent().and_then(Path::parent).expect("target dir");
    let t = fmu::package::targets()
        .into_iter()
        .find(|t| t.file_name == name)
        .expect("FeederDrive target");
    let models = fmu::package::default_workspace_root().join("models");
    fmu::package::write_fmu(&t, lib_dir, &models, dir).expect("write FeederDrive.fmu")
}

#[test]
fn fmi_crate_imports_and_steps_feeder_drive() {
    let tmp = tempfile::tempdir().unwrap();
    let path = write_fmu(tmp.path(), "FeederDrive.fmu");
    let import = fmi::import::from_path::<Fmi2Import>(&path).expect("fmi crate loads the FMU");
    let md = import.model_description();
    let vr = |n: &str| md.model_variable_by_name(n).expect(n).value_reference;
    let (shear, res, current, belt, pf) = (
        vr("belt_shear_force_n"),
        vr("load_resistance_n"),
        vr("motor_current_rms_a"),
        vr("belt_speed_mps"),
        vr("power_factor"),
    );
    let mut inst = import
        .instantiate_cs("drive", false, true)
        .expect("instantiate");
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();

    // the same drive in process
    let params = fmu::models::drive::builtin_params().unwrap();
    let mut drive = drivetrain::Drive::new(&params).unwrap();
    drive
        .set_inputs(&drivetrain::Inputs {
            shear_force_n: Some(SHEAR_N),
            resistance_n: Some(RESISTANCE_N),
            voltage_scale: 1.0,
            contactor_closed: true,
        })
        .unwrap();

    let h = 2e-3;
    let n = 4000; // 8 s: DOL start, coupling fill, belt acceleration, steady running
    let mut out = [0.0; 3];
    for k in 0..n {
        inst.set_real(&[shear, res], &[SHEAR_N, RESISTANCE_N])
            .unwrap();
        inst.do_step(k as f64 * h, h, true).expect("do_step");
        drive.step(h).unwrap();
        if k % 250 == 249 {
            inst.get_real(&[current, belt, pf], &mut out).unwrap();
            let o = drive.outputs();
            for (fmu_v, own) in out.iter().zip([o.i_rms_a, o.v_belt_mps, o.power_factor]) {
                assert!(
                    (fmu_v - own).abs() <= 1e-9 * own.abs().max(1.0),
                    "t = {:.3} s: FMU {fmu_v} vs drivetrain {own}",
                    (k + 1) as f64 * h
                );
            }
        }
    }
    inst.get_real(&[current, belt, pf], &mut out).unwrap();
    let [i_a, v_mps, _] = out;
    // physics at the end of the run: the belt runs near its nominal 0.70 m/s (motor slip and
    // coupling slip keep it a few per cent below), the current is that of ≈ 0.9 × rated
    // torque — the site read 132 A (reference-data §4, §8)
    assert!((0.63..=0.71).contains(&v_mps), "belt speed {v_mps}");
    assert!((i_a - 132.0).abs() < 0.1 * 132.0, "current {i_a}");
    inst.terminate().unwrap();
}

#[test]
fn fmi_crate_refuses_a_wrong_step() {
    let tmp = tempfile::tempdir().unwrap();
    let path = write_fmu(tmp.path(), "FeederDrive.fmu");
    let import = fmi::import::from_path::<Fmi2Import>(&path).unwrap();
    let mut inst = import.instantiate_cs("drive", false, false).unwrap();
    // doStep before initialization is an error, not a crash
    assert!(inst.do_step(0.0, 1e-3, true).is_err());
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    assert!(inst.do_step(0.0, -1e-3, true).is_err());
    assert!(inst.do_step(0.0, 1e-3, true).is_ok());
}
