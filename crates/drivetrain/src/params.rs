//! Parameters of the whole drive (serde, `deny_unknown_fields`), defaults = reference-data §8.

use serde::{Deserialize, Serialize};

use crate::coupling::CouplingParams;
use crate::effect::{ActiveEffects, Effect};
use crate::error::{Error, Result, check_range};
use crate::motor::{FitReport, MotorCircuit, MotorDatasheet, fit_datasheet};

/// The shipped drive data sheet, `models/drive_110kw.toml`, compiled in: the drive of the
/// built-in scenarios, of `FeederDrive.fmu` and of `feeder diagnose` without a scenario.
pub const BUILTIN_DRIVE_TOML: &str = include_str!("../../../models/drive_110kw.toml");
/// The coupling file it names, `models/coupling_voith_487tss.toml`, compiled in.
pub const BUILTIN_COUPLING_TOML: &str = include_str!("../../../models/coupling_voith_487tss.toml");

/// Supply at the motor contactor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupplyParams {
    /// Line-line RMS voltage \[V\] (525 V, reference-data §1).
    pub line_voltage_v: f64,
    /// Frequency \[Hz\] (50 Hz).
    pub frequency_hz: f64,
    /// Phase-a voltage angle at switch-on \[deg\]: `v_a = V̂ cos(ω t + φ₀)`. 90° closes at the
    /// phase-a voltage zero crossing, the largest DC offset in phase a (worst case for a
    /// clamp meter on that phase).
    pub switch_angle_deg: f64,
}

impl Default for SupplyParams {
    fn default() -> Self {
        Self {
            line_voltage_v: 525.0,
            frequency_hz: 50.0,
            switch_angle_deg: 90.0,
        }
    }
}

/// Motor: data sheet, and the fitted circuit if already known (else fitted on use).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MotorSpec {
    /// Data-sheet values.
    pub datasheet: MotorDatasheet,
    /// Equivalent circuit; `None` = fit it to the data sheet ([`DriveParams::resolve`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub circuit: Option<MotorCircuit>,
}

/// Gearbox.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GearboxParams {
    /// Ratio input/output speed \[-\] (91.57, reference-data §1).
    pub ratio: f64,
    /// Efficiency in the direction power flows \[-\] (0.97).
    pub efficiency: f64,
    /// Inertia at the input shaft \[kg·m²\] (0.3, range 0.1–0.5).
    pub input_inertia_kgm2: f64,
    /// Torque scale of the smooth forward/backward switch of the efficiency \[N·m\]:
    /// `η_eff = η^tanh(T_in/T_ε)` — smooth at zero power, no chattering (1 N·m).
    pub smoothing_torque_nm: f64,
}

impl Default for GearboxParams {
    fn default() -> Self {
        Self {
            ratio: 91.57,
            efficiency: 0.97,
            input_inertia_kgm2: 0.3,
            smoothing_torque_nm: 1.0,
        }
    }
}

/// Pulley, belt and the load on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConveyorParams {
    /// Drive pulley diameter \[m\] (0.820).
    pub pulley_diameter_m: f64,
    /// Pulley inertia incl. shaft and coupling hub \[kg·m²\] (220, range 150–300).
    pub pulley_inertia_kgm2: f64,
    /// Belt mass per metre \[kg/m\] (60, EP1250/5 2.5 m wide, range 50–70).
    pub belt_mass_kg_m: f64,
    /// Belt loop length \[m\] (36: 2 × 16 m + wraps).
    pub belt_loop_m: f64,
    /// Bulk load on the belt per metre \[kg/m\] (1190: 3000 t/h at 0.7 m/s).
    pub load_mass_kg_m: f64,
    /// Loaded length \[m\] (16).
    pub load_length_m: f64,
    /// Nominal belt speed \[m/s\] (0.70, reference-data §1), used by [`Effect::HopperDrawdown`] and to
    /// report time to full speed.
    pub nominal_speed_mps: f64,
}

impl Default for ConveyorParams {
    fn default() -> Self {
        Self {
            pulley_diameter_m: 0.820,
            pulley_inertia_kgm2: 220.0,
            belt_mass_kg_m: 60.0,
            belt_loop_m: 36.0,
            load_mass_kg_m: 1190.0,
            load_length_m: 16.0,
            nominal_speed_mps: 0.70,
        }
    }
}

impl ConveyorParams {
    /// Belt + load mass \[kg\].
    pub fn belt_and_load_kg(&self) -> f64 {
        self.belt_mass_kg_m * self.belt_loop_m + self.load_mass_kg_m * self.load_length_m
    }
}

