//! `feeder drive`: a direct-on-line start of the drive model (`drivetrain` crate) from
//! standstill with a given belt load, the figures the site gives beside ours, CSV and PNG.
//!
//! Loads: full hopper = the scenario's conveyor resistance ([`feeder_model::calc::conveyor_resistance`],
//! 45.82 kN for CV014) + the site shear 90.89 kN (or `--shear-kn`); empty belt = the seed's
//! site back-calculated empty force 47.01 kN (or `--resistance-kn`), no shear.

use std::path::{Path, PathBuf};

use drivetrain::{DriveParams, LoadSpec, Outputs, ShearSpec, simulate_start, steady_running};

use crate::plot;
use feeder_model::report::{Row, Section, Table};
use feeder_model::scenario::{Origin, Scenario, ScenarioError};

/// Site shear force, N (seed 9.4).
pub const SITE_SHEAR_N: f64 = 90.89e3;
/// Site empty-running force, N (seed 9.4: 34.98 kW · 0.941 / 0.7 m/s).
pub const SITE_EMPTY_FORCE_N: f64 = 47.01e3;
/// Site start-up current, A (seed 9.4).
pub const SITE_LOADED_CURRENT_A: f64 = 132.0;
/// Site empty-running current, A (seed 9.4).
pub const SITE_EMPTY_CURRENT_A: f64 = 45.0;

/// Errors of `feeder drive`.
#[derive(Debug, thiserror::Error)]
pub enum DriveCmdError {
    /// Scenario problem.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// Analytic calculation problem.
    #[error(transparent)]
    Calc(#[from] feeder_model::calc::CalcError),
    /// Drive model problem (names the field).
    #[error("{file}: {source}")]
    Drive {
        /// File the parameters came from.
        file: String,
        /// The model's error.
        source: drivetrain::Error,
    },
    /// File read/write problem.
    #[error("{file}: {source}")]
    Io {
        /// File.
        file: String,
        /// Cause.
        source: std::io::Error,
    },
    /// CSV writing problem.
    #[error("{file}: {source}")]
    Csv {
        /// File.
        file: String,
        /// Cause.
        source: csv::Error,
    },
    /// Plot problem.
    #[error("plot {file}: {message}")]
    Plot {
        /// File.
        file: String,
        /// Cause.
        message: String,
    },
    /// Bad option value.
    #[error("{0}")]
    Option(String),
}

/// Result alias.
pub type Result<T> = std::result::Result<T, DriveCmdError>;

/// Options of `feeder drive`.
#[derive(Debug, Clone, Default)]
pub struct DriveOptions {
    /// Hopper shear [kN] (default: the site's 90.89 kN).
    pub shear_kn: Option<f64>,
    /// Empty belt (no shear, empty resistance).
    pub empty: bool,
    /// Conveyor resistance override [kN].
    pub resistance_kn: Option<f64>,
    /// Simulated time [s].
    pub t_end_s: f64,
    /// Output sample interval [s].
    pub dt_out_s: f64,
}

/// Drive parameters of a scenario: its `drive_file` (and the coupling file it names), or
/// the embedded copies for a built-in scenario. The motor circuit is fitted here.
pub fn load_drive_params(sc: &Scenario) -> Result<(DriveParams, String)> {
    let path = &sc.drive_file;
    let (text, coupling, name) = match std::fs::read_to_string(path) {
        Ok(t) => {
            let c = coupling_text(&t, path)?;
            (t, c, path.display().to_string())
        }
        Err(e) => match sc.origin {
            Origin::Builtin(_) => (
                drivetrain::params::BUILTIN_DRIVE_TOML.to_string(),
                Some(drivetrain::params::BUILTIN_COUPLING_TOML.to_string()),
                "built-in models/drive_110kw.toml".to_string(),
            ),
            Origin::File(_) => {
                return Err(DriveCmdError::Io {
                    file: path.display().to_string(),
                    source: e,
                });
            }
        },
    };
    let mut p = DriveParams::from_toml(&text, coupling.as_deref()).map_err(|source| {
        DriveCmdError::Drive {
            file: name.clone(),
            source,
        }
    })?;
    p.resolve().map_err(|source| DriveCmdError::Drive {
        file: name.clone(),
        source,
    })?;
    Ok((p, name))
}

/// Read the coupling file named by `coupling_file` in the drive TOML (relative to it).
fn coupling_text(drive_toml: &str, drive_path: &Path) -> Result<Option<String>> {
    let table: toml::Table = match toml::from_str(drive_toml) {
        Ok(t) => t,
        Err(_) => return Ok(None), // the model's parser reports the syntax error with context
    };
    match table.get("coupling_file").and_then(|v| v.as_str()) {
        None => Ok(None),
        Some(name) => {
            let p = drive_path.parent().unwrap_or(Path::new(".")).join(name);
            std::fs::read_to_string(&p)
                .map(Some)
                .map_err(|source| DriveCmdError::Io {
                    file: p.display().to_string(),
                    source,
                })
        }
    }
}

/// Figures of one simulated start.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DriveSummary {
    /// Empty-belt case.
    pub empty: bool,
    /// Conveyor resistance used [N].
    pub resistance_n: f64,
    /// Hopper shear used [N].
    pub shear_n: f64,
    /// Largest instantaneous phase current [A].
    pub inrush_peak_a: f64,
    /// Largest one-cycle RMS current [A].
    pub inrush_rms_a: f64,
    /// Motor run-up: time until the cycle RMS falls below 2 × rated current [s].
    pub motor_runup_s: Option<f64>,
    /// Time the belt starts to move [s].
    pub breakaway_s: Option<f64>,
    /// Time the belt reaches 95 % of 0.70 m/s [s].
    pub full_speed_s: Option<f64>,
    /// Steady belt speed (mean of the last second) [m/s].
    pub belt_speed_mps: f64,
    /// Steady RMS current [A].
    pub current_a: f64,
    /// Steady power factor.
    pub power_factor: f64,
    /// Steady active power [W].
    pub power_w: f64,
    /// Steady motor speed [rpm].
    pub motor_rpm: f64,
    /// Steady coupling slip.
    pub coupling_slip: f64,
    /// Oil temperature rise over the run [K].
    pub oil_rise_k: f64,
    /// Coupling slip heat over the run [J].
    pub slip_energy_j: f64,
    /// Energy-balance residual / electrical energy in.
    pub energy_balance_rel: f64,
    /// Electrical energy in [J].
    pub electrical_energy_j: f64,
}

