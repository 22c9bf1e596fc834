//! `FeederDrive`: the drivetrain crate's [`Drive`] (supply → dq motor → fluid coupling →
//! gearbox → pulley → belt) as a co-simulation model.
//!
//! Inputs: belt shear force, conveyor resistance, supply voltage scale, contactor.
//! Outputs: RMS current, terminal voltage, power, power factor, speeds, torques, coupling
//! slip, fill and oil temperature, belt speed and forces, energy accounts.
//! Parameters: every scalar of `models/drive_110kw.toml` (data sheet, coupling, gearbox,
//! conveyor, solver) and every effect of [`Effect::catalogue`] as a switch plus its
//! parameters. The start values are the values of the TOML files compiled in (the same
//! files are shipped in `resources/`; the coupling's λ(s) table, which is not a scalar,
//! is read from there).
//!
//! Outputs are computed at the end of `exitInitializationMode` and of each `doStep` and held
//! until the next: no output depends instantaneously on an input (`dependencies=""`), so an
//! importer sees no algebraic loop.

use std::path::Path;
use std::sync::{Arc, Mutex};

use drivetrain::{Drive, DriveParams, Effect, Inputs, MotorCircuit, MotorDatasheet, Outputs};

use crate::Error;
use crate::model::{CoSimModel, ModelInfo};
use crate::variable::{
    Access, Causality, Variability, Variable, bool_output, bool_param, real_input, real_output,
    real_param,
};

/// Drive parameter file in `models/` and `resources/`.
pub const DRIVE_FILE: &str = "drive_110kw.toml";
/// Coupling parameter file referred to by [`DRIVE_FILE`].
pub const COUPLING_FILE: &str = "coupling_voith_487tss.toml";
use drivetrain::params::{
    BUILTIN_COUPLING_TOML as BUILTIN_COUPLING, BUILTIN_DRIVE_TOML as BUILTIN_DRIVE,
};

/// Value references of the inputs and outputs of `FeederDrive` (parameters are numbered
/// from [`vr::FIRST_PARAMETER`] in table order; look them up by name).
pub mod vr {
    /// Input: hopper shear force on the belt [N].
    pub const SHEAR_FORCE: u32 = 1;
    /// Input: supply voltage scale [1].
    pub const VOLTAGE_SCALE: u32 = 2;
    /// Input: conveyor resistance [N].
    pub const RESISTANCE: u32 = 3;
    /// Input (Boolean): main contactor closed.
    pub const CONTACTOR: u32 = 4;
    /// Output: reported RMS line current [A].
    pub const CURRENT_RMS: u32 = 100;
    /// Output: RMS over the last mains cycle [A].
    pub const CURRENT_RMS_CYCLE: u32 = 101;
    /// Output: instantaneous phase-a current [A].
    pub const CURRENT_PHASE_A: u32 = 102;
    /// Output: inrush peak so far [A].
    pub const CURRENT_PEAK: u32 = 103;
    /// Output: terminal line-line RMS voltage [V].
    pub const LINE_VOLTAGE: u32 = 104;
    /// Output: active power [W].
    pub const POWER: u32 = 105;
    /// Output: reactive power [var].
    pub const REACTIVE_POWER: u32 = 106;
    /// Output: power factor [1].
    pub const POWER_FACTOR: u32 = 107;
    /// Output: motor speed [rpm].
    pub const MOTOR_SPEED: u32 = 108;
    /// Output: electromagnetic torque [N·m].
    pub const EM_TORQUE: u32 = 109;
    /// Output: coupling torque [N·m].
    pub const COUPLING_TORQUE: u32 = 110;
    /// Output: coupling slip [1].
    pub const COUPLING_SLIP: u32 = 111;
    /// Output: coupling working fill [1].
    pub const COUPLING_FILL: u32 = 112;
    /// Output: oil temperature [°C].
    pub const OIL_TEMPERATURE: u32 = 113;
    /// Output (Boolean): oil above the fusible-plug temperature.
    pub const OIL_OVERTEMP: u32 = 114;
    /// Output: turbine speed [rpm].
    pub const TURBINE_SPEED: u32 = 115;
    /// Output: belt speed [m/s].
    pub const BELT_SPEED: u32 = 116;
    /// Output: belt travel [m].
    pub const BELT_POSITION: u32 = 117;
    /// Output: pulley surface speed [m/s].
    pub const PULLEY_SPEED: u32 = 118;
    /// Output: shear force acting [N].
    pub const SHEAR_ACTING: u32 = 119;
    /// Output: resistance acting [N].
    pub const RESISTANCE_ACTING: u32 = 120;
    /// Output: drive force at the pulley [N].
    pub const DRIVE_FORCE: u32 = 121;
    /// Output: belt force [N].
    pub const BELT_FORCE: u32 = 122;
    /// Output (Boolean): belt held by static friction.
    pub const BELT_STUCK: u32 = 123;
    /// Output: electrical energy in [J].
    pub const ENERGY_IN: u32 = 124;
    /// Output: work against the shear force [J].
    pub const ENERGY_SHEAR: u32 = 125;
    /// Output: energy balance error [J].
    pub const ENERGY_BALANCE: u32 = 126;
    /// First parameter value reference.
    pub const FIRST_PARAMETER: u32 = 1000;
}

