//! What diagnosis needs from a drive model: the machine parameters with their priors, the
//! catalogue of optional physical effects with parameter bounds, and a simulated
//! direct-on-line start. The drivetrain adapter implements [`StartModel`]; tests may use a
//! synthetic one.

use std::collections::BTreeMap;

use feeder_model::recording::{Channel, LoadMode};

use super::fit::Param;
use super::priors::Prior;

/// One named effect of the catalogue.
#[derive(Debug, Clone, PartialEq)]
pub struct EffectInfo {
    /// Name, e.g. `coupling_fill_delay`.
    pub name: String,
    /// Variant of the effect's law (empty if it has one), e.g. `RC detector`: variants of
    /// one name are one explanation.
    pub variant: String,
    /// One line: what physics it adds.
    pub description: String,
    /// Parameters with physical bounds and uniform priors; `start` is the model's default.
    pub params: Vec<Param>,
    /// Modes it can occur in (e.g. `hopper_drawdown` only loaded).
    pub modes: Vec<LoadMode>,
    /// Machine parameters whose physics this effect takes over: with the effect on they
    /// are not fitted and their prior no longer applies (e.g. `coupling_fill_delay` takes the
    /// fill law's initial fill and time constant beyond the coupling data's range).
    pub replaces: Vec<String>,
    /// For an effect that replaces machine parameters: which of its parameters stands for
    /// which machine parameter, and on which side of that parameter's prior the effect lies
    /// (a weak supply has a *larger* source reactance). The effect is named when the
    /// recording needs the parameter there, beyond its prior ([`crate::explain`]).
    pub beyond: Vec<Beyond>,
}

/// Which side of a machine parameter's prior an effect lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Above the prior (e.g. a slower delay-chamber drain).
    Above,
    /// Below the prior (e.g. a softer belt).
    Below,
    /// Either side (a magnetizing reactance off the data sheet either way).
    Either,
}

impl Side {
    /// True if a prior shift `z` (in σ, signed) lies on this side.
    pub fn holds(self, z: f64) -> bool {
        match self {
            Side::Above => z > 0.0,
            Side::Below => z < 0.0,
            Side::Either => true,
        }
    }
}

/// An effect parameter that stands for a machine parameter beyond its prior.
#[derive(Debug, Clone, PartialEq)]
pub struct Beyond {
    /// Name of the effect's parameter (in [`EffectInfo::params`]).
    pub effect_param: String,
    /// Name of the machine parameter (in [`StartModel::machine`]), same unit.
    pub machine_param: String,
    /// Side of the prior the effect lies on.
    pub side: Side,
    /// The calibrated machine's own estimate of `machine_param` beyond
    /// [`crate::explain::CONFLICT_Z`] on `side` names the effect: the parameter is
    /// specific to it (nothing else a start-up recording holds moves it that far).
    pub machine_conflict_names: bool,
}

/// An effect switched on with parameter values: index into the catalogue and its vector.
#[derive(Debug, Clone, PartialEq)]
pub struct ActiveEffect {
    /// Index into [`StartModel::catalogue`].
    pub index: usize,
    /// Parameters, physical units, in the order of [`EffectInfo::params`].
    pub params: Vec<f64>,
}

/// One channel of a simulated start: piecewise constant, value `values[k]` on
/// `[ends_s[k−1], ends_s[k])` from switch-on (t = 0; `ends_s[−1]` = 0).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// End of each interval, s, ascending.
    pub ends_s: Vec<f64>,
    /// Value on each interval (the interval's true RMS for the current, its mean otherwise).
    pub values: Vec<f64>,
}

impl Series {
    /// Values on a uniform grid of `dt_s` from 0 (the interval each grid point falls in).
    pub fn uniform(&self, dt_s: f64) -> Vec<f64> {
        let t_end = self.ends_s.last().copied().unwrap_or(0.0);
        let n = (t_end / dt_s).floor() as usize;
        let mut out = Vec::with_capacity(n);
        let mut k = 0;
        for i in 0..n {
            let t = (i as f64 + 0.5) * dt_s;
            while k + 1 < self.ends_s.len() && self.ends_s[k] <= t {
                k += 1;
            }
            out.push(self.values[k]);
        }
        out
    }

    /// Value at model time `t` (the last value after the end; `before` before 0).
    pub fn at(&self, t: f64, before: f64) -> f64 {
        if t < 0.0 || self.values.is_empty() {
            return before;
        }
        let k = self.ends_s.partition_point(|&e| e <= t);
        self.values[k.min(self.values.len() - 1)]
    }
}

/// A simulated start from switch-on (t = 0).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Run {
    /// Channels the model produces, SI as named. The current is that of the recorded phase
    /// while the stator DC offset makes the phases differ, the three-phase RMS after.
    pub channels: BTreeMap<Channel, Series>,
}

impl Run {
    /// The current series.
    pub fn current(&self) -> Option<&Series> {
        self.channels.get(&Channel::IMotorA)
    }
    /// Duration, s.
    pub fn duration_s(&self) -> f64 {
        self.current()
            .and_then(|s| s.ends_s.last().copied())
            .unwrap_or(0.0)
    }
}

/// A drive model that diagnosis can calibrate and extend.
pub trait StartModel: Sync {
    /// The catalogue of optional effects (same order on every call).
    fn catalogue(&self) -> Vec<EffectInfo>;
    /// The machine parameters of a mode, in a fixed order, each with bounds and a prior
    /// (Gaussian from the prior table, or uniform for what nothing is known about).
    fn machine(&self, mode: LoadMode) -> Vec<Param>;
    /// The documented prior of a machine parameter (source, unit), if it has one.
    fn machine_prior(&self, name: &str) -> Option<Prior>;
    /// Start values of an effect's parameters given the machine's values: for an effect
    /// that replaces machine parameters, their current values; else the catalogue default.
    fn effect_start(&self, index: usize, mode: LoadMode, machine: &[f64]) -> Vec<f64>;
    /// The machine values that an effect's parameters stand for, for the effects that
    /// replace machine parameters (the inverse of [`StartModel::effect_start`], clamped to
    /// the machine's bounds); other machine values are left as they are.
    fn absorb(&self, index: usize, mode: LoadMode, effect: &[f64], machine: &mut [f64]);
    /// Simulate a direct-on-line start from standstill for `t_end_s` seconds with the
    /// machine parameters `machine` (order of [`StartModel::machine`]) and the listed
    /// effects switched on, sampled finely enough for the instrument models.
    fn simulate(
        &self,
        mode: LoadMode,
        machine: &[f64],
        effects: &[ActiveEffect],
        t_end_s: f64,
    ) -> Result<Run, String>;
    /// Channel value before switch-on (0 for current, power and speeds; the supply voltage
    /// for `v_line_v`).
    fn before_switch_on(&self, channel: Channel, machine: &[f64], mode: LoadMode) -> f64;
    /// Short name of the model for the report.
    fn name(&self) -> String;
    /// The frequency \[Hz\] of the mechanical mode that effect `effect` adds with its values
    /// on the machine `machine` (`None`: the effect adds no mode). A mode above what the
    /// recording's sampling resolves leaves no trace an effect could be named by
    /// ([`crate::explain::resolves`]).
    fn effect_mode_hz(
        &self,
        _mode: LoadMode,
        _machine: &[f64],
        _effect: &ActiveEffect,
    ) -> Option<f64> {
        None
    }
}