/// One run: the samples and its summary.
#[derive(Debug, Clone)]
pub struct DriveRun {
    /// Samples every `dt_out_s`.
    pub samples: Vec<Outputs>,
    /// Figures.
    pub summary: DriveSummary,
    /// The drive parameters used.
    pub params: DriveParams,
    /// Where they came from.
    pub params_file: String,
    /// The scenario.
    pub scenario_file: String,
    /// Resistance that 45 A would need on the empty belt [N] (None if 45 A is below the
    /// model's no-load current).
    pub resistance_for_45a_n: Option<f64>,
    /// Model no-load current [A].
    pub no_load_current_a: f64,
    /// DIN 22101 empty-belt resistance of the scenario [N], if it has `[resistance]`.
    pub din_empty_n: Option<f64>,
    /// Steady current with the DIN 22101 empty-belt resistance [A].
    pub din_empty_current_a: Option<f64>,
    /// Note on where the resistance came from.
    pub resistance_source: String,
    /// Data-sheet targets achieved by the motor circuit in use.
    pub fit: Option<drivetrain::FitReport>,
}

/// Mean of `f` over the samples of the last `window_s`.
fn tail_mean(s: &[Outputs], window_s: f64, f: impl Fn(&Outputs) -> f64) -> f64 {
    let t_end = s.last().map(|o| o.t_s).unwrap_or(0.0);
    let v: Vec<f64> = s
        .iter()
        .filter(|o| o.t_s >= t_end - window_s)
        .map(f)
        .collect();
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Summarize a start.
pub fn summarize(
    s: &[Outputs],
    p: &DriveParams,
    empty: bool,
    resistance_n: f64,
    shear_n: f64,
) -> DriveSummary {
    let i_n = p.motor.datasheet.rated_current_a;
    let last = s.last().copied().unwrap_or_else(|| s[0]);
    let i_max = s.iter().map(|o| o.i_rms_cycle_a).fold(0.0, f64::max);
    let t_imax = s
        .iter()
        .find(|o| o.i_rms_cycle_a == i_max)
        .map(|o| o.t_s)
        .unwrap_or(0.0);
    let e = last.energy;
    DriveSummary {
        empty,
        resistance_n,
        shear_n,
        inrush_peak_a: last.i_peak_a,
        inrush_rms_a: i_max,
        motor_runup_s: s
            .iter()
            .find(|o| o.t_s > t_imax && o.i_rms_cycle_a < 2.0 * i_n)
            .map(|o| o.t_s),
        breakaway_s: s.iter().find(|o| o.v_belt_mps > 0.0).map(|o| o.t_s),
        full_speed_s: s
            .iter()
            .find(|o| o.v_belt_mps >= 0.95 * p.conveyor.nominal_speed_mps)
            .map(|o| o.t_s),
        belt_speed_mps: tail_mean(s, 1.0, |o| o.v_belt_mps),
        current_a: tail_mean(s, 1.0, |o| o.i_rms_a),
        power_factor: tail_mean(s, 1.0, |o| o.power_factor),
        power_w: tail_mean(s, 1.0, |o| o.p_w),
        motor_rpm: tail_mean(s, 1.0, |o| o.n_motor_rpm),
        coupling_slip: tail_mean(s, 1.0, |o| o.coupling_slip),
        oil_rise_k: last.oil_temp_c - p.coupling.ambient_c,
        slip_energy_j: e.coupling_slip_j,
        energy_balance_rel: e.balance_error_j() / e.electrical_in_j.max(1e-9),
        electrical_energy_j: e.electrical_in_j,
    }
}

/// Empty-belt resistance [N] that gives `current_a` in steady running (bisection on the
/// steady state), `None` if even a zero resistance draws more.
pub fn resistance_for_current(p: &DriveParams, current_a: f64) -> Option<f64> {
    let mut q = p.clone();
    q.load = LoadSpec::empty(0.0);
    let i0 = steady_running(&q, 0.0).ok()?.motor.current_a;
    if i0 >= current_a {
        return None;
    }
    let (mut a, mut b) = (0.0, 200e3);
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        q.load.resistance_n = m;
        match steady_running(&q, 0.0) {
            Ok(st) if st.motor.current_a < current_a => a = m,
            _ => b = m,
        }
    }
    Some(0.5 * (a + b))
}