/// Motor circuits already fitted in this process, by data sheet (a fit takes ≈ 30 ms; an
/// importer that resets or instantiates often should not pay it every time).
static FIT_CACHE: Mutex<Vec<(MotorDatasheet, MotorCircuit)>> = Mutex::new(Vec::new());

/// The drive as an FMU model.
#[derive(Debug, Clone)]
pub struct DriveModel {
    params: DriveParams,
    /// Catalogue effects with their switch.
    effects: Vec<(bool, Effect)>,
    shear_force_n: f64,
    resistance_n: f64,
    voltage_scale: f64,
    contactor_closed: bool,
    drive: Option<Box<Drive>>,
    out: Option<Outputs>,
}

/// A serialized FMU state of [`DriveModel`].
#[derive(serde::Serialize, serde::Deserialize)]
struct Snapshot {
    params: DriveParams,
    effects: Vec<(bool, Effect)>,
    shear_force_n: f64,
    resistance_n: f64,
    voltage_scale: f64,
    contactor_closed: bool,
    /// The running drive: its resolved parameters (with the fitted circuit) and state.
    drive: Option<(DriveParams, drivetrain::State)>,
    out: Option<Outputs>,
}

/// Parses the drive TOML and its coupling file.
pub fn parse_params(
    drive_toml: &str,
    coupling_toml: &str,
    file: &str,
) -> Result<DriveParams, Error> {
    DriveParams::from_toml(drive_toml, Some(coupling_toml)).map_err(|e| Error::Parse {
        file: file.to_owned(),
        msg: e.to_string(),
    })
}

/// The parameters of the TOML files compiled into the library (`models/`).
pub fn builtin_params() -> Result<DriveParams, Error> {
    parse_params(
        BUILTIN_DRIVE,
        BUILTIN_COUPLING,
        "models/drive_110kw.toml (built in)",
    )
}

fn effect_list(params: &DriveParams) -> Vec<(bool, Effect)> {
    Effect::catalogue()
        .into_iter()
        .map(
            |e| match params.effects.iter().find(|x| x.name() == e.name()) {
                Some(x) => (true, x.clone()),
                None => (false, e),
            },
        )
        .collect()
}

impl DriveModel {
    /// A model on `params` (inputs at the TOML's load values, contactor closed).
    pub fn from_params(params: DriveParams) -> Self {
        let (shear, res) = (params.load.shear_at(0.7, 0.0), params.load.resistance_n);
        DriveModel {
            effects: effect_list(&params),
            params,
            shear_force_n: shear,
            resistance_n: res,
            voltage_scale: 1.0,
            contactor_closed: true,
            drive: None,
            out: None,
        }
    }

    /// The parameters as the importer set them (effects not yet merged in).
    pub fn params(&self) -> &DriveParams {
        &self.params
    }

    /// The running drive (after initialization).
    pub fn drive(&self) -> Option<&Drive> {
        self.drive.as_deref()
    }

    /// Outputs at the last communication point (after initialization).
    pub fn outputs(&self) -> Option<&Outputs> {
        self.out.as_ref()
    }

    fn inputs(&self) -> Inputs {
        Inputs {
            shear_force_n: Some(self.shear_force_n),
            resistance_n: Some(self.resistance_n),
            voltage_scale: self.voltage_scale,
            contactor_closed: self.contactor_closed,
        }
    }

    /// `f` of the outputs at the last communication point; 0 before initialization (never
    /// observed: the layer refuses gets before initialization mode).
    fn o<T: Default>(&self, f: impl Fn(&Outputs) -> T) -> T {
        self.out.as_ref().map(f).unwrap_or_default()
    }
}

type PGet = fn(&DriveParams) -> f64;
type PSet = fn(&mut DriveParams, f64);

/// One scalar parameter of [`DriveParams`]: name, unit, bounds, description, accessors.
struct P(
    &'static str,
    &'static str,
    f64,
    f64,
    &'static str,
    PGet,
    PSet,
);

