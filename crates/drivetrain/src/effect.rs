//! Optional physical effects. One enum is both the model's option list and the diagnosis
//! catalogue: each value carries its parameters, their physical bounds, and can be
//! read/written as a parameter vector for least-squares fitting.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_range};

/// One optional effect with its parameters. Serialized as `{ kind = "...", ... }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Effect {
    /// Source impedance of the supply (transformer + cable) per phase: the terminal voltage
    /// sags during the inrush, `v_t = v_src − (R + jX)·i`.
    SupplyVoltageSag {
        /// Source resistance per phase \[Ω\] (0–0.2).
        source_r_ohm: f64,
        /// Source reactance per phase at 50 Hz \[Ω\] (0–0.3; 1 MVA 6 % transformer ≈ 0.017 Ω).
        source_x_ohm: f64,
    },
    /// Delay-chamber fill dynamics differ from the data: working fill starts at
    /// `initial_fill` and approaches 1 with time constant `tau_s`.
    CouplingFillDelay {
        /// Delay-chamber drain time constant \[s\] (0.3–90: from an open drain to a nearly
        /// blocked nozzle that takes over a minute).
        tau_s: f64,
        /// Working-circuit fill at standstill \[-\] (0.1–1).
        initial_fill: f64,
    },
    /// Static hopper shear above the dynamic one over the first belt travel (bulk solid
    /// breakaway): `F_shear · (1 + (k − 1)·exp(−x/x_b))`.
    BreakawayFriction {
        /// Static/dynamic ratio k \[-\] (1–2).
        static_factor: f64,
        /// Decay travel x_b \[m\] (0.01–2).
        travel_m: f64,
    },
    /// Belt/take-up compliance between the drive pulley and the belt+load mass.
    BeltElasticity {
        /// Spring stiffness \[N/m\] (2e5–2e7; EA 31 MN over ≈ 16 m ≈ 1.9e6 N/m).
        stiffness_n_m: f64,
        /// Damping ratio of the belt mode \[-\] (0.01–0.5).
        damping_ratio: f64,
    },
    /// The reported current lags: the meter averages the mean square over `window_s`
    /// instead of one mains cycle. A digital meter's block RMS is a sliding window of
    /// `window_s`; an analog RMS converter is a first-order filter of the mean square with
    /// time constant `window_s/2` (the same mean delay). `exponential` is the share of the
    /// second in the reading.
    MeterLag {
        /// Averaging window \[s\] (0.02–3).
        window_s: f64,
        /// Share of the first-order (RC) detector in the reading \[-\] (0–1).
        #[serde(default)]
        exponential: f64,
    },
    /// Hopper shear falls as the hopper empties: `F_shear · exp(−rate · x/v_nom)` with x the
    /// belt travel (x/v_nom = equivalent running time at nominal speed).
    HopperDrawdown {
        /// Relative fall rate per second of full-speed running \[1/s\] (0–0.05).
        rate_per_s: f64,
    },
    /// Cold oil: extra viscous drag on the coupling primary, fading with warm-up:
    /// `T_drag = extra_drag · T_N · (ω_p/ω_syn)² · exp(−t/τ_w)` (heat goes to the oil).
    ColdCouplingOil {
        /// Extra drag at synchronous speed as a fraction of motor rated torque \[-\] (0–0.2).
        extra_drag: f64,
        /// Warm-up time constant \[s\] (5–1800).
        warmup_tau_s: f64,
    },
    /// Magnetizing reactance differs from the data-sheet fit: `X_m · scale` (no-load current
    /// ∝ 1/scale, light-load power factor changes).
    MotorMagnetizing {
        /// Scale of X_m \[-\] (0.6–1.6).
        scale: f64,
    },
}

/// Bounds of one effect parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParamBound {
    /// Parameter name (same as the field).
    pub name: &'static str,
    /// Lowest physical value.
    pub min: f64,
    /// Highest physical value.
    pub max: f64,
    /// Unit.
    pub unit: &'static str,
}

const fn b(name: &'static str, min: f64, max: f64, unit: &'static str) -> ParamBound {
    ParamBound {
        name,
        min,
        max,
        unit,
    }
}