/// Run `feeder drive` on a scenario.
pub fn run(sc: &Scenario, opts: &DriveOptions) -> Result<DriveRun> {
    for (name, v) in [("--t-end", opts.t_end_s), ("--dt", opts.dt_out_s)] {
        if !v.is_finite() || v <= 0.0 {
            return Err(DriveCmdError::Option(format!(
                "{name} must be a positive number, got {v}"
            )));
        }
    }
    for (name, v) in [
        ("--shear-kn", opts.shear_kn),
        ("--resistance-kn", opts.resistance_kn),
    ] {
        if let Some(v) = v {
            if !v.is_finite() || v < 0.0 {
                return Err(DriveCmdError::Option(format!(
                    "{name} must be ≥ 0, got {v}"
                )));
            }
        }
    }
    let (params, params_file) = load_drive_params(sc)?;
    let calc = if sc.resistance.is_some() {
        Some(feeder_model::calc::conveyor_resistance(sc)?)
    } else {
        None
    };
    let (resistance_n, resistance_source) = match (opts.resistance_kn, opts.empty, &calc) {
        (Some(r), _, _) => (r * 1e3, "--resistance-kn".to_string()),
        (None, true, _) => (
            SITE_EMPTY_FORCE_N,
            "seed 9.4 site empty-running force (cos φ 0.85 assumed)".to_string(),
        ),
        (None, false, Some(c)) => (
            c.used_n,
            match &c.override_source {
                Some(s) => format!("scenario [resistance] override: {s}"),
                None => "scenario DIN 22101 resistances".to_string(),
            },
        ),
        (None, false, None) => (
            45.82e3,
            "seed 8 conveyor resistances (scenario has no [resistance])".to_string(),
        ),
    };
    let shear_n = if opts.empty {
        0.0
    } else {
        opts.shear_kn.map(|k| k * 1e3).unwrap_or(SITE_SHEAR_N)
    };
    let load = LoadSpec {
        resistance_n,
        shear: ShearSpec::Constant { force_n: shear_n },
        speed_share: 0.0,
    };
    let samples =
        simulate_start(&params, &load, opts.t_end_s, opts.dt_out_s).map_err(|source| {
            DriveCmdError::Drive {
                file: params_file.clone(),
                source,
            }
        })?;
    let summary = summarize(&samples, &params, opts.empty, resistance_n, shear_n);
    let mut q = params.clone();
    q.load = LoadSpec::empty(0.0);
    let no_load_current_a = steady_running(&q, 0.0)
        .map(|s| s.motor.current_a)
        .unwrap_or(f64::NAN);
    Ok(DriveRun {
        samples,
        summary,
        resistance_for_45a_n: resistance_for_current(&params, SITE_EMPTY_CURRENT_A),
        no_load_current_a,
        din_empty_n: calc.as_ref().map(|c| c.empty_belt_n),
        fit: params
            .motor
            .circuit
            .and_then(|c| drivetrain::evaluate_circuit(&params.motor.datasheet, c).ok()),
        din_empty_current_a: calc.as_ref().and_then(|c| {
            let mut q = params.clone();
            q.load = LoadSpec::empty(c.empty_belt_n);
            steady_running(&q, 0.0).ok().map(|st| st.motor.current_a)
        }),
        params,
        params_file,
        scenario_file: sc.file(),
        resistance_source,
    })
}

