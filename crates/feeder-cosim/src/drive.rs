//! The drive side of the co-simulation: the same model either through `FeederDrive.fmu`
//! (the Rust `fmi` crate, what users of the FMU get) or in process (`drivetrain::Drive`).

use std::path::Path;

use drivetrain::{Drive, DriveParams, Inputs, Outputs};

use super::CoSimError;
use super::fmu_slave::FmuSlave;

/// What the master reads from the drive at each communication point (SI units; the
/// outputs of `FeederDrive.fmu` of the same names). Not `drivetrain::Outputs`: this is the
/// FMU's flat output set, which both drive paths must fill the same way — the in-process
/// drive maps its `Outputs` onto it (the energy account as its three FMU outputs), the FMU
/// path reads it by value reference.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct DriveSignals {
    /// Reported RMS line current [A] (one mains cycle, or the meter window).
    pub i_rms_a: f64,
    /// RMS over the last mains cycle [A].
    pub i_rms_cycle_a: f64,
    /// Instantaneous phase-a current [A].
    pub i_phase_a_a: f64,
    /// Largest instantaneous phase current so far [A].
    pub i_peak_a: f64,
    /// Terminal line-line RMS voltage [V].
    pub v_line_v: f64,
    /// Active power [W].
    pub p_w: f64,
    /// Reactive power [var].
    pub q_var: f64,
    /// Power factor [-].
    pub power_factor: f64,
    /// Motor speed [rpm].
    pub n_motor_rpm: f64,
    /// Electromagnetic torque [N·m].
    pub torque_em_nm: f64,
    /// Coupling torque [N·m].
    pub torque_coupling_nm: f64,
    /// Coupling slip [-].
    pub coupling_slip: f64,
    /// Working-circuit fill [-].
    pub coupling_fill: f64,
    /// Oil temperature [°C].
    pub oil_temp_c: f64,
    /// Turbine speed [rpm].
    pub n_turbine_rpm: f64,
    /// Belt speed [m/s].
    pub v_belt_mps: f64,
    /// Belt travel [m].
    pub x_belt_m: f64,
    /// Pulley surface speed [m/s].
    pub v_pulley_mps: f64,
    /// Shear force acting on the belt in the drive (the holding share while stuck) [N].
    pub f_shear_acting_n: f64,
    /// Resistance acting [N].
    pub f_resistance_acting_n: f64,
    /// Drive force at the pulley [N].
    pub f_drive_n: f64,
    /// Belt (spring) force [N].
    pub f_belt_n: f64,
    /// Belt held by static friction.
    pub stuck: bool,
    /// Electrical energy in at the terminals since t = 0 [J].
    pub e_in_j: f64,
    /// Work done by the belt against the hopper shear since t = 0 [J] (integrated inside
    /// the drive at its sub-step resolution).
    pub e_shear_j: f64,
    /// Energy-balance residual of the drive [J].
    pub e_balance_j: f64,
}

impl DriveSignals {
    fn from_outputs(o: &Outputs) -> Self {
        DriveSignals {
            i_rms_a: o.i_rms_a,
            i_rms_cycle_a: o.i_rms_cycle_a,
            i_phase_a_a: o.i_phase_a_a,
            i_peak_a: o.i_peak_a,
            v_line_v: o.v_line_v,
            p_w: o.p_w,
            q_var: o.q_var,
            power_factor: o.power_factor,
            n_motor_rpm: o.n_motor_rpm,
            torque_em_nm: o.torque_em_nm,
            torque_coupling_nm: o.torque_coupling_nm,
            coupling_slip: o.coupling_slip,
            coupling_fill: o.coupling_fill,
            oil_temp_c: o.oil_temp_c,
            n_turbine_rpm: o.n_turbine_rpm,
            v_belt_mps: o.v_belt_mps,
            x_belt_m: o.x_belt_m,
            v_pulley_mps: o.v_pulley_mps,
            f_shear_acting_n: o.f_shear_n,
            f_resistance_acting_n: o.f_resistance_n,
            f_drive_n: o.f_drive_n,
            f_belt_n: o.f_belt_n,
            stuck: o.stuck,
            e_in_j: o.energy.electrical_in_j,
            e_shear_j: o.energy.shear_work_j,
            e_balance_j: o.energy.balance_error_j(),
        }
    }
}