/// `p!(name, unit, min, max, field of DriveParams, description)`: one row of the table, its
/// getter and setter made from the field path.
macro_rules! p {
    ($name:literal, $unit:literal, $lo:expr, $hi:expr, $($field:ident).+ $([$i:literal])?, $desc:literal) => {
        P(
            $name,
            $unit,
            $lo,
            $hi,
            $desc,
            |p| p.$($field).+$([$i])?,
            |p, x| p.$($field).+$([$i])? = x,
        )
    };
}

/// The scalar parameters of FeederDrive: one row each.
#[rustfmt::skip]
fn scalar_params() -> Vec<P> {
    vec![
        // supply
        p!("supply.line_voltage_v", "V", 10.0, 1e5, supply.line_voltage_v, "Supply line-line RMS voltage (seed 9.4: 525 V)"),
        p!("supply.frequency_hz", "Hz", 1.0, 1000.0, supply.frequency_hz, "Supply frequency (50 Hz; must equal motor.frequency_hz)"),
        p!("supply.switch_angle_deg", "deg", -360.0, 360.0, supply.switch_angle_deg, "Phase-a voltage angle at switch-on (90 deg = voltage zero, largest DC offset in phase a)"),
        // motor data sheet
        p!("motor.rated_power_w", "W", 100.0, 1e8, motor.datasheet.rated_power_w, "Rated shaft power (seed 8.1: 110 kW)"),
        p!("motor.line_voltage_v", "V", 10.0, 1e5, motor.datasheet.line_voltage_v, "Rated line-line voltage of the data sheet (525 V)"),
        p!("motor.frequency_hz", "Hz", 1.0, 1000.0, motor.datasheet.frequency_hz, "Rated frequency of the data sheet (50 Hz)"),
        p!("motor.rated_speed_rpm", "rpm", 1.0, 1e5, motor.datasheet.rated_speed_rpm, "Rated speed (ESTIMATE 1490 rpm, reference-data §8); must be below synchronous speed"),
        p!("motor.rated_current_a", "A", 1e-3, 1e6, motor.datasheet.rated_current_a, "Rated line current (ESTIMATE 147 A, 142-152)"),
        p!("motor.efficiency_100", "1", 0.3, 0.999, motor.datasheet.efficiency[0], "Efficiency at 100 % load (ESTIMATE 0.955)"),
        p!("motor.efficiency_75", "1", 0.3, 0.999, motor.datasheet.efficiency[1], "Efficiency at 75 % load (ESTIMATE 0.956)"),
        p!("motor.efficiency_50", "1", 0.3, 0.999, motor.datasheet.efficiency[2], "Efficiency at 50 % load (ESTIMATE 0.950)"),
        p!("motor.power_factor_100", "1", 0.05, 0.999, motor.datasheet.power_factor[0], "Power factor at 100 % load (ESTIMATE 0.86)"),
        p!("motor.power_factor_75", "1", 0.05, 0.999, motor.datasheet.power_factor[1], "Power factor at 75 % load (ESTIMATE 0.83)"),
        p!("motor.power_factor_50", "1", 0.05, 0.999, motor.datasheet.power_factor[2], "Power factor at 50 % load (ESTIMATE 0.75)"),
        p!("motor.no_load_current_ratio", "1", 0.05, 0.9, motor.datasheet.no_load_current_ratio, "No-load current / rated current (ESTIMATE 0.30, 0.25-0.35)"),
        p!("motor.locked_rotor_current_ratio", "1", 2.0, 15.0, motor.datasheet.locked_rotor_current_ratio, "Locked-rotor current / rated (ESTIMATE 7.0, 6.5-7.8)"),
        p!("motor.locked_rotor_torque_ratio", "1", 0.3, 5.0, motor.datasheet.locked_rotor_torque_ratio, "Locked-rotor torque / rated (ESTIMATE 2.4, 2.0-2.8)"),
        p!("motor.breakdown_torque_ratio", "1", 1.2, 6.0, motor.datasheet.breakdown_torque_ratio, "Breakdown torque / rated (ESTIMATE 2.8, 2.5-3.2)"),
        p!("motor.friction_windage_w", "W", 0.0, 1e7, motor.datasheet.friction_windage_w, "Friction and windage loss at rated speed (ESTIMATE 660 W; at most 10 % of rated power)"),
        p!("motor.inertia_kgm2", "kg.m2", 1e-4, 1e4, motor.datasheet.inertia_kgm2, "Rotor inertia (ESTIMATE 1.8 kg m2, 1.5-2.2)"),
        // coupling
        p!("coupling.diameter_m", "m", 0.05, 3.0, coupling.diameter_m, "Profile diameter D (size 487: 0.487 m)"),
        p!("coupling.oil_density_kg_m3", "kg/m3", 500.0, 1500.0, coupling.oil_density_kg_m3, "Oil density (ISO VG 32, ESTIMATE 870)"),
        p!("coupling.fill_exponent", "1", 0.5, 4.0, coupling.fill_exponent, "Exponent of the fill law lambda ~ f^n (ESTIMATE 2)"),
        p!("coupling.initial_fill", "1", 0.05, 1.0, coupling.initial_fill, "Working-circuit fill at standstill (ESTIMATE 0.5, 0.3-0.8)"),
        p!("coupling.delay_tau_s", "s", 1e-3, 600.0, coupling.delay_tau_s, "Delay-chamber drain time constant at full speed (ESTIMATE 3 s)"),
        p!("coupling.primary_inertia_kgm2", "kg.m2", 0.0, 1e3, coupling.primary_inertia_kgm2, "Primary (pump) inertia (ESTIMATE 1.2)"),
        p!("coupling.secondary_inertia_kgm2", "kg.m2", 1e-4, 1e3, coupling.secondary_inertia_kgm2, "Secondary (turbine) inertia (ESTIMATE 0.8)"),
        p!("coupling.heat_capacity_j_k", "J/K", 100.0, 1e8, coupling.heat_capacity_j_k, "Heat capacity of oil + housing (ESTIMATE 65 kJ/K)"),
        p!("coupling.cooling_w_k", "W/K", 0.0, 1e5, coupling.cooling_w_k, "Heat transfer to ambient (ESTIMATE 110 W/K)"),
        p!("coupling.ambient_c", "degC", -60.0, 100.0, coupling.ambient_c, "Ambient and initial oil temperature"),
        p!("coupling.fusible_plug_c", "degC", 50.0, 300.0, coupling.fusible_plug_c, "Fusible plug temperature (140 degC)"),
        // gearbox
        p!("gearbox.ratio", "1", 1.0, 1e4, gearbox.ratio, "Gear ratio (seed 8.1: 91.57)"),
        p!("gearbox.efficiency", "1", 0.5, 1.0, gearbox.efficiency, "Efficiency in the power-flow direction (seed: 0.97)"),
        p!("gearbox.input_inertia_kgm2", "kg.m2", 0.0, 1e3, gearbox.input_inertia_kgm2, "Inertia at the input shaft (ESTIMATE 0.3)"),
        p!("gearbox.smoothing_torque_nm", "N.m", 1e-6, 1e4, gearbox.smoothing_torque_nm, "Width of the smooth forward/reverse efficiency switch"),
        // conveyor
        p!("conveyor.pulley_diameter_m", "m", 0.05, 5.0, conveyor.pulley_diameter_m, "Drive pulley diameter (seed Table 10: 0.820 m)"),
        p!("conveyor.pulley_inertia_kgm2", "kg.m2", 0.0, 1e5, conveyor.pulley_inertia_kgm2, "Pulley inertia (ESTIMATE 220, 150-300)"),
        p!("conveyor.belt_mass_kg_m", "kg/m", 0.0, 1e3, conveyor.belt_mass_kg_m, "Belt mass per metre (ESTIMATE 60, 50-70)"),
        p!("conveyor.belt_loop_m", "m", 0.0, 1e5, conveyor.belt_loop_m, "Belt loop length (36 m)"),
        p!("conveyor.load_mass_kg_m", "kg/m", 0.0, 1e5, conveyor.load_mass_kg_m, "Bulk load per metre on the belt (1190: 3000 t/h at 0.7 m/s)"),
        p!("conveyor.load_length_m", "m", 0.0, 1e5, conveyor.load_length_m, "Loaded length (16 m)"),
        p!("conveyor.nominal_speed_mps", "m/s", 0.01, 20.0, conveyor.nominal_speed_mps, "Nominal belt speed (0.70 m/s)"),
        // solver
        p!("solver.max_substep_s", "s", 1e-7, 5e-3, solver.max_substep_s, "Largest RK4 sub-step (1 ms)"),
        p!("solver.inrush_substep_s", "s", 1e-7, 5e-3, solver.inrush_substep_s, "RK4 sub-step during the inrush window (50 us)"),
        p!("solver.inrush_window_s", "s", 0.0, 10.0, solver.inrush_window_s, "Inrush window after switch-on (0.1 s)"),
        p!("solver.rms_window_s", "s", 1e-3, 10.0, solver.rms_window_s, "Window of the RMS current (0.02 s = one mains cycle)"),
        p!("solver.stick_velocity_mps", "m/s", 1e-9, 1e-2, solver.stick_velocity_mps, "Stick band of the Coulomb load (1e-4 m/s)"),
    ]
}

