//! Adapter: the `drivetrain` crate as a [`StartModel`] — its [`drivetrain::Effect`] enum
//! is the catalogue, [`drivetrain::simulate_start`] the simulated start.

use drivetrain::{DriveParams, Effect, LoadSpec, Outputs, ShearSpec};

use crate::recording::{Channel, LoadMode};

use super::fit::ParamSpec;
use super::model::{ActiveEffect, EffectInfo, Run, StartModel, Unknown};

/// Bounds of the nominal unknowns and where they come from (SPEC.md §3, §4, §8).
pub mod bounds {
    /// Conveyor resistance on an empty belt [kN]: 5–80. The calculated 45.82 kN (DIN 22101,
    /// SPEC §3) is the start; the seed's site figure 47.01 kN rests on cos φ 0.85 at light
    /// load, and the physics (SPEC §8) suggests far less, so the range is wide.
    pub const EMPTY_RESISTANCE_KN: (f64, f64, f64) = (5.0, 80.0, 45.82);
    /// Hopper shear level [kN]: 30–160 around the site figure 90.89 kN (SPEC §4); the
    /// analytic methods give 81–94 kN.
    pub const SHEAR_KN: (f64, f64, f64) = (30.0, 160.0, 90.89);
    /// Supply line-line voltage [V]: 525 V ± 10 % (IEC 60038 supply tolerance).
    pub const SUPPLY_V: (f64, f64, f64) = (472.5, 577.5, 525.0);
    /// Conveyor resistance under a full hopper [kN], held fixed when loaded (it cannot be
    /// told from the shear with the current alone): 45.82 kN (SPEC §3).
    pub const LOADED_RESISTANCE_KN: f64 = 45.82;
}

/// The drivetrain model with its data-sheet fit done once.
#[derive(Debug, Clone)]
pub struct DriveModel {
    params: DriveParams,
    catalogue: Vec<Effect>,
    /// Fixed conveyor resistance when loaded, N.
    pub loaded_resistance_n: f64,
}

impl DriveModel {
    /// Build from drive parameters (fits the motor circuit if needed). Effects already in
    /// `params` stay on (they are part of the nominal model).
    pub fn new(mut params: DriveParams) -> Result<DriveModel, drivetrain::Error> {
        params.resolve()?;
        Ok(DriveModel {
            params,
            catalogue: Effect::catalogue(),
            loaded_resistance_n: bounds::LOADED_RESISTANCE_KN * 1e3,
        })
    }

    /// The default drive of `models/` (SPEC.md §8 typical values).
    pub fn default_drive() -> Result<DriveModel, drivetrain::Error> {
        DriveModel::new(DriveParams::default())
    }

    /// The drive parameters (resolved).
    pub fn params(&self) -> &DriveParams {
        &self.params
    }

    /// The catalogue effect `index` with parameters `p`.
    pub fn effect(&self, index: usize, p: &[f64]) -> Result<Effect, String> {
        let mut e = self
            .catalogue
            .get(index)
            .cloned()
            .ok_or_else(|| format!("no effect #{index}"))?;
        e.set_params(p).map_err(|e| e.to_string())?;
        Ok(e)
    }

    /// Index of an effect by name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.catalogue.iter().position(|e| e.name() == name)
    }

    /// Drive parameters and load for a mode, levels and effects.
    pub fn configure(
        &self,
        mode: LoadMode,
        levels: &[f64],
        effects: &[ActiveEffect],
    ) -> Result<(DriveParams, LoadSpec), String> {
        let mut p = self.params.clone();
        let (load, v) = match mode {
            LoadMode::Loaded => (
                LoadSpec {
                    resistance_n: self.loaded_resistance_n,
                    shear: ShearSpec::Constant {
                        force_n: levels[0] * 1e3,
                    },
                },
                levels[1],
            ),
            LoadMode::Empty => (LoadSpec::empty(levels[0] * 1e3), levels[1]),
        };
        p.supply.line_voltage_v = v;
        for a in effects {
            p.set_effect(self.effect(a.index, &a.params)?);
        }
        p.load = load.clone();
        Ok((p, load))
    }
}

/// Convert `simulate_start` samples (instants k·dt) to interval values on
/// `[k·dt, (k+1)·dt)` (mean of the two ends) for each channel.
pub fn run_from_outputs(out: &[Outputs], dt_s: f64) -> Run {
    let mid = |f: &dyn Fn(&Outputs) -> f64| -> Vec<f64> {
        out.windows(2)
            .map(|w| 0.5 * (f(&w[0]) + f(&w[1])))
            .collect()
    };
    let mut channels = std::collections::BTreeMap::new();
    channels.insert(Channel::IMotorA, mid(&|o| o.i_rms_a));
    channels.insert(Channel::VLineV, mid(&|o| o.v_line_v));
    channels.insert(Channel::NMotorRpm, mid(&|o| o.n_motor_rpm));
    channels.insert(Channel::VBeltMps, mid(&|o| o.v_belt_mps));
    channels.insert(Channel::PKw, mid(&|o| o.p_w / 1e3));
    channels.insert(Channel::FShearKn, mid(&|o| o.f_shear_n / 1e3));
    Run { dt_s, channels }
}