/// The drive as the master sees it: set the belt shear force, step, read signals.
pub trait DriveSide {
    /// What this is (printed in the report).
    fn describe(&self) -> String;
    /// Enter the running phase at t0 with the initial inputs (switch-on is t = 0).
    fn initialize(&mut self, t0_s: f64, shear_n: f64) -> Result<(), CoSimError>;
    /// Hold the shear force [N] (a magnitude resisting the belt motion) over the next step.
    fn set_shear(&mut self, shear_n: f64) -> Result<(), CoSimError>;
    /// Advance from `t_s` by `h_s`.
    fn step(&mut self, t_s: f64, h_s: f64) -> Result<(), CoSimError>;
    /// Signals at the current communication point.
    fn signals(&mut self) -> Result<DriveSignals, CoSimError>;
    /// Saves the whole state in one slot (a later save overwrites it), for a master that
    /// rejects and repeats a step ([`super::MasterOptions::reject_force_jump_n`]).
    fn save_state(&mut self) -> Result<(), CoSimError> {
        Err(CoSimError::no_state(&self.describe(), "save"))
    }
    /// Restores the state of the last [`DriveSide::save_state`].
    fn restore_state(&mut self) -> Result<(), CoSimError> {
        Err(CoSimError::no_state(&self.describe(), "restore"))
    }
}

/// How the drive is configured for one run (the same for both paths).
#[derive(Debug, Clone)]
pub struct DriveSetup {
    /// Drive parameters (data sheet; fitted circuit or not).
    pub params: DriveParams,
    /// Conveyor resistance without the hopper shear [N].
    pub resistance_n: f64,
    /// Mass of material lying on the belt [kg/m] (0 for the empty belt).
    pub load_mass_kg_m: f64,
}

/// `drivetrain::Drive` in this process.
#[derive(Debug)]
pub struct InProcessDrive {
    drive: Drive,
    resistance_n: f64,
    saved: Option<Box<Drive>>,
}

impl InProcessDrive {
    /// Builds the drive (fits the motor circuit if the parameters have none).
    pub fn new(setup: &DriveSetup) -> Result<Self, CoSimError> {
        let mut p = setup.params.clone();
        p.conveyor.load_mass_kg_m = setup.load_mass_kg_m;
        p.load.resistance_n = setup.resistance_n;
        Ok(InProcessDrive {
            drive: Drive::new(&p).map_err(CoSimError::Drive)?,
            resistance_n: setup.resistance_n,
            saved: None,
        })
    }
}

impl DriveSide for InProcessDrive {
    fn describe(&self) -> String {
        "drivetrain::Drive in process".into()
    }
    fn initialize(&mut self, _t0_s: f64, shear_n: f64) -> Result<(), CoSimError> {
        self.set_shear(shear_n)
    }
    fn set_shear(&mut self, shear_n: f64) -> Result<(), CoSimError> {
        self.drive
            .set_inputs(&Inputs {
                shear_force_n: Some(shear_n),
                resistance_n: Some(self.resistance_n),
                ..Inputs::default()
            })
            .map_err(CoSimError::Drive)
    }
    fn step(&mut self, _t_s: f64, h_s: f64) -> Result<(), CoSimError> {
        self.drive.step(h_s).map_err(CoSimError::Drive)
    }
    fn signals(&mut self) -> Result<DriveSignals, CoSimError> {
        Ok(DriveSignals::from_outputs(&self.drive.outputs()))
    }
    fn save_state(&mut self) -> Result<(), CoSimError> {
        match &mut self.saved {
            Some(s) => (**s).clone_from(&self.drive),
            None => self.saved = Some(Box::new(self.drive.clone())),
        }
        Ok(())
    }
    fn restore_state(&mut self) -> Result<(), CoSimError> {
        let s = self
            .saved
            .as_ref()
            .ok_or_else(|| CoSimError::Option("drive: no state saved".into()))?;
        self.drive.clone_from(s);
        Ok(())
    }
}