/// Interns a generated variable name: each distinct name is allocated once per process (the
/// effect catalogue is fixed, so this is a bounded set), every later table reuses it.
fn static_name(name: String) -> &'static str {
    static NAMES: Mutex<Vec<&'static str>> = Mutex::new(Vec::new());
    let mut names = NAMES.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(n) = names.iter().find(|n| **n == name) {
        return n;
    }
    let n: &'static str = Box::leak(name.into_boxed_str());
    names.push(n);
    n
}

fn out(
    name: &'static str,
    vr: u32,
    unit: &'static str,
    desc: &'static str,
    get: fn(&Outputs) -> f64,
) -> Variable<DriveModel> {
    real_output(name, vr, unit, desc, move |m: &DriveModel| m.o(get), vec![])
}

impl CoSimModel for DriveModel {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "FeederDrive",
        description: "Belt feeder drive: 525 V supply, 110 kW induction motor (dq model), Voith 487 TSS \
                      fluid coupling, 91.57:1 gearbox, 820 mm pulley, belt and load (drivetrain crate)",
        guid: "{c0f7e3a2-5b8d-4c61-8e9f-2a4d6b1c3e70}",
        default_stop_time_s: 20.0,
        default_step_s: 1e-3,
        max_step_s: 100.0,
        resource_files: &[DRIVE_FILE, COUPLING_FILE],
        notes: "<h2>Model</h2>\n<p>Direct-on-line start of the belt feeder drive of the case study \
                (hopper belt feeder CV014): a 525 V supply with source impedance; a 110 kW \
                four-pole induction motor as a dq model with a double-cage rotor fitted to its data \
                sheet (rated current, efficiency and power factor at part load, locked-rotor \
                current and torque, breakdown torque); a Voith 487 TSS fluid coupling with \
                delay-chamber fill law and slip characteristic; the 91.57:1 gearbox; the 820 mm \
                drive pulley; the belt and load as one translating mass against the belt \
                shear and conveyor resistance given as inputs. Its parameters are the data sheets \
                in <code>resources/</code> (drive_110kw.toml, coupling_voith_487tss.toml); each \
                parameter's description names its source.</p>\n\
                <h2>Assumptions and validity</h2>\n<ul><li>Balanced three-phase supply; no \
                saturation of the main flux beyond the fitted magnetizing reactance.</li>\
                <li>The coupling oil starts at its set temperature; the optional effects \
                (<code>effects.*</code>) add what the base model leaves out: voltage sag, slower \
                fill, breakaway friction, a soft belt, meter lag, hopper drawdown, cold oil, a \
                changed magnetizing reactance.</li><li>Valid from standstill to steady running at \
                up to the rated motor load; the belt force inputs are the loads at the belt, \
                positive resisting motion.</li></ul>\n\
                <h2>Reference data</h2>\n<p>Checked against the site running currents of CV014: \
                132 A with a full hopper, 45 A with an empty belt (power factor 0.85), with the \
                shear force 90.89 kN and the conveyor resistance 45.82 kN back-calculated from \
                the site; <code>feeder startup</code> prints the model's figures beside these \
                (docs/startup.md, docs/validation.md of the feeder project).</p>",
        icon_rgb: 0x1f4e79,
    };

    // One entry per FMU variable in value-reference order: a flat declarative table, kept in
    // one piece so that every variable is read beside its reference, unit and description.
    fn variables() -> Vec<Variable<Self>> {
        // Start values: the compiled-in TOMLs. They parse (a unit test checks), so the
        // fallback to the library defaults is never used in practice.
        let d = builtin_params().unwrap_or_default();
        let d_model = DriveModel::from_params(d.clone());
        let mut v = vec![
            real_input(
                "belt_shear_force_n",
                vr::SHEAR_FORCE,
                "N",
                d_model.shear_force_n,
                Some(0.0),
                Some(1e8),
                "Hopper shear force on the belt, a magnitude resisting motion (start: the TOML's \
                 site value 90.89 kN)",
                |m: &Self| m.shear_force_n,
                |m: &mut Self, x| {
                    m.shear_force_n = x;
                    Ok(())
                },
            ),
            real_input(
                "supply_voltage_scale",
                vr::VOLTAGE_SCALE,
                "1",
                1.0,
                Some(0.0),
                Some(1.5),
                "Supply voltage / rated supply voltage",
                |m: &Self| m.voltage_scale,
                |m: &mut Self, x| {
                    m.voltage_scale = x;
                    Ok(())
                },
            ),
            real_input(
                "load_resistance_n",
                vr::RESISTANCE,
                "N",
                d_model.resistance_n,
                Some(0.0),
                Some(1e8),
                "Conveyor resistance without the hopper shear (start: 45.82 kN, seed 8 / DIN 22101)",
                |m: &Self| m.resistance_n,
                |m: &mut Self, x| {
                    m.resistance_n = x;
                    Ok(())
                },
            ),
            Variable {
                name: "contactor_closed",
                vr: vr::CONTACTOR,
                causality: Causality::Input,
                variability: Variability::Discrete,
                description: "Main contactor closed (true at t = 0: direct-on-line start)".into(),
                access: Access::Boolean {
                    get: Arc::new(|m: &Self| m.contactor_closed),
                    set: Some(Arc::new(|m: &mut Self, x| {
                        m.contactor_closed = x;
                        Ok(())
                    })),
                    start: Some(true),
                },
                depends_on: vec![],
            },
            out(
                "motor_current_rms_a",
                vr::CURRENT_RMS,
                "A",
                "Reported RMS line current (one mains cycle sliding, or the meter window of effect meter_lag)",
                |o| o.i_rms_a,
            ),
            out(
                "motor_current_cycle_rms_a",
                vr::CURRENT_RMS_CYCLE,
                "A",
                "RMS line current over the last mains cycle",
                |o| o.i_rms_cycle_a,
            ),
            out(
                "phase_a_current_a",
                vr::CURRENT_PHASE_A,
                "A",
                "Instantaneous phase-a current",
                |o| o.i_phase_a_a,
            ),
            out(
                "inrush_peak_current_a",
                vr::CURRENT_PEAK,
                "A",
                "Largest instantaneous phase current so far",
                |o| o.i_peak_a,
            ),
            out(
                "terminal_line_voltage_v",
                vr::LINE_VOLTAGE,
                "V",
                "Terminal line-line RMS voltage",
                |o| o.v_line_v,
            ),
            out(
                "power_w",
                vr::POWER,
                "W",
                "Active power at the terminals",
                |o| o.p_w,
            ),
            out(
                "reactive_power_var",
                vr::REACTIVE_POWER,
                "var",
                "Reactive power at the terminals",
                |o| o.q_var,
            ),
            out(
                "power_factor",
                vr::POWER_FACTOR,
                "1",
                "Power factor P/S (from the physics)",
                |o| o.power_factor,
            ),
            out(
                "motor_speed_rpm",
                vr::MOTOR_SPEED,
                "rpm",
                "Motor speed",
                |o| o.n_motor_rpm,
            ),
            out(
                "motor_torque_nm",
                vr::EM_TORQUE,
                "N.m",
                "Electromagnetic torque",
                |o| o.torque_em_nm,
            ),
            out(
                "coupling_torque_nm",
                vr::COUPLING_TORQUE,
                "N.m",
                "Fluid coupling torque",
                |o| o.torque_coupling_nm,
            ),
            out(
                "coupling_slip",
                vr::COUPLING_SLIP,
                "1",
                "Coupling slip (w_p - w_t)/w_p",
                |o| o.coupling_slip,
            ),
            out(
                "coupling_fill",
                vr::COUPLING_FILL,
                "1",
                "Working-circuit fill fraction",
                |o| o.coupling_fill,
            ),
            out(
                "oil_temperature_degc",
                vr::OIL_TEMPERATURE,
                "degC",
                "Coupling oil temperature",
                |o| o.oil_temp_c,
            ),
            bool_output(
                "oil_overtemperature",
                vr::OIL_OVERTEMP,
                "Oil at or above the fusible-plug temperature",
                |m: &Self| m.o(|o| o.oil_overtemp),
            ),
            out(
                "turbine_speed_rpm",
                vr::TURBINE_SPEED,
                "rpm",
                "Turbine (gearbox input) speed",
                |o| o.n_turbine_rpm,
            ),
            out(
                "belt_speed_mps",
                vr::BELT_SPEED,
                "m/s",
                "Belt (load) speed",
                |o| o.v_belt_mps,
            ),
            out(
                "belt_position_m",
                vr::BELT_POSITION,
                "m",
                "Belt travel since t = 0",
                |o| o.x_belt_m,
            ),
            out(
                "pulley_speed_mps",
                vr::PULLEY_SPEED,
                "m/s",
                "Pulley surface speed",
                |o| o.v_pulley_mps,
            ),
            out(
                "shear_force_acting_n",
                vr::SHEAR_ACTING,
                "N",
                "Hopper shear force acting (breakaway/drawdown applied; holding share at standstill)",
                |o| o.f_shear_n,
            ),
            out(
                "resistance_acting_n",
                vr::RESISTANCE_ACTING,
                "N",
                "Conveyor resistance acting",
                |o| o.f_resistance_n,
            ),
            out(
                "drive_force_n",
                vr::DRIVE_FORCE,
                "N",
                "Drive force at the pulley",
                |o| o.f_drive_n,
            ),
            out(
                "belt_force_n",
                vr::BELT_FORCE,
                "N",
                "Belt spring force (= drive force when rigid)",
                |o| o.f_belt_n,
            ),
            bool_output(
                "belt_stuck",
                vr::BELT_STUCK,
                "Belt held by static friction",
                |m: &Self| m.o(|o| o.stuck),
            ),
            out(
                "energy.electrical_in_j",
                vr::ENERGY_IN,
                "J",
                "Electrical energy in since t = 0",
                |o| o.energy.electrical_in_j,
            ),
            out(
                "energy.shear_work_j",
                vr::ENERGY_SHEAR,
                "J",
                "Work done against the hopper shear",
                |o| o.energy.shear_work_j,
            ),
            out(
                "energy.balance_error_j",
                vr::ENERGY_BALANCE,
                "J",
                "Energy in - (losses + load work + stored energy): integration error",
                |o| o.energy.balance_error_j(),
            ),
        ];
        let mut next = vr::FIRST_PARAMETER;
        for P(name, unit, lo, hi, desc, get, set) in scalar_params() {
            v.push(real_param(
                name,
                next,
                unit,
                get(&d),
                Some(lo),
                Some(hi),
                desc,
                move |m: &Self| get(&m.params),
                move |m: &mut Self, x| {
                    set(&mut m.params, x);
                    Ok(())
                },
            ));
            next += 1;
        }
        v.push(Variable {
            name: "motor.poles",
            vr: next,
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            description: "Number of poles (4)".into(),
            access: Access::Integer {
                get: Arc::new(|m: &Self| m.params.motor.datasheet.poles as i32),
                set: Some(Arc::new(|m: &mut Self, x: i32| {
                    m.params.motor.datasheet.poles = u32::try_from(x).map_err(|_| "must be > 0")?;
                    Ok(())
                })),
                start: Some(d.motor.datasheet.poles as i32),
                min: Some(2),
                max: Some(48),
            },
            depends_on: vec![],
        });
        next += 1;
        // effects: a switch and the parameters of each
        for (k, (on, e)) in d_model.effects.iter().enumerate() {
            let switch_name = static_name(format!("effects.{}.enabled", e.name()));
            v.push(bool_param(
                switch_name,
                next,
                *on,
                format!(
                    "Effect {} on (drivetrain::Effect; diagnosis catalogue)",
                    e.name()
                ),
                move |m: &Self| m.effects[k].0,
                move |m: &mut Self, x| {
                    m.effects[k].0 = x;
                    Ok(())
                },
            ));
            next += 1;
            let values = e.params();
            for (j, b) in e.bounds().iter().enumerate() {
                let name = static_name(format!("effects.{}.{}", e.name(), b.name));
                v.push(real_param(
                    name,
                    next,
                    b.unit,
                    values[j],
                    Some(b.min),
                    Some(b.max),
                    format!(
                        "Parameter {} of effect {} (used when the effect is enabled)",
                        b.name,
                        e.name()
                    ),
                    move |m: &Self| m.effects[k].1.params()[j],
                    move |m: &mut Self, x| {
                        let mut p = m.effects[k].1.params();
                        p[j] = x;
                        m.effects[k].1.set_params(&p).map_err(|e| e.to_string())
                    },
                ));
                next += 1;
            }
        }
        v
    }

    fn new(resources: Option<&Path>) -> Result<Self, Error> {
        let params = match resources {
            Some(dir) => {
                let read = |f: &str| {
                    let p = dir.join(f);
                    std::fs::read_to_string(&p).map_err(|e| Error::Io { path: p, source: e })
                };
                parse_params(
                    &read(DRIVE_FILE)?,
                    &read(COUPLING_FILE)?,
                    &dir.join(DRIVE_FILE).display().to_string(),
                )?
            }
            None => builtin_params()?,
        };
        Ok(DriveModel::from_params(params))
    }

    fn duplicate(&self) -> Result<Self, Error> {
        Ok(self.clone())
    }

    const CAN_SERIALIZE_STATE: bool = true;

    /// JSON of the parameters, the inputs and, once running, the drive's resolved parameters
    /// and its `drivetrain::State` (floats round-trip exactly).
    fn serialize_state(&self) -> Result<Vec<u8>, Error> {
        let snap = Snapshot {
            params: self.params.clone(),
            effects: self.effects.clone(),
            shear_force_n: self.shear_force_n,
            resistance_n: self.resistance_n,
            voltage_scale: self.voltage_scale,
            contactor_closed: self.contactor_closed,
            drive: self.drive.as_ref().map(|d| (d.params().clone(), d.state())),
            out: self.out,
        };
        serde_json::to_vec(&snap).map_err(|e| Error::Model(format!("serializing the state: {e}")))
    }

    fn deserialize_state(&self, bytes: &[u8]) -> Result<Self, Error> {
        let snap: Snapshot = serde_json::from_slice(bytes)
            .map_err(|e| Error::Model(format!("FeederDrive state: {e}")))?;
        let drive = match &snap.drive {
            None => None,
            Some((p, st)) => {
                let mut d =
                    Drive::new(p).map_err(|e| Error::Model(format!("FeederDrive state: {e}")))?;
                d.restore(st)
                    .map_err(|e| Error::Model(format!("FeederDrive state: {e}")))?;
                Some(Box::new(d))
            }
        };
        Ok(DriveModel {
            params: snap.params,
            effects: snap.effects,
            shear_force_n: snap.shear_force_n,
            resistance_n: snap.resistance_n,
            voltage_scale: snap.voltage_scale,
            contactor_closed: snap.contactor_closed,
            drive,
            out: snap.out,
        })
    }

    fn exit_initialization(&mut self, start_time_s: f64) -> Result<(), Error> {
        let mut p = self.params.clone();
        p.effects = self
            .effects
            .iter()
            .filter(|(on, _)| *on)
            .map(|(_, e)| e.clone())
            .collect();
        if p.motor.circuit.is_none() {
            let cache = FIT_CACHE.lock().unwrap_or_else(|e| e.into_inner());
            if let Some((_, c)) = cache.iter().find(|(ds, _)| *ds == p.motor.datasheet) {
                p.motor.circuit = Some(*c);
            }
        }
        let mut drive = Drive::new(&p).map_err(|e| Error::Parameter {
            name: "FeederDrive".into(),
            msg: e.to_string(),
        })?;
        if p.motor.circuit.is_none() {
            let mut cache = FIT_CACHE.lock().unwrap_or_else(|e| e.into_inner());
            if cache.len() > 16 {
                cache.clear();
            }
            if let Some(c) = drive.params().motor.circuit {
                cache.push((p.motor.datasheet.clone(), c));
            }
        }
        drive
            .set_inputs(&self.inputs())
            .map_err(|e| Error::Model(e.to_string()))?;
        let _ = start_time_s; // the drive's clock starts at 0; the layer keeps the FMI time
        self.out = Some(drive.outputs());
        self.drive = Some(Box::new(drive));
        Ok(())
    }

    fn do_step(&mut self, _t_s: f64, h_s: f64) -> Result<(), Error> {
        let inputs = self.inputs();
        let drive = self
            .drive
            .as_mut()
            .ok_or_else(|| Error::Model("not initialized".into()))?;
        drive
            .set_inputs(&inputs)
            .map_err(|e| Error::Model(e.to_string()))?;
        drive.step(h_s).map_err(|e| Error::Model(e.to_string()))?;
        self.out = Some(drive.outputs());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_tomls_parse_and_starts_match_them() {
        let d = builtin_params().unwrap();
        let vars = DriveModel::variables();
        let find = |n: &str| vars.iter().find(|v| v.name == n).unwrap();
        let start = |n: &str| match &find(n).access {
            Access::Real { start, .. } => start.unwrap(),
            _ => panic!("{n} not real"),
        };
        // figures of the seed / reference-data §1, §8 as written in models/drive_110kw.toml
        assert_eq!(start("motor.rated_power_w"), 110e3);
        assert_eq!(start("gearbox.ratio"), 91.57);
        assert_eq!(start("conveyor.pulley_diameter_m"), 0.820);
        assert_eq!(start("supply.line_voltage_v"), 525.0);
        assert_eq!(start("belt_shear_force_n"), 90.89e3);
        assert_eq!(start("load_resistance_n"), 45.82e3);
        assert_eq!(start("coupling.diameter_m"), d.coupling.diameter_m);
        // every effect of the catalogue has a switch
        for e in Effect::catalogue() {
            assert!(
                vars.iter()
                    .any(|v| v.name == format!("effects.{}.enabled", e.name()))
            );
        }
        // unique value references
        let mut seen = std::collections::HashSet::new();
        assert!(vars.iter().all(|v| seen.insert(v.vr)));
    }

    #[test]
    fn every_start_value_is_within_its_bounds() {
        for v in DriveModel::variables() {
            if let Access::Real {
                start: Some(s),
                min,
                max,
                ..
            } = &v.access
            {
                assert!(min.is_none_or(|lo| *s >= lo), "{} = {s} < min", v.name);
                assert!(max.is_none_or(|hi| *s <= hi), "{} = {s} > max", v.name);
            }
        }
    }
}