/// The printed report.
///
/// Long because flat: one row per figure, in the printed order.
pub fn table(r: &DriveRun) -> Table {
    let s = &r.summary;
    let mut t = Table::new(format!(
        "feeder drive: DOL start, {} ({})",
        if s.empty { "empty belt" } else { "full hopper" },
        r.scenario_file
    ));
    let mut load = Section::new("Load");
    load.push(
        Row::new("conveyor resistance", "kN", s.resistance_n / 1e3)
            .note(r.resistance_source.clone()),
    );
    if !s.empty {
        load.push(
            Row::new("hopper shear", "kN", s.shear_n / 1e3)
                .seed(Some(90.89))
                .note("seed 9.4 site figure"),
        );
    }
    t.push(load);
    let mut st = Section::new("Start-up");
    st.push(
        Row::new(
            "inrush peak (instantaneous, any phase)",
            "A",
            s.inrush_peak_a,
        )
        .decimals(0)
        .note("DC offset at switch-on; data-sheet locked rotor 7.0 x I_N"),
    );
    st.push(Row::new("largest one-cycle RMS current", "A", s.inrush_rms_a).decimals(0));
    if let Some(v) = s.motor_runup_s {
        st.push(Row::new("motor run-up (RMS < 2 x I_N)", "s", v).decimals(2));
    }
    match s.breakaway_s {
        Some(v) => st.push(
            Row::new("belt breakaway after switch-on", "s", v)
                .decimals(2)
                .note("delay chamber fills the working circuit"),
        ),
        None => st
            .notes
            .push("the belt did not break away within the run".into()),
    }
    match s.full_speed_s {
        Some(v) => st.push(
            Row::new("time to full belt speed (95 % of 0.70 m/s)", "s", v)
                .decimals(2)
                .seed(if s.empty { None } else { Some(4.0) })
                .note("seed 10.4: 10 s -> 14 s (full hopper)"),
        ),
        None => st
            .notes
            .push("the belt did not reach 95 % of 0.70 m/s within the run".into()),
    }
    t.push(st);
    let mut run = Section::new("Steady running (mean of the last second)");
    let (i_site, p_site) = if s.empty {
        (SITE_EMPTY_CURRENT_A, 34.98)
    } else {
        (SITE_LOADED_CURRENT_A, 102.60)
    };
    run.push(
        Row::new("motor current (RMS)", "A", s.current_a)
            .seed(Some(i_site))
            .note(if s.empty {
                "site empty running"
            } else {
                "site start-up current"
            }),
    );
    run.push(
        Row::new("power factor", "", s.power_factor)
            .seed(Some(0.85))
            .decimals(3)
            .note("seed assumes 0.85; ours from the circuit"),
    );
    run.push(
        Row::new("active power", "kW", s.power_w / 1e3)
            .seed(Some(p_site))
            .note("seed: sqrt3 V I 0.85"),
    );
    run.push(
        Row::new("motor speed", "rpm", s.motor_rpm)
            .seed(Some(1493.0))
            .decimals(1),
    );
    run.push(
        Row::new("coupling slip", "%", 100.0 * s.coupling_slip)
            .decimals(2)
            .note("site assumes 97 % coupling efficiency"),
    );
    run.push(
        Row::new("belt speed", "m/s", s.belt_speed_mps)
            .seed(Some(0.70))
            .note("seed: zero-slip figure 1493 rpm / 91.57"),
    );
    run.push(
        Row::new("oil temperature rise over the run", "K", s.oil_rise_k)
            .decimals(2)
            .note(format!("slip heat {:.0} kJ", s.slip_energy_j / 1e3)),
    );
    run.push(
        Row::new("energy balance residual", "%", 100.0 * s.energy_balance_rel)
            .decimals(4)
            .note(format!(
                "of {:.2} MJ electrical",
                s.electrical_energy_j / 1e6
            )),
    );
    t.push(run);
    let mut phys = Section::new("What the site figures leave out");
    phys.push(
        Row::new("model no-load current", "A", r.no_load_current_a)
            .decimals(1)
            .note("magnetizing current of the fitted circuit"),
    );
    match r.resistance_for_45a_n {
        Some(f) => phys.push(
            Row::new("empty resistance that gives 45 A", "kN", f / 1e3)
                .seed(Some(47.01))
                .note("seed: 34.98 kW x 0.941 / 0.7 m/s with cos phi 0.85"),
        ),
        None => phys.notes.push(format!(
            "45 A is below the model's no-load current {:.1} A: no resistance gives it",
            r.no_load_current_a
        )),
    }
    if let Some(d) = r.din_empty_n {
        phys.push(
            Row::new("DIN 22101 empty-belt resistance", "kN", d / 1e3)
                .seed(Some(47.01))
                .note("feeder_model::calc, no material; seed: site back-calculation"),
        );
    }
    if let Some(i) = r.din_empty_current_a {
        phys.push(
            Row::new("steady current with that resistance", "A", i)
                .seed(Some(SITE_EMPTY_CURRENT_A))
                .note("site empty running"),
        );
    }
    phys.notes.push("the seed's constant cos phi = 0.85 overstates the light-load power: at 45 A this motor's current is mostly magnetizing".into());
    t.push(phys);
    if let Some(f) = &r.fit {
        let mut fs =
            Section::new("Motor equivalent circuit vs data sheet (reference-data §8 estimates)");
        for x in &f.targets {
            let (unit, scale) = if x.name.ends_with("_a") {
                ("A", 1.0)
            } else if x.name.ends_with("_nm") {
                ("N m", 1.0)
            } else if x.name.ends_with("_rpm") {
                ("rpm", 1.0)
            } else {
                ("%", 100.0)
            };
            fs.push(
                Row::new(x.name.clone(), unit, x.achieved * scale).note(format!(
                    "data sheet {:.4}, {:+.2} %",
                    x.target * scale,
                    100.0 * x.relative_error
                )),
            );
        }
        fs.notes.push("double-cage circuit fitted by Levenberg-Marquardt; no-load current and pf at 50 % pull against each other (a linear circuit cannot give both exactly)".into());
        t.push(fs);
    }
    t.header.push(format!(
        "drive parameters: {}; motor circuit fitted to the data sheet (reference-data §8 estimates)",
        r.params_file
    ));
    t
}

