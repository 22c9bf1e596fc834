//! `feeder startup`: the start-up current prediction — the drive coupled step by step to the
//! belt load ([`feeder_cosim`]), a full-hopper start and an empty-belt run, the figures the
//! site gives beside ours with the difference, the physical inconsistencies of the site
//! figures, `startup.csv` and `startup.png`.
//!
//! Timeline of the full-hopper run (t = 0 is the switch-on; the DEM fill and settle, when
//! the DEM load is coupled, happens before and is cached): direct-on-line inrush → the
//! delay chamber of the fluid coupling fills the working circuit while the belt is held by
//! the static shear → breakaway → acceleration to full speed → steady flow.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use drivetrain::{DriveParams, LoadSpec, steady_running};

use crate::drive::{
    SITE_EMPTY_CURRENT_A, SITE_EMPTY_FORCE_N, SITE_LOADED_CURRENT_A, SITE_SHEAR_N,
    load_drive_params, resistance_for_current,
};
use crate::plot;
use feeder_cosim::{
    self as cosim, BeltLoad, CoSimError, CoSimRun, CoSimSample, ConstantLoad, DriveSetup,
    DriveSide, Extrapolation, FmuDrive, FmuSurrogateLoad, InProcessDrive, MasterOptions, Scheme,
    SurrogateLoad,
};
use feeder_model::report::{Row, Section, Table};
use feeder_model::scenario::{Origin, Scenario};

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

/// Where the .fmu files are looked for and built.
pub fn fmu_dir(opt: Option<&Path>) -> PathBuf {
    match opt {
        Some(p) => p.to_path_buf(),
        None => fmu::package::target_dir(&fmu::package::default_workspace_root()).join("fmu"),
    }
}

/// The .fmu files, built with the fmu crate's packager (`feeder fmu build`) when
/// `FeederDrive.fmu` is missing or older than this executable. Returns the folder.
pub fn ensure_fmus(dir: &Path, warnings: &mut Vec<String>) -> Result<PathBuf> {
    let drive = dir.join("FeederDrive.fmu");
    let stale = match (
        std::fs::metadata(&drive).and_then(|m| m.modified()),
        std::env::current_exe()
            .and_then(std::fs::metadata)
            .and_then(|m| m.modified()),
    ) {
        (Ok(f), Ok(e)) => f < e,
        (Ok(_), Err(_)) => false,
        (Err(_), _) => true,
    };
    if !stale {
        return Ok(dir.to_path_buf());
    }
    let root = fmu::package::default_workspace_root();
    if !root.join("Cargo.toml").exists() {
        if drive.exists() {
            warnings.push(format!(
                "{} may be older than this program and the workspace {} to rebuild it is gone",
                drive.display(),
                root.display()
            ));
            return Ok(dir.to_path_buf());
        }
        return Err(StartupError::Unavailable(format!(
            "{} is missing and the workspace {} to build it is not there",
            drive.display(),
            root.display()
        )));
    }
    eprintln!(
        "building the FMUs into {} (`feeder fmu build`; {} them)…",
        dir.display(),
        if drive.exists() {
            "this program is newer than"
        } else {
            "first run, no"
        }
    );
    fmu::package::build_all(&root, Some(dir))
        .map_err(|e| StartupError::Unavailable(format!("building the FMUs failed: {e}")))?;
    Ok(dir.to_path_buf())
}

/// The surrogate table path of a scenario: `load_surrogate.toml` next to the scenario file,
/// or `models/` of the repository for a built-in (falling back to the compiled-in copy).
fn surrogate_path(sc: &Scenario) -> (Option<PathBuf>, bool) {
    match &sc.origin {
        Origin::File(p) => {
            let q = p.parent().unwrap_or(Path::new(".")).join(SURROGATE_FILE);
            (Some(q), true)
        }
        Origin::Builtin(_) => (
            Some(
                fmu::package::default_workspace_root()
                    .join("models")
                    .join(SURROGATE_FILE),
            ),
            true,
        ),
    }
}

/// Stage of the start-up timeline for the progress bar.
fn stage(t: f64, s: &cosim::DriveSignals, i_n: f64, v_nom: f64) -> &'static str {
    if t < 1.0 && s.i_rms_cycle_a > 2.0 * i_n {
        "motor switch-on, DOL inrush"
    } else if s.stuck || s.v_belt_mps <= 1e-4 {
        "coupling fills, belt held by the static shear"
    } else if s.v_belt_mps < 0.95 * v_nom {
        "belt broke away, accelerating"
    } else {
        "steady flow"
    }
}

struct Bar {
    bar: Option<indicatif::ProgressBar>,
    done_ms: u64,
}