impl Effect {
    /// Every effect kind with typical parameter values (the catalogue for diagnosis).
    pub fn catalogue() -> Vec<Effect> {
        vec![
            Effect::SupplyVoltageSag {
                source_r_ohm: 0.01,
                source_x_ohm: 0.03,
            },
            Effect::CouplingFillDelay {
                tau_s: 3.0,
                initial_fill: 0.5,
            },
            Effect::BreakawayFriction {
                static_factor: 1.3,
                travel_m: 0.1,
            },
            Effect::BeltElasticity {
                stiffness_n_m: 1.9e6,
                damping_ratio: 0.05,
            },
            Effect::MeterLag {
                window_s: 0.5,
                exponential: 0.5,
            },
            Effect::HopperDrawdown { rate_per_s: 0.01 },
            Effect::ColdCouplingOil {
                extra_drag: 0.05,
                warmup_tau_s: 300.0,
            },
            Effect::MotorMagnetizing { scale: 1.0 },
        ]
    }

    /// snake_case name, as in the diagnosis JSON (`supply_voltage_sag`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            Effect::SupplyVoltageSag { .. } => "supply_voltage_sag",
            Effect::CouplingFillDelay { .. } => "coupling_fill_delay",
            Effect::BreakawayFriction { .. } => "breakaway_friction",
            Effect::BeltElasticity { .. } => "belt_elasticity",
            Effect::MeterLag { .. } => "meter_lag",
            Effect::HopperDrawdown { .. } => "hopper_drawdown",
            Effect::ColdCouplingOil { .. } => "cold_coupling_oil",
            Effect::MotorMagnetizing { .. } => "motor_magnetizing",
        }
    }

    /// Physical bounds of the parameters, in the order of [`Effect::params`].
    pub fn bounds(&self) -> &'static [ParamBound] {
        const SAG: &[ParamBound] = &[
            b("source_r_ohm", 0.0, 0.2, "ohm"),
            b("source_x_ohm", 0.0, 0.3, "ohm"),
        ];
        const FILL: &[ParamBound] = &[b("tau_s", 0.3, 90.0, "s"), b("initial_fill", 0.1, 1.0, "1")];
        const BREAK: &[ParamBound] = &[
            b("static_factor", 1.0, 2.0, "1"),
            b("travel_m", 0.01, 2.0, "m"),
        ];
        const ELASTIC: &[ParamBound] = &[
            b("stiffness_n_m", 2e5, 2e7, "N/m"),
            b("damping_ratio", 0.01, 0.5, "1"),
        ];
        const METER: &[ParamBound] = &[
            b("window_s", 0.02, 3.0, "s"),
            b("exponential", 0.0, 1.0, "1"),
        ];
        const DRAW: &[ParamBound] = &[b("rate_per_s", 0.0, 0.05, "1/s")];
        const COLD: &[ParamBound] = &[
            b("extra_drag", 0.0, 0.2, "1"),
            b("warmup_tau_s", 5.0, 1800.0, "s"),
        ];
        const MAG: &[ParamBound] = &[b("scale", 0.6, 1.6, "1")];
        match self {
            Effect::SupplyVoltageSag { .. } => SAG,
            Effect::CouplingFillDelay { .. } => FILL,
            Effect::BreakawayFriction { .. } => BREAK,
            Effect::BeltElasticity { .. } => ELASTIC,
            Effect::MeterLag { .. } => METER,
            Effect::HopperDrawdown { .. } => DRAW,
            Effect::ColdCouplingOil { .. } => COLD,
            Effect::MotorMagnetizing { .. } => MAG,
        }
    }

    /// Parameter vector, in the order of [`Effect::bounds`].
    pub fn params(&self) -> Vec<f64> {
        match *self {
            Effect::SupplyVoltageSag {
                source_r_ohm,
                source_x_ohm,
            } => vec![source_r_ohm, source_x_ohm],
            Effect::CouplingFillDelay {
                tau_s,
                initial_fill,
            } => vec![tau_s, initial_fill],
            Effect::BreakawayFriction {
                static_factor,
                travel_m,
            } => vec![static_factor, travel_m],
            Effect::BeltElasticity {
                stiffness_n_m,
                damping_ratio,
            } => vec![stiffness_n_m, damping_ratio],
            Effect::MeterLag {
                window_s,
                exponential,
            } => vec![window_s, exponential],
            Effect::HopperDrawdown { rate_per_s } => vec![rate_per_s],
            Effect::ColdCouplingOil {
                extra_drag,
                warmup_tau_s,
            } => vec![extra_drag, warmup_tau_s],
            Effect::MotorMagnetizing { scale } => vec![scale],
        }
    }

    /// Set the parameter vector (same order as [`Effect::params`]); checks length and
    /// bounds, the error names the parameter.
    pub fn set_params(&mut self, p: &[f64]) -> Result<()> {
        let bounds = self.bounds();
        if p.len() != bounds.len() {
            return Err(Error::InvalidParameter {
                field: format!("{}.params", self.name()),
                value: p.len() as f64,
                reason: format!("expected {} values", bounds.len()),
            });
        }
        for (v, bd) in p.iter().zip(bounds) {
            check_range(&format!("{}.{}", self.name(), bd.name), *v, bd.min, bd.max)?;
        }
        match self {
            Effect::SupplyVoltageSag {
                source_r_ohm,
                source_x_ohm,
            } => {
                *source_r_ohm = p[0];
                *source_x_ohm = p[1];
            }
            Effect::CouplingFillDelay {
                tau_s,
                initial_fill,
            } => {
                *tau_s = p[0];
                *initial_fill = p[1];
            }
            Effect::BreakawayFriction {
                static_factor,
                travel_m,
            } => {
                *static_factor = p[0];
                *travel_m = p[1];
            }
            Effect::BeltElasticity {
                stiffness_n_m,
                damping_ratio,
            } => {
                *stiffness_n_m = p[0];
                *damping_ratio = p[1];
            }
            Effect::MeterLag {
                window_s,
                exponential,
            } => {
                *window_s = p[0];
                *exponential = p[1];
            }
            Effect::HopperDrawdown { rate_per_s } => *rate_per_s = p[0],
            Effect::ColdCouplingOil {
                extra_drag,
                warmup_tau_s,
            } => {
                *extra_drag = p[0];
                *warmup_tau_s = p[1];
            }
            Effect::MotorMagnetizing { scale } => *scale = p[0],
        }
        Ok(())
    }

    /// Check the parameters against [`Effect::bounds`].
    pub fn validate(&self, prefix: &str) -> Result<()> {
        for (v, bd) in self.params().iter().zip(self.bounds()) {
            check_range(
                &format!("{prefix}.{}.{}", self.name(), bd.name),
                *v,
                bd.min,
                bd.max,
            )?;
        }
        Ok(())
    }
}