/// CSV with reference-data §7 columns plus internal states.
pub fn write_csv(path: &Path, s: &[Outputs]) -> Result<()> {
    let file = path.display().to_string();
    let err = |source| DriveCmdError::Csv {
        file: file.clone(),
        source,
    };
    feeder_model::atomic::write_with(path, |tmp| -> csv::Result<()> {
        let mut w = csv::Writer::from_path(tmp)?;
        w.write_record([
            "t_s",
            "i_motor_a",
            "v_line_v",
            "n_motor_rpm",
            "v_belt_mps",
            "p_kw",
            "f_shear_kn",
            "i_phase_a_a",
            "i_rms_cycle_a",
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
            "f_resistance_kn",
            "f_drive_kn",
            "f_belt_kn",
            "stuck",
        ])?;
        for o in s {
            let rec = [
                o.t_s,
                o.i_rms_a,
                o.v_line_v,
                o.n_motor_rpm,
                o.v_belt_mps,
                o.p_w / 1e3,
                o.f_shear_n / 1e3,
                o.i_phase_a_a,
                o.i_rms_cycle_a,
                o.q_var / 1e3,
                o.power_factor,
                o.torque_em_nm,
                o.torque_coupling_nm,
                o.coupling_slip,
                o.coupling_fill,
                o.oil_temp_c,
                o.n_turbine_rpm,
                o.v_pulley_mps,
                o.x_belt_m,
                o.f_resistance_n / 1e3,
                o.f_drive_n / 1e3,
                o.f_belt_n / 1e3,
                if o.stuck { 1.0 } else { 0.0 },
            ];
            w.write_record(rec.iter().map(|v| format!("{v}")))?;
        }
        w.flush()?;
        Ok(())
    })
    .map_err(err)
}