/// Hopper shear force on the belt.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShearSpec {
    /// Constant force \[N\] (90.89 kN site figure, reference-data §4).
    Constant {
        /// Force \[N\].
        force_n: f64,
    },
    /// Force against belt speed, linear interpolation, clamped at the ends.
    Table {
        /// Belt speeds \[m/s\], ascending.
        speed_mps: Vec<f64>,
        /// Forces \[N\].
        force_n: Vec<f64>,
    },
    /// Set every step with [`crate::Inputs::shear_force_n`] (co-simulation, FMU). Starts at 0.
    External,
}

/// Load on the belt: conveyor resistance and hopper shear, both Coulomb-like (they hold the
/// belt at standstill and never drive it backwards).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    /// Conveyor resistance without the hopper shear \[N\] (45.82 kN calc / 46.53 kN site, reference-data §4)
    /// — at the nominal belt speed when part of it is speed-dependent.
    pub resistance_n: f64,
    /// Hopper shear.
    pub shear: ShearSpec,
    /// Share of the resistance that is proportional to belt speed (idler seals and grease,
    /// belt indentation), at the nominal speed \[-\] (0: all Coulomb). The rest holds the
    /// belt at standstill like Coulomb friction.
    #[serde(default)]
    pub speed_share: f64,
}

impl Default for LoadSpec {
    fn default() -> Self {
        Self {
            resistance_n: 45.82e3,
            shear: ShearSpec::Constant { force_n: 90.89e3 },
            speed_share: 0.0,
        }
    }
}

impl LoadSpec {
    /// Full hopper: the reference data's calculated resistance 45.82 kN + site shear 90.89 kN.
    pub fn full_hopper() -> Self {
        Self::default()
    }

    /// Empty belt with the given resistance \[N\] and no shear.
    pub fn empty(resistance_n: f64) -> Self {
        Self {
            resistance_n,
            shear: ShearSpec::Constant { force_n: 0.0 },
            speed_share: 0.0,
        }
    }

    /// Validate; the error names the field.
    pub fn validate(&self, p: &str) -> Result<()> {
        check_range(&format!("{p}.resistance_n"), self.resistance_n, 0.0, 1e8)?;
        check_range(&format!("{p}.speed_share"), self.speed_share, 0.0, 1.0)?;
        match &self.shear {
            ShearSpec::Constant { force_n } => {
                check_range(&format!("{p}.shear.force_n"), *force_n, 0.0, 1e8)?
            }
            ShearSpec::Table { speed_mps, force_n } => {
                let t = format!("{p}.shear");
                if speed_mps.len() != force_n.len() || speed_mps.is_empty() {
                    return Err(Error::InvalidTable {
                        table: t,
                        reason: "speed_mps and force_n need equal, non-zero lengths".into(),
                    });
                }
                for w in speed_mps.windows(2) {
                    if w[1] <= w[0] || w[1].is_nan() {
                        return Err(Error::InvalidTable {
                            table: t,
                            reason: "speed_mps must be strictly ascending".into(),
                        });
                    }
                }
                for (k, (v, f)) in speed_mps.iter().zip(force_n).enumerate() {
                    check_range(&format!("{p}.shear.speed_mps[{k}]"), *v, -100.0, 100.0)?;
                    check_range(&format!("{p}.shear.force_n[{k}]"), *f, 0.0, 1e8)?;
                }
            }
            ShearSpec::External => {}
        }
        Ok(())
    }

    /// Shear force \[N\] at belt speed `v` (External → `external`).
    pub fn shear_at(&self, v: f64, external: f64) -> f64 {
        match &self.shear {
            ShearSpec::Constant { force_n } => *force_n,
            ShearSpec::Table { speed_mps, force_n } => {
                let n = speed_mps.len();
                if n == 1 || v <= speed_mps[0] {
                    return force_n[0];
                }
                if v >= speed_mps[n - 1] {
                    return force_n[n - 1];
                }
                let k = speed_mps.partition_point(|&x| x <= v).clamp(1, n - 1);
                let (x0, x1) = (speed_mps[k - 1], speed_mps[k]);
                force_n[k - 1] + (force_n[k] - force_n[k - 1]) * (v - x0) / (x1 - x0)
            }
            ShearSpec::External => external,
        }
    }
}

/// Integration settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverParams {
    /// Largest RK4 sub-step \[s\] (1 ms; see [`crate::dq`] for the eigenvalue argument).
    pub max_substep_s: f64,
    /// Sub-step during the inrush window after switch-on \[s\] (50 µs).
    pub inrush_substep_s: f64,
    /// Length of the inrush window \[s\] (0.1 s).
    pub inrush_window_s: f64,
    /// Window of the reported RMS current \[s\] (0.02 = one mains cycle, sliding).
    pub rms_window_s: f64,
    /// Stick speed of the Coulomb load \[m/s\] (1e-4): a sliding belt slower than this at
    /// the end of a sub-step, whose load can hold it, is at rest there. (Breakaway and a
    /// reversal through zero are located inside the sub-step, see [`crate::Drive::step`].)
    pub stick_velocity_mps: f64,
    /// Largest `|λ|·h` of the fastest electrical mode the sub-step may reach (0.5; RK4 is
    /// stable up to ≈ 2.8 on the real and imaginary axes, and its local error at 1.0 is
    /// ≈ 1/120 of a mode that has itself decayed within milliseconds after the inrush).
    #[serde(default = "default_max_lambda_h")]
    pub max_lambda_h: f64,
}