/// Output names of `FeederDrive.fmu`, in the order of the real fields of [`DriveSignals`].
const REAL_OUTPUTS: [&str; 25] = [
    "motor_current_rms_a",
    "motor_current_cycle_rms_a",
    "phase_a_current_a",
    "inrush_peak_current_a",
    "terminal_line_voltage_v",
    "power_w",
    "reactive_power_var",
    "power_factor",
    "motor_speed_rpm",
    "motor_torque_nm",
    "coupling_torque_nm",
    "coupling_slip",
    "coupling_fill",
    "oil_temperature_degc",
    "turbine_speed_rpm",
    "belt_speed_mps",
    "belt_position_m",
    "pulley_speed_mps",
    "shear_force_acting_n",
    "resistance_acting_n",
    "drive_force_n",
    "belt_force_n",
    "energy.electrical_in_j",
    "energy.shear_work_j",
    "energy.balance_error_j",
];

/// `FeederDrive.fmu` through the Rust `fmi` crate.
#[derive(Debug)]
pub struct FmuDrive {
    slave: FmuSlave,
    vr_shear: u32,
    vr_out: Vec<u32>,
    vr_stuck: u32,
    out: Vec<f64>,
}

impl FmuDrive {
    /// Opens and instantiates `path`, sets the conveyor resistance input and the load mass
    /// parameter. The drive data sheet is the one packaged in the FMU's `resources/`
    /// (`models/drive_110kw.toml` at build time): `setup.params` is not pushed into the
    /// FMU, the caller compares the paths (see `feeder startup`).
    pub fn new(path: &Path, setup: &DriveSetup) -> Result<Self, CoSimError> {
        let mut slave = FmuSlave::open(path, "drive")?;
        let vr_shear = slave.vr("belt_shear_force_n")?;
        let vr_out = REAL_OUTPUTS
            .iter()
            .map(|n| slave.vr(n))
            .collect::<Result<Vec<_>, _>>()?;
        let vr_stuck = slave.vr("belt_stuck")?;
        slave.set_reals(
            &["load_resistance_n", "conveyor.load_mass_kg_m"],
            &[setup.resistance_n, setup.load_mass_kg_m],
        )?;
        Ok(FmuDrive {
            slave,
            vr_shear,
            vr_out,
            vr_stuck,
            out: vec![0.0; REAL_OUTPUTS.len()],
        })
    }
}

impl DriveSide for FmuDrive {
    fn describe(&self) -> String {
        format!(
            "{} FMU ({}) via the Rust fmi crate",
            self.slave.model_name,
            self.slave.path.display()
        )
    }
    fn initialize(&mut self, t0_s: f64, shear_n: f64) -> Result<(), CoSimError> {
        self.set_shear(shear_n)?;
        self.slave.initialize(t0_s)
    }
    fn set_shear(&mut self, shear_n: f64) -> Result<(), CoSimError> {
        self.slave.set_reals_vr(&[self.vr_shear], &[shear_n])
    }
    fn step(&mut self, t_s: f64, h_s: f64) -> Result<(), CoSimError> {
        self.slave.do_step(t_s, h_s)
    }
    fn signals(&mut self) -> Result<DriveSignals, CoSimError> {
        let vrs = self.vr_out.clone();
        self.slave.get_reals_vr(&vrs, &mut self.out)?;
        let o = &self.out;
        Ok(DriveSignals {
            i_rms_a: o[0],
            i_rms_cycle_a: o[1],
            i_phase_a_a: o[2],
            i_peak_a: o[3],
            v_line_v: o[4],
            p_w: o[5],
            q_var: o[6],
            power_factor: o[7],
            n_motor_rpm: o[8],
            torque_em_nm: o[9],
            torque_coupling_nm: o[10],
            coupling_slip: o[11],
            coupling_fill: o[12],
            oil_temp_c: o[13],
            n_turbine_rpm: o[14],
            v_belt_mps: o[15],
            x_belt_m: o[16],
            v_pulley_mps: o[17],
            f_shear_acting_n: o[18],
            f_resistance_acting_n: o[19],
            f_drive_n: o[20],
            f_belt_n: o[21],
            stuck: self.slave.get_bool_vr(self.vr_stuck)?,
            e_in_j: o[22],
            e_shear_j: o[23],
            e_balance_j: o[24],
        })
    }
    fn save_state(&mut self) -> Result<(), CoSimError> {
        self.slave.save_state()
    }
    fn restore_state(&mut self) -> Result<(), CoSimError> {
        self.slave.restore_state()
    }
}
