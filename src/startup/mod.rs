//! `feeder startup`: the start-up current prediction — the drive coupled step by step to the
//! belt load ([`feeder_cosim`]), a full-hopper start and an empty-belt run, the figures the
//! site gives beside ours with the difference, the physical inconsistencies of the site
//! figures, `startup.csv` and `startup.png`.
//!
//! Timeline of the full-hopper run (t = 0 is the switch-on; the DEM fill and settle, when
//! the DEM load is coupled, happens before and is cached): direct-on-line inrush → the
//! delay chamber of the fluid coupling fills the working circuit while the belt is held by
//! the static shear → breakaway → acceleration to full speed → steady flow.

use crate::drive::{
    SITE_EMPTY_CURRENT_A, SITE_EMPTY_FORCE_N, SITE_LOADED_CURRENT_A, SITE_SHEAR_N,
    load_drive_params, resistance_for_current,
};
use crate::plot;
use drivetrain::{DriveParams, LoadSpec, steady_running};
use feeder_cosim::{
    self as cosim, BeltLoad, CoSimError, CoSimRun, CoSimSample, ConstantLoad, DriveSetup,
    DriveSide, Extrapolation, FmuDrive, FmuSurrogateLoad, InProcessDrive, MasterOptions, Scheme,
    SurrogateLoad,
};
use feeder_model::report::{Row, Section, Table};
use feeder_model::scenario::{Origin, Scenario};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

mod cli;
mod fmus;
mod output;
mod report;
mod run;

pub use cli::*;
pub use fmus::*;
pub use output::*;
pub use report::*;
pub use run::*;

/// Site power factor assumed by the seed (9.4) for both readings.
pub const SITE_POWER_FACTOR: f64 = 0.85;
/// Seed 10.4: full speed 4 s after the belt starts.
pub const SEED_FULL_SPEED_S: f64 = 4.0;
/// Surrogate table file in `models/`.
pub const SURROGATE_FILE: &str = "load_surrogate.toml";

/// The site-level load curve (Roberts/AS 3774 Method 2 shape at the site's back-calculated
/// 90.89 kN), next to [`SURROGATE_FILE`]: run beside the DEM-calibrated default when it
/// exists, as a check of the drive alone (the load is the site's by construction).
pub const SITE_CURVE_FILE: &str = "load_surrogate_site.toml";

/// Errors of `feeder startup`.
#[derive(Debug, thiserror::Error)]
pub enum StartupError {
    /// Scenario or drive-parameter problem.
    #[error(transparent)]
    Drive(#[from] crate::drive::DriveCmdError),
    /// Analytic calculation problem.
    #[error(transparent)]
    Calc(#[from] feeder_model::calc::CalcError),
    /// Co-simulation problem.
    #[error(transparent)]
    CoSim(#[from] CoSimError),
    /// The requested fidelity or path is not available.
    #[error("{0}")]
    Unavailable(String),
    /// File output problem.
    #[error("{file}: {message}")]
    Output {
        /// File.
        file: String,
        /// Cause.
        message: String,
    },
}

/// Result alias.
pub type Result<T> = std::result::Result<T, StartupError>;

/// Belt-load fidelity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Fidelity {
    /// The DEM-calibrated load curve `models/load_surrogate.toml` (seconds).
    #[default]
    Surrogate,
    /// The coupled feeder DEM (`feeder_dem`), filled hopper cached.
    Dem,
}

impl std::str::FromStr for Fidelity {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "surrogate" => Ok(Fidelity::Surrogate),
            "dem" => Ok(Fidelity::Dem),
            _ => Err(format!("unknown fidelity {s:?} (surrogate | dem)")),
        }
    }
}

/// Which drive implementation the master steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DriveChoice {
    /// `FeederDrive.fmu` if it exists or can be built, else in process with a warning.
    #[default]
    Auto,
    /// `FeederDrive.fmu` through the Rust `fmi` crate (error if unavailable).
    Fmu,
    /// `drivetrain::Drive` in process.
    InProcess,
}

impl std::str::FromStr for DriveChoice {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "auto" => Ok(DriveChoice::Auto),
            "fmu" => Ok(DriveChoice::Fmu),
            "inprocess" | "in-process" => Ok(DriveChoice::InProcess),
            _ => Err(format!("unknown drive {s:?} (auto | fmu | inprocess)")),
        }
    }
}