fn default_max_lambda_h() -> f64 {
    0.5
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            max_substep_s: 1e-3,
            inrush_substep_s: 50e-6,
            inrush_window_s: 0.1,
            rms_window_s: 0.02,
            stick_velocity_mps: 1e-4,
            max_lambda_h: default_max_lambda_h(),
        }
    }
}

/// Everything the drive model needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct DriveParams {
    /// Supply.
    #[serde(default)]
    pub supply: SupplyParams,
    /// Motor.
    #[serde(default)]
    pub motor: MotorSpec,
    /// Fluid coupling.
    #[serde(default)]
    pub coupling: CouplingParams,
    /// Gearbox.
    #[serde(default)]
    pub gearbox: GearboxParams,
    /// Pulley, belt, bulk load mass.
    #[serde(default)]
    pub conveyor: ConveyorParams,
    /// Load forces.
    #[serde(default)]
    pub load: LoadSpec,
    /// Optional effects (at most one of each kind).
    #[serde(default)]
    pub effects: Vec<Effect>,
    /// Integration settings.
    #[serde(default)]
    pub solver: SolverParams,
}

impl DriveParams {
    /// Validate every field; the error names it.
    pub fn validate(&self) -> Result<()> {
        let s = &self.supply;
        check_range("supply.line_voltage_v", s.line_voltage_v, 10.0, 1e5)?;
        check_range("supply.frequency_hz", s.frequency_hz, 1.0, 1000.0)?;
        check_range("supply.switch_angle_deg", s.switch_angle_deg, -360.0, 360.0)?;
        self.motor.datasheet.validate("motor.datasheet")?;
        if let Some(c) = &self.motor.circuit {
            c.validate("motor.circuit")?;
        }
        self.coupling.validate("coupling")?;
        let g = &self.gearbox;
        check_range("gearbox.ratio", g.ratio, 1.0, 1e4)?;
        check_range("gearbox.efficiency", g.efficiency, 0.5, 1.0)?;
        check_range("gearbox.input_inertia_kgm2", g.input_inertia_kgm2, 0.0, 1e3)?;
        check_range(
            "gearbox.smoothing_torque_nm",
            g.smoothing_torque_nm,
            1e-6,
            1e4,
        )?;
        let c = &self.conveyor;
        check_range("conveyor.pulley_diameter_m", c.pulley_diameter_m, 0.05, 5.0)?;
        check_range(
            "conveyor.pulley_inertia_kgm2",
            c.pulley_inertia_kgm2,
            0.0,
            1e5,
        )?;
        check_range("conveyor.belt_mass_kg_m", c.belt_mass_kg_m, 0.0, 1e3)?;
        check_range("conveyor.belt_loop_m", c.belt_loop_m, 0.0, 1e5)?;
        check_range("conveyor.load_mass_kg_m", c.load_mass_kg_m, 0.0, 1e5)?;
        check_range("conveyor.load_length_m", c.load_length_m, 0.0, 1e5)?;
        check_range(
            "conveyor.nominal_speed_mps",
            c.nominal_speed_mps,
            0.01,
            20.0,
        )?;
        if c.belt_and_load_kg() + c.pulley_inertia_kgm2 <= 0.0 {
            return Err(Error::InvalidParameter {
                field: "conveyor.belt_mass_kg_m".into(),
                value: c.belt_mass_kg_m,
                reason: "belt, load and pulley cannot all be massless".into(),
            });
        }
        self.load.validate("load")?;
        let v = &self.solver;
        check_range("solver.max_substep_s", v.max_substep_s, 1e-7, 5e-3)?;
        check_range("solver.inrush_substep_s", v.inrush_substep_s, 1e-7, 5e-3)?;
        check_range("solver.inrush_window_s", v.inrush_window_s, 0.0, 10.0)?;
        check_range("solver.rms_window_s", v.rms_window_s, 1e-3, 10.0)?;
        check_range("solver.max_lambda_h", v.max_lambda_h, 0.05, 2.0)?;
        check_range(
            "solver.stick_velocity_mps",
            v.stick_velocity_mps,
            1e-9,
            1e-2,
        )?;
        ActiveEffects::from_list(&self.effects)?;
        if (self.motor.datasheet.frequency_hz - s.frequency_hz).abs() > 1e-9 {
            return Err(Error::InvalidParameter {
                field: "supply.frequency_hz".into(),
                value: s.frequency_hz,
                reason: format!(
                    "differs from motor.datasheet.frequency_hz = {}",
                    self.motor.datasheet.frequency_hz
                ),
            });
        }
        Ok(())
    }

