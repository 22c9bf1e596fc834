//! `FeederStartup.ssp`: the coupled feeder as an SSP 1.0 package that a system tool opens as
//! it is — `FeederDrive.fmu` and `FeederLoadSurrogate.fmu` (FMI 2.0), belt speed → belt load
//! → hopper shear force → drive, and one parameter set per start-up that `feeder startup`
//! runs: the full hopper of every built-in scenario with a feeder, and the empty belt of the
//! default scenario.
//!
//! The parameter values are the ones `feeder startup` uses ([`crate::startup::setups`]):
//! every real parameter of the scenario's drive file as the drive's variable table reads it,
//! the conveyor resistance (DIN 22101, or the scenario's override) and the load mass on the
//! belt; the belt load's `scale` is 1 with material and 0 for the empty belt. The belt-load
//! curve is the one table the surrogate FMU ships (the DEM-calibrated CV014 after-alteration
//! curve), so the CV013 before-alteration set differs from CV014 only where its scenario
//! does; CV404 has no feeder or drive in the case study and gets no set.
//!
//! `FeederStartupDEM.ssp` couples the same drive to `FeederLoadDEM.fmu`, the feeder DEM with
//! its settled fill, with the full-hopper set of the scenario that archive ships.

use std::path::{Path, PathBuf};

use fmu::CoSimModel;
use fmu::models::{DriveModel, LoadSurrogate, belt_load};
use fmu::ssp::{Component, Connection, Parameter, ParameterSet, System};
use fmu::variable::{Access, Causality};

use crate::startup;
use feeder_cosim::DriveSetup;
use feeder_model::scenario::Scenario;

/// Package (and system) name.
pub const SSP_NAME: &str = "FeederStartup";
/// Element name of the drive.
pub const DRIVE: &str = "drive";
/// Element name of the belt load.
pub const LOAD: &str = "load";
/// The drive's outputs shown as connectors (what an engineer plots): an importer records
/// connectors.
const DRIVE_OUTPUTS: [&str; 9] = [
    "belt_speed_mps",
    "motor_current_rms_a",
    "motor_current_cycle_rms_a",
    "inrush_peak_current_a",
    "terminal_line_voltage_v",
    "power_w",
    "motor_speed_rpm",
    "coupling_fill",
    "belt_stuck",
];