/// The effects in use, at most one of each kind, resolved for fast access.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct ActiveEffects {
    pub sag: Option<(f64, f64)>,
    pub fill: Option<(f64, f64)>,
    pub breakaway: Option<(f64, f64)>,
    pub elastic: Option<(f64, f64)>,
    pub meter: Option<(f64, f64)>,
    pub drawdown: Option<f64>,
    pub cold: Option<(f64, f64)>,
    pub magnetizing: Option<f64>,
}

impl ActiveEffects {
    pub(crate) fn from_list(list: &[Effect]) -> Result<Self> {
        let mut a = ActiveEffects::default();
        for (k, e) in list.iter().enumerate() {
            e.validate(&format!("effects[{k}]"))?;
            let dup = match *e {
                Effect::SupplyVoltageSag {
                    source_r_ohm,
                    source_x_ohm,
                } => a.sag.replace((source_r_ohm, source_x_ohm)).is_some(),
                Effect::CouplingFillDelay {
                    tau_s,
                    initial_fill,
                } => a.fill.replace((tau_s, initial_fill)).is_some(),
                Effect::BreakawayFriction {
                    static_factor,
                    travel_m,
                } => a.breakaway.replace((static_factor, travel_m)).is_some(),
                Effect::BeltElasticity {
                    stiffness_n_m,
                    damping_ratio,
                } => a.elastic.replace((stiffness_n_m, damping_ratio)).is_some(),
                Effect::MeterLag {
                    window_s,
                    exponential,
                } => a.meter.replace((window_s, exponential)).is_some(),
                Effect::HopperDrawdown { rate_per_s } => a.drawdown.replace(rate_per_s).is_some(),
                Effect::ColdCouplingOil {
                    extra_drag,
                    warmup_tau_s,
                } => a.cold.replace((extra_drag, warmup_tau_s)).is_some(),
                Effect::MotorMagnetizing { scale } => a.magnetizing.replace(scale).is_some(),
            };
            if dup {
                return Err(Error::InvalidParameter {
                    field: format!("effects[{k}].kind"),
                    value: k as f64,
                    reason: format!("`{}` given twice", e.name()),
                });
            }
        }
        Ok(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalogue_round_trips_params_and_respects_bounds() {
        for mut e in Effect::catalogue() {
            let p = e.params();
            assert_eq!(p.len(), e.bounds().len());
            e.validate("x").unwrap();
            e.set_params(&p).unwrap();
            let mut bad = p.clone();
            bad[0] = e.bounds()[0].max * 2.0 + 1.0;
            let err = e.set_params(&bad).unwrap_err().to_string();
            assert!(err.contains(e.bounds()[0].name), "{err}");
        }
        let t = toml::to_string(&Effect::MeterLag {
            window_s: 0.5,
            exponential: 0.0,
        })
        .unwrap();
        assert!(t.contains("kind = \"meter_lag\""), "{t}");
    }
}