    /// Mass of the belt mode reduced to one degree of freedom \[kg\]: the drive side (pulley
    /// and the coupling secondary + gearbox input reflected to the belt line through the
    /// ratio and efficiency) in series with belt + load. While the fluid coupling slips it
    /// decouples the motor, so the motor's inertia is not in the mode.
    pub fn belt_mode_mass_kg(&self) -> f64 {
        let (cv, g) = (&self.conveyor, &self.gearbox);
        let r = cv.pulley_diameter_m / 2.0;
        let j2 = self.coupling.secondary_inertia_kgm2 + g.input_inertia_kgm2;
        let m_drive =
            cv.pulley_inertia_kgm2 / (r * r) + g.efficiency * g.ratio * g.ratio * j2 / (r * r);
        let m_b = cv.belt_and_load_kg();
        if m_b > 0.0 {
            m_drive * m_b / (m_drive + m_b)
        } else {
            m_drive
        }
    }

    /// Undamped frequency of the belt mode \[Hz\] that an [`Effect::BeltElasticity`] in
    /// [`DriveParams::effects`] adds, the lower of its two limits: belt + load swinging on
    /// the spring against a held pulley, `√(k/m_b)/2π` — at running slip the coupling's
    /// ∂T/∂ω ties the pulley to the motor and the motor to the grid — while a freely
    /// swinging drive side raises it to `√(k/m)/2π` with m from
    /// [`DriveParams::belt_mode_mass_kg`]. `None` without the effect or without belt mass.
    pub fn belt_mode_hz(&self) -> Option<f64> {
        let m_b = self.conveyor.belt_and_load_kg();
        self.effects.iter().find_map(|e| match *e {
            Effect::BeltElasticity { stiffness_n_m, .. } if m_b > 0.0 => {
                Some((stiffness_n_m / m_b).sqrt() / (2.0 * std::f64::consts::PI))
            }
            _ => None,
        })
    }

    /// Validate and fit the motor circuit if it is missing. Returns the fit report when a
    /// fit was made.
    pub fn resolve(&mut self) -> Result<Option<FitReport>> {
        self.validate()?;
        if self.motor.circuit.is_some() {
            return Ok(None);
        }
        let r = fit_datasheet(&self.motor.datasheet)?;
        self.motor.circuit = Some(r.circuit);
        Ok(Some(r))
    }

    /// Replace (or add) an effect of the same kind.
    pub fn set_effect(&mut self, e: Effect) {
        self.effects.retain(|x| x.name() != e.name());
        self.effects.push(e);
    }

    /// Parse a drive TOML (`models/drive_110kw.toml` layout). A `coupling_file` key is
    /// allowed at the top level; its content must be given as `coupling_toml` (this crate
    /// reads no files). Returns the parameters, validated (circuit not yet fitted).
    pub fn from_toml(drive_toml: &str, coupling_toml: Option<&str>) -> Result<Self> {
        // unknown keys are caught when `rest` is converted to DriveParams below
        #[derive(Deserialize)]
        struct File {
            #[serde(default)]
            coupling_file: Option<String>,
            #[serde(flatten)]
            rest: toml::Table,
        }
        let f: File = toml::from_str(drive_toml).map_err(|e| Error::InvalidParameter {
            field: "drive TOML".into(),
            value: f64::NAN,
            reason: e.to_string(),
        })?;
        let mut rest = f.rest;
        if let Some(name) = f.coupling_file {
            if rest.contains_key("coupling") {
                return Err(Error::InvalidParameter {
                    field: "coupling_file".into(),
                    value: f64::NAN,
                    reason: "give either coupling_file or a [coupling] table, not both".into(),
                });
            }
            let text = coupling_toml.ok_or_else(|| Error::InvalidParameter {
                field: "coupling_file".into(),
                value: f64::NAN,
                reason: format!("refers to `{name}` but its content was not supplied"),
            })?;
            let c: toml::Table = toml::from_str(text).map_err(|e| Error::InvalidParameter {
                field: format!("coupling file `{name}`"),
                value: f64::NAN,
                reason: e.to_string(),
            })?;
            rest.insert("coupling".into(), toml::Value::Table(c));
        }
        let p: DriveParams =
            toml::Value::Table(rest)
                .try_into()
                .map_err(|e: toml::de::Error| Error::InvalidParameter {
                    field: "drive TOML".into(),
                    value: f64::NAN,
                    reason: e.to_string(),
                })?;
        p.validate()?;
        Ok(p)
    }
}