impl StartModel for DriveModel {
    fn catalogue(&self) -> Vec<EffectInfo> {
        self.catalogue
            .iter()
            .map(|e| {
                let p0 = e.params();
                let params = e
                    .bounds()
                    .iter()
                    .zip(&p0)
                    .map(|(b, &v)| {
                        let w = b.max - b.min;
                        ParamSpec {
                            name: b.name.to_string(),
                            lo: b.min,
                            hi: b.max,
                            start: v.clamp(b.min + 0.02 * w, b.max - 0.02 * w),
                        }
                    })
                    .collect();
                let modes = match e {
                    // both act on the hopper shear, which an empty belt does not have
                    Effect::HopperDrawdown { .. } | Effect::BreakawayFriction { .. } => {
                        vec![LoadMode::Loaded]
                    }
                    _ => vec![LoadMode::Loaded, LoadMode::Empty],
                };
                EffectInfo {
                    name: e.name().to_string(),
                    description: describe(e),
                    params,
                    modes,
                }
            })
            .collect()
    }

    fn unknowns(&self, mode: LoadMode) -> Vec<Unknown> {
        let (first, src) = match mode {
            LoadMode::Loaded => (
                ("shear_kn", bounds::SHEAR_KN),
                "hopper shear level; start = site 90.89 kN (SPEC §4), bounds 30–160 kN",
            ),
            LoadMode::Empty => (
                ("empty_resistance_kn", bounds::EMPTY_RESISTANCE_KN),
                "empty-belt conveyor resistance; start = calculated 45.82 kN (SPEC §3), bounds 5–80 kN",
            ),
        };
        let spec = |name: &str, b: (f64, f64, f64)| ParamSpec {
            name: name.into(),
            lo: b.0,
            hi: b.1,
            start: b.2,
        };
        vec![
            Unknown {
                spec: spec(first.0, first.1),
                needs: None,
                source: src.into(),
            },
            Unknown {
                spec: spec("supply_v", bounds::SUPPLY_V),
                needs: Some(Channel::VLineV),
                source: "supply line-line voltage; 525 V ± 10 % (SPEC §1, IEC 60038); \
                         fitted only with a v_line_v column"
                    .into(),
            },
        ]
    }

    fn simulate(
        &self,
        mode: LoadMode,
        levels: &[f64],
        effects: &[ActiveEffect],
        t_end_s: f64,
        dt_s: f64,
    ) -> Result<Run, String> {
        let (p, load) = self.configure(mode, levels, effects)?;
        let out =
            drivetrain::simulate_start(&p, &load, t_end_s, dt_s).map_err(|e| e.to_string())?;
        Ok(run_from_outputs(&out, dt_s))
    }

    fn before_switch_on(&self, channel: Channel, levels: &[f64], _mode: LoadMode) -> f64 {
        match channel {
            Channel::VLineV => levels.get(1).copied().unwrap_or(f64::NAN),
            Channel::FShearKn => f64::NAN,
            _ => 0.0,
        }
    }

    fn name(&self) -> String {
        "drivetrain: dq induction motor fitted to the data sheet, Voith 487 TSS coupling, \
         91.57:1 gearbox, 820 mm pulley, rigid belt (SPEC §8 typical values)"
            .into()
    }
}

/// One line per effect for the report.
fn describe(e: &Effect) -> String {
    match e {
        Effect::SupplyVoltageSag { .. } => "source impedance: terminal voltage sags in the inrush",
        Effect::CouplingFillDelay { .. } => "delay-chamber fill: coupling torque builds up slower",
        Effect::BreakawayFriction { .. } => {
            "static hopper shear above dynamic over the first travel"
        }
        Effect::BeltElasticity { .. } => "belt/take-up compliance: a belt mode during acceleration",
        Effect::MeterLag { .. } => "instrument RMS averaging longer than one mains cycle",
        Effect::HopperDrawdown { .. } => "hopper shear falling as the hopper empties",
        Effect::ColdCouplingOil { .. } => "viscous drag of cold coupling oil, fading with warm-up",
        Effect::MotorMagnetizing { .. } => "magnetizing current differs from the data-sheet fit",
    }
    .into()
}