impl Bar {
    fn new(show: bool, total_s: f64) -> Self {
        let bar = show.then(|| {
            let b = indicatif::ProgressBar::new((total_s * 1e3).round() as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{spinner} {bar:30} {pos:>6}/{len} ms simulated  ETA {eta}  {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
        Bar { bar, done_ms: 0 }
    }
}

/// Runs one co-simulation with the chosen drive and load.
#[allow(clippy::too_many_arguments)]
fn run_one(
    label: &str,
    drive_fmu: Option<&Path>,
    setup: &DriveSetup,
    load: &mut dyn BeltLoad,
    master: &MasterOptions,
    bar: &mut Bar,
    i_n: f64,
    v_nom: f64,
) -> Result<CoSimRun> {
    let mut drive: Box<dyn DriveSide> = match drive_fmu {
        Some(p) => Box::new(FmuDrive::new(p, setup)?),
        None => Box::new(InProcessDrive::new(setup)?),
    };
    let base = bar.done_ms;
    let mut count = 0u64;
    let b = bar.bar.clone();
    let mut cb = |t: f64, _t_end: f64, s: &cosim::DriveSignals| {
        count += 1;
        if count % 25 == 0 {
            if let Some(b) = &b {
                b.set_position(base + (t * 1e3) as u64);
                b.set_message(format!("{label}: {}", stage(t, s, i_n, v_nom)));
            }
        }
    };
    let run = cosim::run(drive.as_mut(), load, master, Some(&mut cb))?;
    bar.done_ms = base + (master.t_end_s * 1e3).round() as u64;
    if let Some(b) = &bar.bar {
        b.set_position(bar.done_ms);
    }
    Ok(run)
}

/// Runs `feeder startup` on a scenario.
pub fn run(sc: &Scenario, opts: &StartupOptions) -> Result<StartupReport> {
    let wall = Instant::now();
    let mut warnings = Vec::new();
    if !(opts.empty_t_end_s.is_finite() && opts.empty_t_end_s > 2.0) {
        return Err(StartupError::CoSim(CoSimError::Option(format!(
            "empty-belt run length must be > 2 s, got {}",
            opts.empty_t_end_s
        ))));
    }
    if opts.master.t_end_s <= 2.0 {
        return Err(StartupError::CoSim(CoSimError::Option(format!(
            "--t-end must be > 2 s (the steady figures are the mean of the last 2 s), got {}",
            opts.master.t_end_s
        ))));
    }
    // the step-rejection run comes last: refuse a bad threshold before the others run
    if let Some(jump) = opts.check_rejection_n {
        MasterOptions {
            reject_force_jump_n: Some(jump),
            ..opts.master
        }
        .validate()?;
    }
    let Setups {
        params_file,
        loaded: loaded_setup,
        empty: empty_setup,
        resistance_source,
    } = setups(sc)?;
    let params = loaded_setup.params.clone();
    let i_n = params.motor.datasheet.rated_current_a;
    let v_nom = params.conveyor.nominal_speed_mps;
    let empty_resistance_n = empty_setup.resistance_n;

    // drive path
    let dir = fmu_dir(opts.fmu_dir.as_deref());
    let need_fmus = opts.drive != DriveChoice::InProcess || opts.load_fmu;
    let fmus = if need_fmus {
        match ensure_fmus(&dir, &mut warnings) {
            Ok(d) => Some(d),
            Err(e) if opts.drive == DriveChoice::Auto && !opts.load_fmu => {
                warnings.push(format!(
                    "FeederDrive.fmu not available ({e}): using the in-process drive \
                     (drivetrain::Drive, the same model the FMU wraps)"
                ));
                None
            }
            Err(e) => return Err(e),
        }
    } else {
        None
    };
    let drive_fmu = match (opts.drive, &fmus) {
        (DriveChoice::InProcess, _) => None,
        (_, Some(d)) => Some(d.join("FeederDrive.fmu")),
        (_, None) => None,
    };
    let (sp, fallback) = match &opts.load_curve {
        Some(p) => (Some(p.clone()), false),
        None => surrogate_path(sc),
    };
    let site_curve_path = sp
        .as_ref()
        .and_then(|p| p.parent())
        .map(|d| d.join(SITE_CURVE_FILE))
        .filter(|d| {
            opts.compare_site_curve
                && opts.fidelity == Fidelity::Surrogate
                && d.exists()
                && sp.as_deref() != Some(d.as_path())
        });
    let dem_cache = feeder_dem::cli::default_out_dir(match &sc.origin {
        Origin::File(p) => Some(p.as_path()),
        Origin::Builtin(_) => None,
    });
    let make_load = |fmus: &Option<PathBuf>| -> Result<Box<dyn BeltLoad>> {
        Ok(if opts.fidelity == Fidelity::Dem && opts.load_fmu {
            // FeederLoadDEM.fmu of this scenario, packaged next to its fill cache (the fill
            // comes from that cache, so this costs seconds once the fill exists)
            let root = fmu::package::default_workspace_root();
            let out = dem_cache.join("fmu");
            eprintln!(
                "feeder DEM through FeederLoadDEM.fmu: packaging it into {} (fill from the cache {}, computed once if missing)…",
                out.display(),
                dem_cache.display()
            );
            let scen = match &sc.origin {
                Origin::File(p) => Some(p.as_path()),
                Origin::Builtin(_) => None,
            };
            let p = fmu::package::build_dem(&root, Some(&out), scen).map_err(|e| {
                StartupError::Unavailable(format!("building FeederLoadDEM.fmu failed: {e}"))
            })?;
            Box::new(FmuSurrogateLoad::new(&p)?)
        } else if opts.fidelity == Fidelity::Dem {
            eprintln!(
                "feeder DEM: restoring or computing the filled hopper (cache {})…",
                dem_cache.display()
            );
            Box::new(cosim::DemLoad::prepare(
                sc,
                &dem_cache,
                opts.progress && std::io::stderr().is_terminal(),
            )?)
        } else if opts.load_fmu {
            let d = fmus.as_ref().ok_or_else(|| {
                StartupError::Unavailable("FeederLoadSurrogate.fmu not available".into())
            })?;
            Box::new(FmuSurrogateLoad::new(&d.join("FeederLoadSurrogate.fmu"))?)
        } else {
            Box::new(SurrogateLoad::load(sp.as_deref(), fallback)?)
        })
    };
    let empty_master = MasterOptions {
        t_end_s: opts.empty_t_end_s,
        ..opts.master
    };
    let half = |m: &MasterOptions| MasterOptions {
        macro_step_s: m.macro_step_s / 2.0,
        ..*m
    };
    let mut total = opts.master.t_end_s + opts.empty_t_end_s;
    if opts.check_step {
        total *= 2.0;
    }
    if opts.check_rejection_n.is_some() {
        total += opts.master.t_end_s;
    }
    if drive_fmu.is_some() && opts.fidelity == Fidelity::Surrogate {
        total += opts.master.t_end_s;
    }
    if site_curve_path.is_some() {
        total += opts.master.t_end_s;
    }

    let mut bar = Bar::new(opts.progress && std::io::stderr().is_terminal(), total);

    let mut load = make_load(&fmus)?;
    let loaded = run_one(
        "full hopper",
        drive_fmu.as_deref(),
        &loaded_setup,
        load.as_mut(),
        &opts.master,
        &mut bar,
        i_n,
        v_nom,
    )?;
    let mut zero = ConstantLoad { force_n: 0.0 };
    let empty = run_one(
        "empty belt",
        drive_fmu.as_deref(),
        &empty_setup,
        &mut zero,
        &empty_master,
        &mut bar,
        i_n,
        v_nom,
    )?;
    let loaded_fig = figures(&loaded, i_n, v_nom);
    let empty_fig = figures(&empty, i_n, v_nom);

    let fmu_vs_inprocess = if drive_fmu.is_some() && opts.fidelity == Fidelity::Surrogate {
        let mut load = make_load(&fmus)?;
        let r = run_one(
            "in-process cross-check",
            None,
            &loaded_setup,
            load.as_mut(),
            &opts.master,
            &mut bar,
            i_n,
            v_nom,
        )?;
        let f = figures(&r, i_n, v_nom);
        let d_i = (loaded_fig.current_a / f.current_a - 1.0).abs();
        let d_pk = (loaded_fig.inrush_peak_rms_a / f.inrush_peak_rms_a - 1.0).abs();
        if d_i.max(d_pk) > 0.005 {
            warnings.push(format!(
                "FeederDrive.fmu and the in-process drive differ by {:.2} % (steady current) / \
                 {:.2} % (inrush): the FMU may be stale or built from other data — run `feeder \
                 fmu build`",
                100.0 * d_i,
                100.0 * d_pk
            ));
        }
        Some((d_i, d_pk))
    } else {
        None
    };

    let site_curve = match &site_curve_path {
        Some(p) => {
            let mut load = SurrogateLoad::load(Some(p), false)?;
            let r = run_one(
                "full hopper, site-level load curve",
                drive_fmu.as_deref(),
                &loaded_setup,
                &mut load,
                &opts.master,
                &mut bar,
                i_n,
                v_nom,
            )?;
            Some((p.display().to_string(), figures(&r, i_n, v_nom)))
        }
        None => None,
    };

    let step_check = if opts.check_step {
        let mut load = make_load(&fmus)?;
        let lh = run_one(
            "full hopper, h/2",
            drive_fmu.as_deref(),
            &loaded_setup,
            load.as_mut(),
            &half(&opts.master),
            &mut bar,
            i_n,
            v_nom,
        )?;
        let mut zero = ConstantLoad { force_n: 0.0 };
        let eh = run_one(
            "empty belt, h/2",
            drive_fmu.as_deref(),
            &empty_setup,
            &mut zero,
            &half(&empty_master),
            &mut bar,
            i_n,
            v_nom,
        )?;
        Some(StepCheck {
            macro_step_s: opts.master.macro_step_s,
            loaded_half: figures(&lh, i_n, v_nom),
            empty_half: figures(&eh, i_n, v_nom),
        })
    } else {
        None
    };
    let rejection_check = match opts.check_rejection_n {
        Some(jump) => {
            let mut load = make_load(&fmus)?;
            let m = MasterOptions {
                reject_force_jump_n: Some(jump),
                ..opts.master
            };
            let r = run_one(
                "full hopper, step rejection",
                drive_fmu.as_deref(),
                &loaded_setup,
                load.as_mut(),
                &m,
                &mut bar,
                i_n,
                v_nom,
            )?;
            Some(RejectionCheck {
                force_jump_n: jump,
                loaded: figures(&r, i_n, v_nom),
                sub_steps: r.sub_steps,
                rejected: r.rejected,
                smallest_step_s: r.smallest_step_s,
            })
        }
        None => None,
    };
    if let Some(b) = &bar.bar {
        b.finish_and_clear();
    }
    let consistency = consistency(&params);
    Ok(StartupReport {
        scenario_file: sc.file(),
        params_file,
        params,
        resistance_n: loaded_setup.resistance_n,
        resistance_source,
        empty_resistance_n,
        loaded,
        empty,
        loaded_fig,
        empty_fig,
        fmu_vs_inprocess,
        step_check,
        rejection_check,
        site_curve,
        consistency,
        warnings,
        wall_s: wall.elapsed().as_secs_f64(),
        fidelity: opts.fidelity,
    })
}

/// The site-figure consistency checks on the fitted drive (steady state).
pub fn consistency(params: &DriveParams) -> Consistency {
    let mut q = params.clone();
    q.conveyor.load_mass_kg_m = 0.0;
    q.load = LoadSpec::empty(0.0);
    let no_load = steady_running(&q, 0.0)
        .map(|s| s.motor.current_a)
        .unwrap_or(f64::NAN);
    q.load = LoadSpec::empty(SITE_EMPTY_FORCE_N);
    let at_seed = steady_running(&q, 0.0).ok();
    let r45 = resistance_for_current(params, SITE_EMPTY_CURRENT_A);
    let p45 = r45.and_then(|r| {
        q.load = LoadSpec::empty(r);
        steady_running(&q, 0.0).ok().map(|s| s.motor.p_in_w)
    });
    q.load = LoadSpec::empty(SITE_EMPTY_FORCE_N + SITE_SHEAR_N);
    let at_total = steady_running(&q, 0.0).ok();
    Consistency {
        no_load_current_a: no_load,
        current_at_seed_empty_force_a: at_seed.map(|s| s.motor.current_a),
        pf_at_seed_empty_force: at_seed.map(|s| s.motor.power_factor),
        resistance_for_45a_n: r45,
        power_at_45a_w: p45,
        current_at_site_total_force_a: at_total.map(|s| s.motor.current_a),
    }
}

fn pct(a: f64, b: f64) -> f64 {
    100.0 * (a / b - 1.0)
}

fn opt_pct(a: Option<f64>, b: Option<f64>) -> f64 {
    match (a, b) {
        (Some(a), Some(b)) if b != 0.0 => pct(a, b),
        _ => f64::NAN,
    }
}

/// The printed report.
pub fn table(r: &StartupReport) -> Table {
    let (l, e) = (&r.loaded_fig, &r.empty_fig);
    let i_n = r.params.motor.datasheet.rated_current_a;
    let mut t = Table::new(format!(
        "feeder startup: start-up current prediction, {} (full hopper, DOL)",
        r.scenario_file
    ));
    t.header.push(format!("drive: {}", r.loaded.drive));
    t.header.push(format!("belt load: {}", r.loaded.load));
    t.header.push(format!(
        "master: {:?}, macro step {} ms, force {:?}; drive parameters {} (motor circuit fitted to \
         the data sheet, reference-data §8 estimates)",
        r.loaded.options.scheme,
        r.loaded.options.macro_step_s * 1e3,
        r.loaded.options.extrapolation,
        r.params_file
    ));

    let mut s = Section::new("Start-up, full hopper (t = 0: switch-on)");
    s.push(
        Row::new("inrush peak, one-cycle RMS", "A", l.inrush_peak_rms_a)
            .decimals(0)
            .note(format!(
                "{:.1} x I_N; instantaneous peak {:.0} A (DC offset)",
                l.inrush_peak_rms_a / i_n,
                l.inrush_peak_instant_a
            )),
    );
    if let Some(d) = l.inrush_duration_s {
        s.push(
            Row::new("inrush duration (RMS > 2 x I_N)", "s", d)
                .decimals(2)
                .note("motor run-up against the filling coupling"),
        );
    }
    match l.breakaway_s {
        Some(b) => s.push(
            Row::new("belt breakaway after switch-on", "s", b)
                .decimals(2)
                .note(format!(
                    "coupling delay chamber fills until the drive force exceeds resistance + \
                     the load's shear at standstill {:.1} kN (largest shear {:.1} kN)",
                    r.loaded.samples[0].f_load_n / 1e3,
                    l.shear_peak_n / 1e3
                )),
        ),
        None => s.note("the belt did not break away within the run"),
    }
    match (l.full_speed_s, l.breakaway_s) {
        (Some(f), b) => {
            s.push(
                Row::new("time to full speed (95 % of 0.70 m/s)", "s", f)
                    .decimals(2)
                    .note("after switch-on"),
            );
            if let Some(b) = b {
                s.push(
                    Row::new("  of which belt acceleration", "s", f - b)
                        .decimals(2)
                        .seed(Some(SEED_FULL_SPEED_S))
                        .note("seed 10.4: 0 -> 0.70 m/s in 4 s was a ramp prescribed to the DEM belt, not a drive result"),
                );
            }
        }
        (None, _) => s.note("the belt did not reach 95 % of 0.70 m/s within the run"),
    }
    t.push(s);

    let mut s = Section::new("Running (mean of the last 2 s)");
    s.push(
        Row::new("loaded running current", "A", l.current_a)
            .seed(Some(SITE_LOADED_CURRENT_A))
            .note("site 'start-up current' 132 A (clamp meter, belt running full)"),
    );
    s.push(
        Row::new("  power factor, loaded", "", l.power_factor)
            .decimals(3)
            .seed(Some(SITE_POWER_FACTOR))
            .note("seed assumes 0.85; ours from the circuit"),
    );
    s.push(
        Row::new("  active power, loaded", "kW", l.power_w / 1e3)
            .seed(Some(102.60))
            .note("seed: sqrt3 x 525 V x 132 A x 0.85"),
    );
    s.push(
        Row::new("  hopper shear force", "kN", l.shear_n / 1e3)
            .seed(Some(SITE_SHEAR_N / 1e3))
            .note(match r.fidelity {
                Fidelity::Surrogate => {
                    "the load curve's running level: the DEM's steady shear at the friction calibrated to 90.89 kN (so not an independent figure)"
                }
                Fidelity::Dem => "feeder DEM, mean over the macro steps of the last 2 s",
            }),
    );
    s.push(
        Row::new("  belt speed, loaded", "m/s", l.belt_speed_mps)
            .seed(Some(0.70))
            .note("0.70 m/s is the zero-slip figure; coupling + motor slip"),
    );
    if let Some((file, d)) = &r.site_curve {
        s.push(
            Row::new("loaded running current, site-level curve", "A", d.current_a)
                .seed(Some(SITE_LOADED_CURRENT_A))
                .note(format!(
                    "drive check: the full hopper on {}, the site's back-calculated shear by construction",
                    Path::new(file)
                        .file_name()
                        .map(|f| f.to_string_lossy().into_owned())
                        .unwrap_or_else(|| file.clone()),
                )),
        );
        s.push(
            Row::new(
                "  hopper shear force, site-level curve",
                "kN",
                d.shear_n / 1e3,
            )
            .seed(Some(SITE_SHEAR_N / 1e3))
            .note(format!(
                "largest shear {:.1} kN; breakaway {}, full speed {}",
                d.shear_peak_n / 1e3,
                d.breakaway_s
                    .map(|t| format!("{t:.2} s"))
                    .unwrap_or_else(|| "none".into()),
                d.full_speed_s
                    .map(|t| format!("{t:.2} s"))
                    .unwrap_or_else(|| "not reached".into())
            )),
        );
    }
    s.push(
        Row::new("empty running current", "A", e.current_a)
            .seed(Some(SITE_EMPTY_CURRENT_A))
            .note(format!(
                "empty belt, DIN 22101 empty resistance {:.2} kN (no material)",
                r.empty_resistance_n / 1e3
            )),
    );
    s.push(
        Row::new("  power factor, empty", "", e.power_factor)
            .decimals(3)
            .seed(Some(SITE_POWER_FACTOR))
            .note("light load: mostly magnetizing current"),
    );
    s.push(
        Row::new("  active power, empty", "kW", e.power_w / 1e3)
            .seed(Some(34.98))
            .note("seed: sqrt3 x 525 V x 45 A x 0.85"),
    );
    s.note(format!(
        "loaded run: conveyor resistance {:.2} kN ({}) + hopper shear from the belt load",
        r.resistance_n / 1e3,
        r.resistance_source
    ));
    t.push(s);

    let c = &r.consistency;
    let mut s = Section::new("Physical consistency of the site figures (reference-data §4, 8)");
    s.push(
        Row::new(
            "model no-load (magnetizing) current",
            "A",
            c.no_load_current_a,
        )
        .decimals(1)
        .seed(Some(SITE_EMPTY_CURRENT_A))
        .note("45 A running empty is at or near the magnetizing current"),
    );
    if let (Some(i), Some(pf)) = (c.current_at_seed_empty_force_a, c.pf_at_seed_empty_force) {
        s.push(
            Row::new("current with the seed's empty force 47.01 kN", "A", i)
                .seed(Some(SITE_EMPTY_CURRENT_A))
                .note(format!(
                    "pf {pf:.3}; 47.01 kN x 0.70 m/s = {:.1} kW at the belt",
                    SITE_EMPTY_FORCE_N * 0.7 / 1e3
                )),
        );
    }
    match (c.resistance_for_45a_n, c.power_at_45a_w) {
        (Some(f), Some(p)) => {
            s.push(
                Row::new("empty resistance that gives 45 A", "kN", f / 1e3)
                    .seed(Some(SITE_EMPTY_FORCE_N / 1e3))
                    .note(format!("model input power at 45 A: {:.1} kW", p / 1e3)),
            );
        }
        _ => s.note(format!(
            "no empty resistance gives 45 A: the model's no-load current is {:.1} A",
            c.no_load_current_a
        )),
    }
    if let Some(i) = c.current_at_site_total_force_a {
        s.push(
            Row::new("current with the site total force 137.91 kN", "A", i)
                .seed(Some(SITE_LOADED_CURRENT_A))
                .note("47.01 + 90.89 kN at steady speed"),
        );
    }
    s.note(format!(
        "INCONSISTENT: the seed splits 137.91 kN into 47.01 kN empty + 90.89 kN shear using \
         cos phi = 0.85 at 45 A; with this motor's circuit 47.01 kN would draw {} A ({:+.0} %), and \
         45 A means {}. The 90.89 kN shear target therefore carries the empty-running error; \
         nothing here is tuned to the currents.",
        c.current_at_seed_empty_force_a
            .map(|i| format!("{i:.1}"))
            .unwrap_or_else(|| "?".into()),
        c.current_at_seed_empty_force_a
            .map(|i| pct(i, SITE_EMPTY_CURRENT_A))
            .unwrap_or(f64::NAN),
        match c.resistance_for_45a_n {
            Some(f) => format!("only ≈ {:.1} kN of empty resistance", f / 1e3),
            None => "less than no load at all".into(),
        }
    ));
    s.note(format!(
        "the 132 A 'start-up current' is a running reading: the DOL inrush is {:.0} A RMS for \
         {:.2} s, which a clamp meter's averaging does not show",
        l.inrush_peak_rms_a,
        l.inrush_duration_s.unwrap_or(f64::NAN)
    ));
    t.push(s);

    let mut s = Section::new("Coupling checks");
    if let Some(x) = l.interface_energy_error {
        s.push(
            Row::new(
                "interface energy: belt shear work vs load work",
                "%",
                100.0 * x,
            )
            .decimals(5)
            .note("(drive-side - load-side)/load-side, full hopper; < 1 % required"),
        );
    }
    s.push(
        Row::new(
            "drive energy-balance residual",
            "%",
            100.0 * l.drive_energy_residual,
        )
        .decimals(4)
        .note("electrical in = losses + work + stored"),
    );
    if let Some((d_i, d_pk)) = r.fmu_vs_inprocess {
        s.push(
            Row::new("FMU vs in-process drive, steady current", "%", 100.0 * d_i)
                .decimals(4)
                .note(format!("inrush RMS peak {:.4} %", 100.0 * d_pk)),
        );
    }
    if let Some(c) = &r.step_check {
        let mut rows = figure_changes("h/2", l, &c.loaded_half);
        rows.push((
            "h/2: change of empty current".into(),
            pct(e.current_a, c.empty_half.current_a),
        ));
        let worst = rows.iter().map(|r| r.1.abs()).fold(0.0, |a: f64, b| {
            if b.is_nan() { f64::INFINITY } else { a.max(b) }
        });
        for (name, v) in rows {
            s.push(Row::new(&name, "%", v).decimals(3));
        }
        s.note(format!(
            "macro step {} ms vs {} ms: largest change {:.3} % — {}",
            c.macro_step_s * 1e3,
            c.macro_step_s * 0.5e3,
            worst,
            if worst < 1.0 {
                "converged (< 1 %)"
            } else {
                "NOT converged (>= 1 %): use a smaller --macro-step"
            }
        ));
    }
    if let Some(c) = &r.rejection_check {
        let rows = figure_changes("step rejection", l, &c.loaded);
        for (name, v) in rows {
            s.push(Row::new(&name, "%", v).decimals(3));
        }
        s.note(format!(
            "a step across which the load force changes by > {:.0} N is undone (saved FMU states) \
             and repeated at half the step: {} steps taken for {} macro steps, {} rejected, \
             shortest {:.1} µs",
            c.force_jump_n,
            c.sub_steps,
            r.loaded.steps,
            c.rejected,
            c.smallest_step_s * 1e6
        ));
    }
    t.push(s);
    let mut s = Section::new("Run");
    s.push(Row::new("wall time", "s", r.wall_s).decimals(2));
    s.push(Row::new("macro steps, full hopper", "", r.loaded.steps as f64).decimals(0));
    for w in &r.warnings {
        s.note(format!("WARNING: {w}"));
    }
    t.push(s);
    t
}

/// The change [%] of the start-up figures of `other` against `base`, labelled `<what>: …`.
fn figure_changes(what: &str, base: &RunFigures, other: &RunFigures) -> Vec<(String, f64)> {
    vec![
        (
            format!("{what}: change of inrush RMS peak"),
            pct(base.inrush_peak_rms_a, other.inrush_peak_rms_a),
        ),
        (
            format!("{what}: change of time to full speed"),
            opt_pct(base.full_speed_s, other.full_speed_s),
        ),
        (
            format!("{what}: change of breakaway time"),
            opt_pct(base.breakaway_s, other.breakaway_s),
        ),
        (
            format!("{what}: change of loaded current"),
            pct(base.current_a, other.current_a),
        ),
    ]
}

/// Writes `path` (reference-data §7 columns + internal states).
pub fn write_csv(path: &Path, run: &CoSimRun) -> Result<()> {
    let file = path.display().to_string();
    let err = |m: String| StartupError::Output {
        file: file.clone(),
        message: m,
    };
    let mut w = csv::Writer::from_path(path).map_err(|e| err(e.to_string()))?;
    w.write_record([
        "t_s",
        "i_motor_a",
        "v_line_v",
        "n_motor_rpm",
        "v_belt_mps",
        "p_kw",
        "f_shear_kn",
        "i_rms_cycle_a",
        "i_phase_a_a",
        "i_peak_a",
        "q_kvar",
        "power_factor",
        "torque_em_nm",
        "torque_coupling_nm",
        "coupling_slip",
        "coupling_fill",
        "oil_temp_c",
        "n_turbine_rpm",
        "v_pulley_mps",
        "x_belt_m",
        "f_load_kn",
        "f_applied_kn",
        "f_resistance_kn",
        "f_drive_kn",
        "f_belt_kn",
        "stuck",
        "e_in_kj",
        "e_shear_drive_kj",
        "e_shear_load_kj",
    ])
    .map_err(|e| err(e.to_string()))?;
    for x in &run.samples {
        let d = &x.drive;
        let rec = [
            x.t_s,
            d.i_rms_a,
            d.v_line_v,
            d.n_motor_rpm,
            d.v_belt_mps,
            d.p_w / 1e3,
            d.f_shear_acting_n / 1e3,
            d.i_rms_cycle_a,
            d.i_phase_a_a,
            d.i_peak_a,
            d.q_var / 1e3,
            d.power_factor,
            d.torque_em_nm,
            d.torque_coupling_nm,
            d.coupling_slip,
            d.coupling_fill,
            d.oil_temp_c,
            d.n_turbine_rpm,
            d.v_pulley_mps,
            d.x_belt_m,
            x.f_load_n / 1e3,
            x.f_applied_n / 1e3,
            d.f_resistance_acting_n / 1e3,
            d.f_drive_n / 1e3,
            d.f_belt_n / 1e3,
            if d.stuck { 1.0 } else { 0.0 },
            d.e_in_j / 1e3,
            d.e_shear_j / 1e3,
            x.e_load_j / 1e3,
        ];
        w.write_record(rec.iter().map(|v| format!("{v}")))
            .map_err(|e| err(e.to_string()))?;
    }
    w.flush().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// PNG: current, belt speed and shear force against time, site values marked.
pub fn plot(path: &Path, r: &StartupReport) -> Result<()> {
    use plotters::prelude::*;
    let file = path.display().to_string();
    let e = |m: String| StartupError::Output {
        file: file.clone(),
        message: m,
    };
    macro_rules! t {
        ($x:expr) => {
            $x.map_err(|x| e(x.to_string()))?
        };
    }
    let ld = &r.loaded.samples;
    let em = &r.empty.samples;
    let t1 = ld.last().map(|x| x.t_s).unwrap_or(1.0);
    let i_n = r.params.motor.datasheet.rated_current_a;
    let root = BitMapBackend::new(path, (1400, 1200)).into_drawing_area();
    t!(root.fill(&WHITE));
    let (title, rest) = root.split_vertically(50);
    t!(title.draw(&Text::new(
        format!(
            "feeder startup: {} - DOL start, full hopper and empty belt",
            r.scenario_file
        ),
        (20, 15),
        ("sans-serif", 26).into_font(),
    )));
    let areas = rest.split_evenly((3, 1));
    let orange = RGBColor(230, 120, 0);
    let green = RGBColor(0, 140, 60);
    let events: Vec<(f64, &str)> = [
        (r.loaded_fig.breakaway_s, "breakaway"),
        (r.loaded_fig.full_speed_s, "full speed"),
    ]
    .into_iter()
    .filter_map(|(t, n)| t.map(|t| (t, n)))
    .collect();

    // current
    let i_top = 2.5 * i_n;
    let x_desc = "time after switch-on [s]";
    let mut c = t!(plot::time_chart(
        &areas[0],
        t1,
        0.0..i_top,
        "motor current, RMS [A]",
        x_desc
    ));
    t!(plot::line(
        &mut c,
        em.iter().map(|x| (x.t_s, x.drive.i_rms_a.min(i_top))),
        orange,
        "empty belt"
    ));
    t!(plot::line(
        &mut c,
        ld.iter().map(|x| (x.t_s, x.drive.i_rms_a.min(i_top))),
        BLUE,
        format!(
            "full hopper (inrush {:.0} A RMS, clipped)",
            r.loaded_fig.inrush_peak_rms_a
        )
    ));
    for (v, lab, col) in [
        (SITE_LOADED_CURRENT_A, "site 132 A (loaded)", RED),
        (SITE_EMPTY_CURRENT_A, "site 45 A (empty)", MAGENTA),
    ] {
        t!(plot::dashed(&mut c, (0.0, v), (t1, v), col, lab));
    }
    t!(plot::legend(&mut c, SeriesLabelPosition::UpperRight));

    // belt speed
    let mut c = t!(plot::time_chart(
        &areas[1],
        t1,
        0.0..0.8,
        "belt speed [m/s]",
        x_desc
    ));
    t!(plot::line(
        &mut c,
        ld.iter().map(|x| (x.t_s, x.drive.v_belt_mps)),
        BLUE,
        "full hopper"
    ));
    t!(plot::line(
        &mut c,
        em.iter().map(|x| (x.t_s, x.drive.v_belt_mps)),
        orange,
        "empty belt"
    ));
    t!(plot::dashed(
        &mut c,
        (0.0, 0.70),
        (t1, 0.70),
        RED,
        "0.70 m/s (seed)"
    ));
    if let Some(b) = r.loaded_fig.breakaway_s {
        t!(plot::dashed(
            &mut c,
            (b, 0.0),
            (b + SEED_FULL_SPEED_S, 0.70),
            green,
            "seed 10.4: 0 -> 0.70 m/s in 4 s"
        ));
    }
    for (te, name) in &events {
        t!(c.draw_series(LineSeries::new(
            [(*te, 0.0), (*te, 0.8)],
            BLACK.mix(0.4).stroke_width(1),
        )));
        t!(c.draw_series(std::iter::once(Text::new(
            name.to_string(),
            (*te + 0.05, 0.06),
            plot::FONT.into_font(),
        ))));
    }
    t!(plot::legend(&mut c, SeriesLabelPosition::LowerRight));

    // shear force
    let f_top = (r.loaded_fig.shear_peak_n / 1e3 * 1.15).max(110.0);
    let mut c = t!(plot::time_chart(
        &areas[2],
        t1,
        0.0..f_top,
        "hopper shear force [kN]",
        x_desc
    ));
    t!(plot::line(
        &mut c,
        ld.iter().map(|x| (x.t_s, x.f_load_n / 1e3)),
        green,
        "belt load output (static level while held)"
    ));
    t!(plot::line(
        &mut c,
        ld.iter().map(|x| (x.t_s, x.drive.f_shear_acting_n / 1e3)),
        BLUE,
        "acting on the belt (holding share while stuck)"
    ));
    let site_kn = SITE_SHEAR_N / 1e3;
    t!(plot::dashed(
        &mut c,
        (0.0, site_kn),
        (t1, site_kn),
        RED,
        "site 90.89 kN"
    ));
    t!(plot::legend(&mut c, SeriesLabelPosition::LowerRight));
    t!(root.present());
    Ok(())
}

/// Writes `DIR/startup.csv`, `DIR/startup_empty.csv` and `DIR/startup.png`; returns the paths.
pub fn write_outputs(dir: &Path, r: &StartupReport) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| StartupError::Output {
        file: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let csv = dir.join("startup.csv");
    write_csv(&csv, &r.loaded)?;
    let csv_e = dir.join("startup_empty.csv");
    write_csv(&csv_e, &r.empty)?;
    let png = dir.join("startup.png");
    plot(&png, r)?;
    Ok(vec![csv, csv_e, png])
}

/// Default scheme / extrapolation re-exported for the CLI.
pub fn parse_scheme(s: &str) -> std::result::Result<Scheme, String> {
    s.parse()
}

/// `hold` | `linear`.
pub fn parse_extrapolation(s: &str) -> std::result::Result<Extrapolation, String> {
    match s {
        "hold" | "none" => Ok(Extrapolation::Hold),
        "linear" => Ok(Extrapolation::Linear),
        _ => Err(format!("unknown extrapolation {s:?} (hold | linear)")),
    }
}

/// Command-line options of `feeder startup` (parsed by clap in `main.rs`).
#[derive(Debug, Clone, clap::Args)]
pub struct StartupArgs {
    /// Scenario TOML (default: the built-in CV014 after alteration, full hopper).
    pub scenario: Option<PathBuf>,
    /// Belt load: `surrogate` (the DEM-calibrated curve models/load_surrogate.toml, seconds)
    /// or `dem` (the feeder DEM stepped by the master; fill cached in out/dem-<scenario>).
    #[arg(long, default_value = "surrogate", value_parser = |s: &str| s.parse::<Fidelity>())]
    pub fidelity: Fidelity,
    /// Output folder for startup.csv, startup_empty.csv and startup.png.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Drive: `fmu` (FeederDrive.fmu through the Rust fmi crate), `inprocess`
    /// (drivetrain::Drive), or `auto` = fmu, built with `feeder fmu build` if missing or older
    /// than this program, else in process with a warning.
    #[arg(long, default_value = "auto", value_parser = |s: &str| s.parse::<DriveChoice>())]
    pub drive: DriveChoice,
    /// Step the load through its FMU: FeederLoadSurrogate.fmu, or with --fidelity dem
    /// FeederLoadDEM.fmu of the scenario (packaged next to its fill cache).
    #[arg(long)]
    pub load_fmu: bool,
    /// Folder of the .fmu files (default: target/fmu of the workspace).
    #[arg(long)]
    pub fmu_dir: Option<PathBuf>,
    /// Load curve table for `--fidelity surrogate` (default: load_surrogate.toml next to the
    /// scenario, else models/load_surrogate.toml), e.g. models/load_surrogate_site.toml.
    #[arg(long, value_name = "TOML")]
    pub load_curve: Option<PathBuf>,
    /// Do not also run the full hopper on the site-level curve (load_surrogate_site.toml,
    /// the drive check).
    #[arg(long)]
    pub no_site_curve: bool,
    /// Macro (communication) step [s]; default 2 ms (see feeder_cosim::DEFAULT_MACRO_STEP_S).
    #[arg(long, default_value_t = cosim::DEFAULT_MACRO_STEP_S)]
    pub macro_step: f64,
    /// Ordering: gauss-seidel or jacobi.
    #[arg(long, default_value = "gauss-seidel", value_parser = parse_scheme)]
    pub scheme: Scheme,
    /// Force signal to the drive: hold (zero-order) or linear (extrapolated to mid-step).
    #[arg(long, default_value = "hold", value_parser = parse_extrapolation)]
    pub extrapolation: Extrapolation,
    /// Length of the full-hopper run after switch-on [s].
    #[arg(long, default_value_t = 15.0)]
    pub t_end: f64,
    /// Length of the empty-belt run [s].
    #[arg(long, default_value_t = 8.0)]
    pub t_end_empty: f64,
    /// Also run with half the macro step and report the change of inrush peak, time to full
    /// speed and steady currents (< 1 % = converged).
    #[arg(long)]
    pub check_step: bool,
    /// Also run the full hopper with step rejection — a macro step across which the load's
    /// force changes by more than N newtons is undone through both sides' saved states and
    /// repeated as half steps (down to 1/64 of it) — and report the change of the figures
    /// against the fixed macro step.
    #[arg(long, value_name = "N")]
    pub check_rejection: Option<f64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `feeder startup`: run, print the report, write the files.
pub fn cli(a: &StartupArgs) -> std::result::Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let sc = match &a.scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default_builtin()?,
    };
    let opts = StartupOptions {
        fidelity: a.fidelity,
        drive: a.drive,
        load_fmu: a.load_fmu,
        fmu_dir: a.fmu_dir.clone(),
        load_curve: a.load_curve.clone(),
        compare_site_curve: !a.no_site_curve,
        master: MasterOptions {
            macro_step_s: a.macro_step,
            t_end_s: a.t_end,
            scheme: a.scheme,
            extrapolation: a.extrapolation,
            keep_every: 1,
            reject_force_jump_n: None,
        },
        empty_t_end_s: a.t_end_empty,
        check_step: a.check_step,
        check_rejection_n: a.check_rejection,
        progress: !a.quiet,
    };
    let r = run(&sc, &opts)?;
    let mut text = String::new();
    if a.scenario.is_none() {
        text.push_str(&format!(
            "(no SCENARIO given: using the default, {})\n\n",
            sc.file()
        ));
    }
    text.push_str(&table(&r).to_string());
    let files = write_outputs(&a.out, &r)?;
    for f in files {
        text.push_str(&format!("wrote {}\n", f.display()));
    }
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}