/// Options of `feeder startup`.
#[derive(Debug, Clone)]
pub struct StartupOptions {
    /// Belt-load fidelity.
    pub fidelity: Fidelity,
    /// Drive implementation.
    pub drive: DriveChoice,
    /// Step the load through its FMU instead of in process (`FeederLoadSurrogate.fmu`, or with
    /// `--fidelity dem` `FeederLoadDEM.fmu` of the scenario).
    pub load_fmu: bool,
    /// Load curve table for the surrogate (default: `load_surrogate.toml` next to the
    /// scenario, or the built-in one).
    pub load_curve: Option<PathBuf>,
    /// With the surrogate, also run the full hopper on the site-level curve
    /// ([`SITE_CURVE_FILE`]) when it exists and is not the curve in use (a drive check).
    pub compare_site_curve: bool,
    /// Folder of the .fmu files (default `<workspace>/target/fmu`).
    pub fmu_dir: Option<PathBuf>,
    /// Master settings of the full-hopper run (`t_end_s` is its length).
    pub master: MasterOptions,
    /// Length of the empty-belt run [s].
    pub empty_t_end_s: f64,
    /// Also run with half the macro step and report the change.
    pub check_step: bool,
    /// Also run the full hopper with step rejection at force jumps above this [N] and
    /// report the change against the fixed step ([`RejectionCheck`]).
    pub check_rejection_n: Option<f64>,
    /// Show a progress bar (stderr, only on a terminal).
    pub progress: bool,
}

impl Default for StartupOptions {
    fn default() -> Self {
        StartupOptions {
            fidelity: Fidelity::Surrogate,
            drive: DriveChoice::Auto,
            load_fmu: false,
            load_curve: None,
            compare_site_curve: true,
            fmu_dir: None,
            master: MasterOptions {
                t_end_s: 15.0,
                ..MasterOptions::default()
            },
            empty_t_end_s: 8.0,
            check_step: false,
            check_rejection_n: None,
            progress: true,
        }
    }
}

/// Figures of one run.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RunFigures {
    /// Largest instantaneous phase current [A].
    pub inrush_peak_instant_a: f64,
    /// Largest one-cycle RMS current [A].
    pub inrush_peak_rms_a: f64,
    /// Inrush duration: time from switch-on until the one-cycle RMS falls below 2 × I_N [s].
    pub inrush_duration_s: Option<f64>,
    /// Belt breakaway (first movement) [s].
    pub breakaway_s: Option<f64>,
    /// Belt at 95 % of the nominal speed [s].
    pub full_speed_s: Option<f64>,
    /// Largest shear force the load gave (breakaway) [N].
    pub shear_peak_n: f64,
    /// Mean over the last 2 s of the run:
    /// RMS current [A].
    pub current_a: f64,
    /// Power factor.
    pub power_factor: f64,
    /// Active power [W].
    pub power_w: f64,
    /// Shear force acting [N].
    pub shear_n: f64,
    /// Belt speed [m/s].
    pub belt_speed_mps: f64,
    /// Motor speed [rpm].
    pub motor_rpm: f64,
    /// Interface energy balance (drive-side shear work − load-side work) / load-side work.
    pub interface_energy_error: Option<f64>,
    /// Drive's own energy-balance residual / electrical energy in.
    pub drive_energy_residual: f64,
}

/// Figures of a run (`rated_current_a` for the inrush duration, `v_nom` for full speed).
pub fn figures(run: &CoSimRun, rated_current_a: f64, v_nom_mps: f64) -> RunFigures {
    let s = &run.samples;
    let (mut i_max, mut t_imax) = (0.0, 0.0);
    for x in s {
        if x.drive.i_rms_cycle_a > i_max {
            i_max = x.drive.i_rms_cycle_a;
            t_imax = x.t_s;
        }
    }
    let last = run.last();
    let t_end = last.t_s;
    let tail: Vec<&CoSimSample> = s.iter().filter(|x| x.t_s >= t_end - 2.0).collect();
    let mean = |f: &dyn Fn(&CoSimSample) -> f64| {
        tail.iter().map(|x| f(x)).sum::<f64>() / tail.len().max(1) as f64
    };
    RunFigures {
        inrush_peak_instant_a: last.drive.i_peak_a,
        inrush_peak_rms_a: i_max,
        inrush_duration_s: s
            .iter()
            .find(|x| x.t_s > t_imax && x.drive.i_rms_cycle_a < 2.0 * rated_current_a)
            .map(|x| x.t_s),
        breakaway_s: s
            .iter()
            .find(|x| !x.drive.stuck && x.drive.v_belt_mps > 1e-4)
            .map(|x| x.t_s),
        full_speed_s: s
            .iter()
            .find(|x| x.drive.v_belt_mps >= 0.95 * v_nom_mps)
            .map(|x| x.t_s),
        shear_peak_n: s.iter().map(|x| x.f_load_n).fold(0.0, f64::max),
        current_a: mean(&|x| x.drive.i_rms_a),
        power_factor: mean(&|x| x.drive.power_factor),
        power_w: mean(&|x| x.drive.p_w),
        shear_n: mean(&|x| x.drive.f_shear_acting_n),
        belt_speed_mps: mean(&|x| x.drive.v_belt_mps),
        motor_rpm: mean(&|x| x.drive.n_motor_rpm),
        interface_energy_error: run.interface_energy_error(),
        drive_energy_residual: last.drive.e_balance_j / last.drive.e_in_j.max(1e-9),
    }
}

