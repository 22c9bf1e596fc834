//! What diagnosis needs from a drive model: the catalogue of optional physical effects with
//! parameter bounds, the nominal unknowns a site never knows exactly, and a simulated
//! direct-on-line start. The drivetrain adapter implements [`StartModel`]; tests may use a
//! synthetic one.

use std::collections::BTreeMap;

use crate::recording::{Channel, LoadMode};

use super::fit::ParamSpec;

/// One named effect of the catalogue.
#[derive(Debug, Clone, PartialEq)]
pub struct EffectInfo {
    /// Name, e.g. `coupling_fill_delay`.
    pub name: String,
    /// One line: what physics it adds.
    pub description: String,
    /// Parameters with physical bounds; `start` is the model's default value.
    pub params: Vec<ParamSpec>,
    /// Modes it can occur in (e.g. `hopper_drawdown` only loaded).
    pub modes: Vec<LoadMode>,
}

/// A nominal unknown: a level to calibrate within physical bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct Unknown {
    /// Name as reported under `calibrated`, with its unit (e.g. `empty_resistance_kn`).
    pub spec: ParamSpec,
    /// The recording channel without which it cannot be told apart from the others (e.g.
    /// the supply voltage needs `v_line_v`); `None`: the current alone determines it.
    pub needs: Option<Channel>,
    /// Where the bounds and the nominal value come from.
    pub source: String,
}

/// An effect switched on with parameter values: index into the catalogue and its vector.
#[derive(Debug, Clone, PartialEq)]
pub struct ActiveEffect {
    /// Index into [`StartModel::catalogue`].
    pub index: usize,
    /// Parameters, physical units, in the order of [`EffectInfo::params`].
    pub params: Vec<f64>,
}

/// A simulated start: channels sampled uniformly from switch-on (t = 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Sample interval, s; `values[i]` holds on `[i·dt, (i+1)·dt)`.
    pub dt_s: f64,
    /// Channels the model produces (at least `i_motor_a`, RMS per supply cycle), SI as named.
    pub channels: BTreeMap<Channel, Vec<f64>>,
}

impl Run {
    /// The motor current, A RMS.
    pub fn current(&self) -> &[f64] {
        self.channels
            .get(&Channel::IMotorA)
            .map(Vec::as_slice)
            .unwrap_or(&[])
    }
    /// Duration, s.
    pub fn duration_s(&self) -> f64 {
        self.current().len() as f64 * self.dt_s
    }
}

/// A drive model that diagnosis can fit.
pub trait StartModel: Sync {
    /// The catalogue of optional effects (same order on every call).
    fn catalogue(&self) -> Vec<EffectInfo>;
    /// The nominal unknowns for a mode — levels a site never knows exactly (empty-belt
    /// resistance, shear level, supply voltage) — with physical bounds; `start` = nominal.
    fn unknowns(&self, mode: LoadMode) -> Vec<Unknown>;
    /// Simulate a direct-on-line start from standstill for `t_end_s` seconds, sampled at
    /// `dt_s` (the model may round it), with the unknowns set to `levels` (order of
    /// [`StartModel::unknowns`]) and the listed effects switched on.
    fn simulate(
        &self,
        mode: LoadMode,
        levels: &[f64],
        effects: &[ActiveEffect],
        t_end_s: f64,
        dt_s: f64,
    ) -> Result<Run, String>;
    /// Channel value before switch-on (0 A for the current; the supply voltage for `v_line_v`).
    fn before_switch_on(&self, channel: Channel, levels: &[f64], mode: LoadMode) -> f64 {
        let _ = (levels, mode);
        match channel {
            Channel::IMotorA | Channel::PKw | Channel::NMotorRpm | Channel::VBeltMps => 0.0,
            _ => f64::NAN,
        }
    }
    /// Short name of the model for the report (e.g. "drivetrain dq model, data-sheet fit").
    fn name(&self) -> String;
}