/// PNG: RMS current (site value marked) and belt speed against time.
pub fn plot(path: &Path, r: &DriveRun) -> Result<()> {
    use plotters::prelude::*;
    let file = path.display().to_string();
    let err = |m: String| DriveCmdError::Plot {
        file: file.clone(),
        message: m,
    };
    let s = &r.samples;
    let t1 = s.last().map(|o| o.t_s).unwrap_or(1.0);
    feeder_model::atomic::write_with(path, |tmp| -> std::io::Result<()> {
        // inside the write the messages alone; the error names the final path
        let e = |m: String| std::io::Error::other(m);
        let root = BitMapBackend::new(tmp, (1200, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
        let (top, bottom) = root.split_vertically(420);
        // the inrush (≈ 7 × I_N) would flatten the running current: clip at 2.5 × I_N
        let i_n = r.params.motor.datasheet.rated_current_a;
        let i_max = s
            .iter()
            .map(|o| o.i_rms_a)
            .fold(1.0, f64::max)
            .min(2.5 * i_n)
            * 1.05;
        let case = if r.summary.empty {
            "empty belt"
        } else {
            "full hopper"
        };
        let (head, top) = top.split_vertically(30);
        head.draw(&Text::new(
            format!("feeder drive: DOL start, {case}"),
            (12, 6),
            ("sans-serif", 20).into_font(),
        ))
        .map_err(|x| e(x.to_string()))?;
        let mut c =
            plot::time_chart(&top, t1, 0.0..i_max, "motor current RMS [A]", "").map_err(e)?;
        plot::line(
            &mut c,
            s.iter().map(|o| (o.t_s, o.i_rms_a.min(i_max))),
            BLUE,
            format!(
                "model (one-cycle RMS; inrush up to {:.0} A clipped)",
                r.summary.inrush_rms_a
            ),
        )
        .map_err(e)?;
        let site = if r.summary.empty {
            SITE_EMPTY_CURRENT_A
        } else {
            SITE_LOADED_CURRENT_A
        };
        plot::dashed(
            &mut c,
            (0.0, site),
            (t1, site),
            RED,
            format!("site {site} A"),
        )
        .map_err(e)?;
        plot::legend(&mut c, SeriesLabelPosition::UpperRight).map_err(e)?;
        let v_max = s.iter().map(|o| o.v_belt_mps).fold(0.75, f64::max) * 1.05;
        let mut c2 = plot::time_chart(
            &bottom,
            t1,
            0.0..v_max,
            "belt speed [m/s]",
            "time after switch-on [s]",
        )
        .map_err(e)?;
        plot::line(
            &mut c2,
            s.iter().map(|o| (o.t_s, o.v_belt_mps)),
            BLACK,
            "belt speed",
        )
        .map_err(e)?;
        plot::dashed(&mut c2, (0.0, 0.70), (t1, 0.70), RED, "0.70 m/s (seed)").map_err(e)?;
        plot::legend(&mut c2, SeriesLabelPosition::LowerRight).map_err(e)?;
        root.present().map_err(|x| e(x.to_string()))?;
        Ok(())
    })
    .map_err(|x| err(x.to_string()))
}

/// Output paths of the CLI.
#[derive(Debug, Clone, Default)]
pub struct DriveOutputs {
    /// CSV path.
    pub csv: Option<PathBuf>,
    /// PNG path.
    pub png: Option<PathBuf>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_full_hopper_and_empty_runs() {
        let sc = Scenario::default_builtin().unwrap();
        let r = run(
            &sc,
            &DriveOptions {
                t_end_s: 12.0,
                dt_out_s: 0.01,
                ..Default::default()
            },
        )
        .unwrap();
        let s = &r.summary;
        // 45.82 kN (cv014 override) + 90.89 kN; site 132 A within 5 %
        assert!((s.resistance_n - 45.82e3).abs() < 1.0);
        assert!((s.current_a / 132.0 - 1.0).abs() < 0.05, "{}", s.current_a);
        assert!(s.full_speed_s.is_some_and(|t| (3.0..=6.0).contains(&t)));
        let text = table(&r).to_string();
        assert!(text.contains("132.00") && text.contains("motor current"));
        let e = run(
            &sc,
            &DriveOptions {
                empty: true,
                t_end_s: 8.0,
                dt_out_s: 0.01,
                ..Default::default()
            },
        )
        .unwrap();
        // 47 kN × 0.7 m/s ≈ 33 kW: far more than 45 A (reference-data §8)
        assert!(e.summary.current_a > 55.0, "{}", e.summary.current_a);
        let dir = std::env::temp_dir().join(format!("feeder_drive_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("run.csv");
        write_csv(&csv, &e.samples).unwrap();
        let head = std::fs::read_to_string(&csv).unwrap();
        assert!(head.starts_with("t_s,i_motor_a,v_line_v,n_motor_rpm,v_belt_mps,p_kw,f_shear_kn"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_options_are_errors() {
        let sc = Scenario::default_builtin().unwrap();
        let e = run(
            &sc,
            &DriveOptions {
                t_end_s: f64::NAN,
                dt_out_s: 0.01,
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("--t-end"));
        let e = run(
            &sc,
            &DriveOptions {
                t_end_s: 1.0,
                dt_out_s: 0.01,
                shear_kn: Some(-1.0),
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("--shear-kn"));
    }
}