/// Change of the figures on halving the macro step.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StepCheck {
    /// Macro step of the reference run [s].
    pub macro_step_s: f64,
    /// Figures at h/2 (full hopper).
    pub loaded_half: RunFigures,
    /// Figures at h/2 (empty belt).
    pub empty_half: RunFigures,
}

/// The full hopper again with step rejection ([`MasterOptions::reject_force_jump_n`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RejectionCheck {
    /// Force jump that rejects a step [N].
    pub force_jump_n: f64,
    /// Figures of that run.
    pub loaded: RunFigures,
    /// Steps taken, steps rejected, shortest step [s].
    pub sub_steps: usize,
    /// See `sub_steps`.
    pub rejected: usize,
    /// See `sub_steps`.
    pub smallest_step_s: f64,
}

/// Site-figure consistency checks (reference-data §4, §8).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Consistency {
    /// Motor no-load (magnetizing) current of the fitted circuit [A].
    pub no_load_current_a: f64,
    /// Steady current with the seed's empty-running force 47.01 kN, empty belt [A].
    pub current_at_seed_empty_force_a: Option<f64>,
    /// Power factor there.
    pub pf_at_seed_empty_force: Option<f64>,
    /// Empty resistance that would give 45 A (None if 45 A ≤ the no-load current) [N].
    pub resistance_for_45a_n: Option<f64>,
    /// Active power at 45 A with the model's power factor at that load [W].
    pub power_at_45a_w: Option<f64>,
    /// Steady current with the site's start-up total force 137.91 kN [A].
    pub current_at_site_total_force_a: Option<f64>,
}

/// Everything `feeder startup` computed.
#[derive(Debug, Clone)]
pub struct StartupReport {
    /// Scenario name.
    pub scenario_file: String,
    /// Drive parameters file.
    pub params_file: String,
    /// The drive parameters (fitted).
    pub params: DriveParams,
    /// Conveyor resistance of the full-hopper run [N] and its source.
    pub resistance_n: f64,
    /// Where it came from.
    pub resistance_source: String,
    /// DIN 22101 empty-belt resistance used for the empty run [N].
    pub empty_resistance_n: f64,
    /// Full-hopper run.
    pub loaded: CoSimRun,
    /// Empty-belt run.
    pub empty: CoSimRun,
    /// Its figures.
    pub loaded_fig: RunFigures,
    /// Its figures.
    pub empty_fig: RunFigures,
    /// Cross-check against the in-process drive (FMU path only): largest relative
    /// difference of the steady current, and of the inrush RMS peak.
    pub fmu_vs_inprocess: Option<(f64, f64)>,
    /// Step-halving check.
    pub step_check: Option<StepCheck>,
    /// With `check_rejection_n`: the full hopper with step rejection.
    pub rejection_check: Option<RejectionCheck>,
    /// The full hopper on the site-level load curve (drive check): its file and figures.
    pub site_curve: Option<(String, RunFigures)>,
    /// Site-figure consistency.
    pub consistency: Consistency,
    /// Warnings for the user.
    pub warnings: Vec<String>,
    /// Wall time of the whole command [s].
    pub wall_s: f64,
    /// Belt-load fidelity used.
    pub fidelity: Fidelity,
}

/// The drive configuration of a scenario's two runs.
#[derive(Debug, Clone)]
pub struct Setups {
    /// Where the drive parameters (`loaded.params`, `empty.params`) were read.
    pub params_file: String,
    /// Full hopper: the conveyor resistance of the scenario, the drive file's load mass.
    pub loaded: DriveSetup,
    /// Empty belt: the DIN 22101 empty-belt resistance, no material.
    pub empty: DriveSetup,
    /// Where the loaded resistance comes from.
    pub resistance_source: String,
}

/// The drive setups `feeder startup` runs for scenario `sc` (also the values of the SSP
/// parameter sets, [`crate::ssp`]).
pub fn setups(sc: &Scenario) -> Result<Setups> {
    let (params, params_file) = load_drive_params(sc)?;
    let calc = feeder_model::calc::conveyor_resistance(sc)?;
    let resistance_source = match &calc.override_source {
        Some(s) => format!("scenario [resistance] override: {s}"),
        None => "scenario DIN 22101 resistances".into(),
    };
    Ok(Setups {
        loaded: DriveSetup {
            params: params.clone(),
            resistance_n: calc.used_n,
            load_mass_kg_m: params.conveyor.load_mass_kg_m,
        },
        empty: DriveSetup {
            params,
            resistance_n: calc.empty_belt_n,
            load_mass_kg_m: 0.0,
        },
        params_file,
        resistance_source,
    })
}