/// Errors of the SSP packaging.
#[derive(Debug, thiserror::Error)]
pub enum SspError {
    /// The FMI layer refused the system or could not write it.
    #[error(transparent)]
    Fmu(#[from] fmu::Error),
    /// A scenario's drive setup failed.
    #[error(transparent)]
    Startup(#[from] startup::StartupError),
    /// A scenario did not load.
    #[error(transparent)]
    Scenario(#[from] feeder_model::scenario::ScenarioError),
}

/// Every real parameter of the drive's variable table at `setup`'s drive parameters, with the
/// setup's load mass, and the conveyor resistance input.
pub fn drive_parameters(setup: &DriveSetup) -> Vec<Parameter> {
    let mut p = setup.params.clone();
    p.conveyor.load_mass_kg_m = setup.load_mass_kg_m;
    let model = DriveModel::from_params(p);
    let mut out: Vec<Parameter> = <DriveModel as CoSimModel>::variables()
        .into_iter()
        .filter(|v| v.causality == Causality::Parameter)
        .filter_map(|v| match &v.access {
            Access::Real { get, .. } => Some(Parameter {
                component: DRIVE,
                variable: v.name,
                value: get(&model),
            }),
            _ => None,
        })
        .collect();
    out.push(Parameter {
        component: DRIVE,
        variable: "load_resistance_n",
        value: setup.resistance_n,
    });
    out
}

fn load_scale(scale: f64) -> Parameter {
    Parameter {
        component: LOAD,
        variable: "scale",
        value: scale,
    }
}

fn stem(sc: &Scenario) -> String {
    let f = sc.file();
    Path::new(&f)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or(f)
}

/// The parameter sets (the default scenario's full hopper first) and, for each built-in
/// scenario without one, why not.
pub fn parameter_sets() -> Result<(Vec<ParameterSet>, Vec<String>), SspError> {
    let default = Scenario::default_builtin()?;
    let mut scenarios = vec![default.clone()];
    scenarios.extend(
        Scenario::builtins()?
            .into_iter()
            .filter(|s| s.file() != default.file()),
    );
    let mut sets = Vec::new();
    let mut skipped = Vec::new();
    for sc in &scenarios {
        let s = match startup::setups(sc) {
            Ok(s) => s,
            Err(e) => {
                skipped.push(format!("{}: {e}", sc.file()));
                continue;
            }
        };
        let name = stem(sc);
        let mut full = drive_parameters(&s.loaded);
        full.push(load_scale(1.0));
        sets.push(ParameterSet {
            name: format!("{name}_full_hopper"),
            description: format!(
                "{}: full-hopper start-up as `feeder startup {}` runs it; drive {}, conveyor \
                 resistance {:.0} N ({}), load on the belt {} kg/m",
                sc.meta.name,
                sc.file(),
                s.params_file,
                s.loaded.resistance_n,
                s.resistance_source,
                s.loaded.load_mass_kg_m
            ),
            parameters: full,
        });
        if sc.file() == default.file() {
            let mut empty = drive_parameters(&s.empty);
            empty.push(load_scale(0.0));
            sets.push(ParameterSet {
                name: format!("{name}_empty_belt"),
                description: format!(
                    "{}: empty-belt start (no material, no hopper shear), DIN 22101 empty-belt \
                     resistance {:.0} N, as the empty run of `feeder startup`",
                    sc.meta.name, s.empty.resistance_n
                ),
                parameters: empty,
            });
        }
    }
    Ok((sets, skipped))
}

/// The drive component of `FeederDrive.fmu` in `fmu_dir`.
fn drive_component(fmu_dir: &Path) -> Result<Component, SspError> {
    Ok(Component::of::<DriveModel>(
        DRIVE,
        fmu_dir.join("FeederDrive.fmu"),
        &[&["belt_shear_force_n"][..], &DRIVE_OUTPUTS[..]].concat(),
    )?)
}

/// Belt speed drive → load, shear force load → drive.
fn connections() -> Vec<Connection> {
    vec![
        Connection {
            from: (DRIVE, "belt_speed_mps"),
            to: (LOAD, belt_load::BELT_SPEED),
        },
        Connection {
            from: (LOAD, belt_load::SHEAR_FORCE),
            to: (DRIVE, "belt_shear_force_n"),
        },
    ]
}

/// The system with the archives of `fmu_dir`.
pub fn system(fmu_dir: &Path) -> Result<(System, Vec<String>), SspError> {
    let load = Component::of::<LoadSurrogate>(
        LOAD,
        fmu_dir.join("FeederLoadSurrogate.fmu"),
        &belt_load::CONNECTORS,
    )?;
    let (parameter_sets, skipped) = parameter_sets()?;
    Ok((
        System {
            name: SSP_NAME,
            description: "Belt feeder start-up under a full hopper: 110 kW drive (induction \
                          motor, fluid coupling, gearbox, pulley, belt) coupled to the \
                          DEM-calibrated belt load"
                .into(),
            components: vec![drive_component(fmu_dir)?, load],
            connections: connections(),
            parameter_sets,
            stop_time_s: startup::StartupOptions::default().master.t_end_s,
        },
        skipped,
    ))
}

/// Package name of the drive coupled to the feeder DEM.
pub const SSP_DEM_NAME: &str = "FeederStartupDEM";

/// The drive coupled to the feeder DEM itself: `FeederDrive.fmu` of `fmu_dir` and the
/// `FeederLoadDEM.fmu` archive `dem_fmu` (its variable table read from the archive), with
/// one parameter set, the full hopper of `scenario` — the scenario the DEM archive ships.
pub fn dem_system(fmu_dir: &Path, dem_fmu: &Path, scenario: &Scenario) -> Result<System, SspError> {
    let load = Component::from_archive(LOAD, dem_fmu.to_path_buf(), &belt_load::CONNECTORS)?;
    let s = startup::setups(scenario)?;
    let name = stem(scenario);
    Ok(System {
        name: SSP_DEM_NAME,
        description: "Belt feeder start-up under a full hopper: 110 kW drive coupled to the \
                      feeder DEM (the settled fill shipped in FeederLoadDEM.fmu)"
            .into(),
        components: vec![drive_component(fmu_dir)?, load],
        connections: connections(),
        parameter_sets: vec![ParameterSet {
            name: format!("{name}_full_hopper"),
            description: format!(
                "{}: full-hopper start-up on the feeder DEM, as `feeder startup --fidelity dem \
                 {}` runs it; drive {}, conveyor resistance {:.0} N ({})",
                scenario.meta.name,
                scenario.file(),
                s.params_file,
                s.loaded.resistance_n,
                s.resistance_source
            ),
            parameters: drive_parameters(&s.loaded),
        }],
        stop_time_s: startup::StartupOptions::default().master.t_end_s,
    })
}

/// Writes `<out_dir>/FeederStartupDEM.ssp` ([`dem_system`]). Returns its path.
pub fn write_dem(
    fmu_dir: &Path,
    dem_fmu: &Path,
    scenario: &Scenario,
    out_dir: &Path,
) -> Result<PathBuf, SspError> {
    Ok(fmu::ssp::write_ssp(
        &dem_system(fmu_dir, dem_fmu, scenario)?,
        out_dir,
    )?)
}

/// Writes `<out_dir>/FeederStartup.ssp` from the archives in `fmu_dir`. Returns its path and
/// the scenarios without a parameter set (with the reason).
pub fn write(fmu_dir: &Path, out_dir: &Path) -> Result<(PathBuf, Vec<String>), SspError> {
    let (sys, skipped) = system(fmu_dir)?;
    Ok((fmu::ssp::write_ssp(&sys, out_dir)?, skipped))
}
