//! Adapter: the `drivetrain` crate as a [`StartModel`] — its [`drivetrain::Effect`] enum
//! is the catalogue, the machine parameters of `models/diagnose_priors.toml` map onto its
//! [`DriveParams`], and a direct-on-line start is stepped with [`drivetrain::Drive`].

use drivetrain::{Drive, DriveParams, Effect, LoadSpec, ShearSpec};

use feeder_model::recording::{Channel, LoadMode};

use super::fit::Param;
use super::model::{ActiveEffect, Beyond, EffectInfo, Run, Series, Side, StartModel};
use super::priors::{Prior, Priors};

/// Source resistance as a fraction of the source reactance in the calibrated machine
/// (X/R = 2.5: transformer plus cable at this size).
pub const SOURCE_R_OVER_X: f64 = 0.4;

/// Largest RK4 sub-step of a fitting run, s (the model's output interval).
pub const FIT_SUBSTEP_S: f64 = 0.002;

/// Output interval of the phase-a current during the inrush, s (40 points per mains cycle).
pub const FINE_DT_S: f64 = 0.5e-3;
/// How long the phase-a current is kept at the fine interval after switch-on, s: the
/// stator DC offset decays with the stator time constant (tens of ms).
pub const FINE_SPAN_S: f64 = 0.25;

/// The machine parameters the adapter understands, in the order they are fitted.
pub const MACHINE_PARAMS: [&str; 24] = [
    "supply_v",
    "source_x_ohm",
    "xm_scale",
    "r_run_scale",
    "r_start_scale",
    "x_stator_scale",
    "x_start_scale",
    "x_run_scale",
    "j_motor_kgm2",
    "j_secondary_kgm2",
    "load_mass_scale",
    "initial_fill",
    "delay_tau_s",
    "fill_rate_exponent",
    "fill_exponent",
    "lambda_scale",
    "lambda_slip_scale",
    "belt_stiffness_n_m",
    "belt_damping_ratio",
    "resistance_kn",
    "empty_resistance_kn",
    "resistance_speed_share",
    "shear_kn",
    "switch_angle_deg",
];

/// One catalogue entry: a drivetrain effect, in a variant where some of its parameters
/// are fixed (a meter's RC detector or its block window are two shapes of one
/// `meter_lag`, fitted separately: a mixture of the two has two basins).
#[derive(Debug, Clone)]
struct Entry {
    effect: Effect,
    variant: &'static str,
    /// (parameter index, value) held fixed.
    fixed: Vec<(usize, f64)>,
}

impl Entry {
    fn all() -> Vec<Entry> {
        let mut v = Vec::new();
        for e in Effect::catalogue() {
            if matches!(e, Effect::MeterLag { .. }) {
                v.push(Entry {
                    effect: e.clone(),
                    variant: "RC detector",
                    fixed: vec![(1, 1.0)],
                });
                v.push(Entry {
                    effect: e,
                    variant: "block window",
                    fixed: vec![(1, 0.0)],
                });
            } else {
                v.push(Entry {
                    effect: e,
                    variant: "",
                    fixed: vec![],
                });
            }
        }
        v
    }

    /// The free parameters' positions.
    fn free(&self) -> Vec<usize> {
        (0..self.effect.bounds().len())
            .filter(|i| !self.fixed.iter().any(|(k, _)| k == i))
            .collect()
    }

    /// The full parameter vector from the free ones.
    fn full(&self, free: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.effect.bounds().len());
        let mut it = free.iter();
        for i in 0..self.effect.bounds().len() {
            match self.fixed.iter().find(|(k, _)| *k == i) {
                Some((_, v)) => out.push(*v),
                None => out.push(it.next().copied().unwrap_or(f64::NAN)),
            }
        }
        out
    }
}

/// The drivetrain model with its data-sheet fit done once.
#[derive(Debug, Clone)]
pub struct DriveModel {
    params: DriveParams,
    catalogue: Vec<Entry>,
    priors: Priors,
}

/// An error building the diagnosis model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The drive parameters are invalid or the motor fit failed.
    #[error(transparent)]
    Drive(#[from] drivetrain::Error),
    /// The priors do not match the machine parameters.
    #[error("priors: {0}")]
    Priors(String),
}

impl DriveModel {
    /// Build from drive parameters (fits the motor circuit if needed) and the built-in
    /// priors. Effects already in `params` stay on (they are part of the nominal model).
    pub fn new(params: DriveParams) -> Result<DriveModel, ModelError> {
        DriveModel::with_priors(params, Priors::builtin())
    }

    /// Build with a given prior table; it must hold a prior for every machine parameter
    /// (except the switch angle, which is uniform) and nothing else.
    pub fn with_priors(mut params: DriveParams, priors: Priors) -> Result<DriveModel, ModelError> {
        params.resolve()?;
        for name in MACHINE_PARAMS.iter().filter(|n| **n != "switch_angle_deg") {
            if priors.get(name).is_none() {
                return Err(ModelError::Priors(format!("no prior for `{name}`")));
            }
        }
        if let Some(p) = priors
            .entries
            .iter()
            .find(|p| !MACHINE_PARAMS.contains(&p.name.as_str()) || p.name == "switch_angle_deg")
        {
            return Err(ModelError::Priors(format!(
                "`{}` is not a machine parameter (known: {})",
                p.name,
                MACHINE_PARAMS.join(", ")
            )));
        }
        Ok(DriveModel {
            params,
            catalogue: Entry::all(),
            priors,
        })
    }

    /// The default drive of `models/` (reference-data §8 typical values).
    pub fn default_drive() -> Result<DriveModel, ModelError> {
        DriveModel::new(DriveParams::default())
    }

    /// The drive parameters (resolved).
    pub fn params(&self) -> &DriveParams {
        &self.params
    }

    /// The priors in use.
    pub fn priors(&self) -> &Priors {
        &self.priors
    }

    /// The catalogue entry `index` with its free parameters `p`.
    pub fn effect(&self, index: usize, p: &[f64]) -> Result<Effect, String> {
        let entry = self
            .catalogue
            .get(index)
            .ok_or_else(|| format!("no effect #{index}"))?;
        let mut e = entry.effect.clone();
        e.set_params(&entry.full(p)).map_err(|e| e.to_string())?;
        Ok(e)
    }

    /// Index of the first catalogue entry of an effect name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.catalogue.iter().position(|e| e.effect.name() == name)
    }

    /// The catalogue entry and free parameters that stand for a drivetrain effect given by
    /// its name and full parameter vector (the variant whose fixed values it has).
    pub fn active(&self, name: &str, full: &[f64]) -> Result<ActiveEffect, String> {
        self.catalogue
            .iter()
            .enumerate()
            .find(|(_, e)| {
                e.effect.name() == name
                    && e.fixed
                        .iter()
                        .all(|&(k, v)| full.get(k).is_some_and(|x| (x - v).abs() < 1e-12))
            })
            .map(|(index, e)| ActiveEffect {
                index,
                params: e.free().iter().map(|&k| full[k]).collect(),
            })
            .ok_or_else(|| format!("no catalogue entry for `{name}` with parameters {full:?}"))
    }

    /// The machine priors of a mode, in fit order (the switch angle has none: see
    /// [`StartModel::machine`]).
    fn machine_priors(&self, mode: LoadMode) -> Vec<&Prior> {
        MACHINE_PARAMS
            .iter()
            .filter_map(|n| self.priors.get(n))
            .filter(|p| p.modes.contains(&mode))
            .collect()
    }

    /// The data-sheet drive (no calibration, a stiff supply) at supply voltage `v`, with
    /// `load` and the given effects: the steady-state checks of the site figures use it.
    pub fn data_sheet_params(
        &self,
        v: f64,
        load: LoadSpec,
        effects: &[ActiveEffect],
    ) -> Result<DriveParams, String> {
        let mut p = self.params.clone();
        p.supply.line_voltage_v = v;
        p.load = load;
        for a in effects {
            p.set_effect(self.effect(a.index, &a.params)?);
        }
        Ok(p)
    }

    /// Drive parameters for a mode, machine values (order of [`StartModel::machine`]) and
    /// effects.
    pub fn configure(
        &self,
        mode: LoadMode,
        machine: &[f64],
        effects: &[ActiveEffect],
    ) -> Result<DriveParams, String> {
        let names = self.machine(mode);
        if machine.len() != names.len() {
            return Err(format!(
                "{} machine values for {} parameters",
                machine.len(),
                names.len()
            ));
        }
        let mut p = self.params.clone();
        let base = &self.params;
        let mut circuit = base
            .motor
            .circuit
            .ok_or_else(|| "motor circuit not fitted".to_string())?;
        if mode == LoadMode::Empty {
            p.conveyor.load_mass_kg_m = 0.0;
        }
        let (mut src_x, mut belt_k, mut belt_zeta) = (0.0, None, None);
        let mut load = LoadSpec::empty(0.0);
        for (par, &v) in names.iter().zip(machine) {
            match par.name.as_str() {
                "supply_v" => p.supply.line_voltage_v = v,
                "source_x_ohm" => src_x = v,
                "xm_scale" => circuit.xm_ohm *= v,
                "r_run_scale" => circuit.r2_ohm *= v,
                "r_start_scale" => circuit.r1_ohm *= v,
                "x_stator_scale" => circuit.xls_ohm *= v,
                "x_start_scale" => circuit.x1_ohm *= v,
                "x_run_scale" => circuit.x2_ohm *= v,
                "j_motor_kgm2" => {
                    let j0 = base.motor.datasheet.inertia_kgm2 + base.coupling.primary_inertia_kgm2;
                    p.motor.datasheet.inertia_kgm2 = base.motor.datasheet.inertia_kgm2 * v / j0;
                    p.coupling.primary_inertia_kgm2 = base.coupling.primary_inertia_kgm2 * v / j0;
                }
                "j_secondary_kgm2" => {
                    let j0 = base.coupling.secondary_inertia_kgm2 + base.gearbox.input_inertia_kgm2;
                    p.coupling.secondary_inertia_kgm2 =
                        base.coupling.secondary_inertia_kgm2 * v / j0;
                    p.gearbox.input_inertia_kgm2 = base.gearbox.input_inertia_kgm2 * v / j0;
                }
                "load_mass_scale" => {
                    p.conveyor.pulley_inertia_kgm2 *= v;
                    p.conveyor.belt_mass_kg_m *= v;
                    p.conveyor.load_mass_kg_m *= v;
                }
                "initial_fill" => p.coupling.initial_fill = v,
                "delay_tau_s" => p.coupling.delay_tau_s = v,
                "fill_exponent" => p.coupling.fill_exponent = v,
                "fill_rate_exponent" => p.coupling.fill_rate_exponent = v,
                "lambda_scale" => {
                    for l in p.coupling.lambda_value.iter_mut() {
                        *l *= v;
                    }
                }
                "lambda_slip_scale" => {
                    let c = p.coupling.clone();
                    for (l, s) in p.coupling.lambda_value.iter_mut().zip(&c.lambda_slip) {
                        *l = c.lambda_full((s / v).min(1.0));
                    }
                }
                "belt_stiffness_n_m" => belt_k = Some(v),
                "belt_damping_ratio" => belt_zeta = Some(v),
                "resistance_kn" | "empty_resistance_kn" => load.resistance_n = v * 1e3,
                "shear_kn" => load.shear = ShearSpec::Constant { force_n: v * 1e3 },
                "resistance_speed_share" => load.speed_share = v,
                "switch_angle_deg" => p.supply.switch_angle_deg = v,
                other => return Err(format!("unknown machine parameter `{other}`")),
            }
        }
        p.motor.circuit = Some(circuit);
        // fitting steps at the output interval after the inrush: |λ|·h ≤ 1 of the fastest
        // electrical mode keeps the current within 0.01 A of 0.2 ms steps (test
        // `coarse_fitting_steps_match_fine_ones`) at half the cost of the default 0.5
        p.solver.max_substep_s = FIT_SUBSTEP_S;
        p.solver.max_lambda_h = 1.0;
        // the machine's supply impedance and belt strand are the catalogue effects' physics
        // at their prior values; an active effect of the same kind replaces them
        if src_x > 0.0 {
            p.set_effect(Effect::SupplyVoltageSag {
                source_r_ohm: (SOURCE_R_OVER_X * src_x).min(0.2),
                source_x_ohm: src_x.min(0.3),
            });
        }
        if let (Some(k), Some(z)) = (belt_k, belt_zeta) {
            p.set_effect(Effect::BeltElasticity {
                stiffness_n_m: k.clamp(2e5, 2e7),
                damping_ratio: z.clamp(0.01, 0.5),
            });
        }
        for a in effects {
            p.set_effect(self.effect(a.index, &a.params)?);
        }
        p.load = load;
        Ok(p)
    }
}

/// The recorded channels over one output interval from `prev` to `o`: the current `i` as
/// given (its RMS over the interval), every other channel the interval's mid value.
pub(crate) fn interval_values(
    prev: &drivetrain::Outputs,
    o: &drivetrain::Outputs,
    i: f64,
) -> [(Channel, f64); 6] {
    let mid = |f: fn(&drivetrain::Outputs) -> f64| 0.5 * (f(prev) + f(o));
    [
        (Channel::IMotorA, i),
        (Channel::VLineV, mid(|o| o.v_line_v)),
        (Channel::NMotorRpm, mid(|o| o.n_motor_rpm)),
        (Channel::VBeltMps, mid(|o| o.v_belt_mps)),
        (Channel::PKw, mid(|o| o.p_w / 1e3)),
        (Channel::FShearKn, mid(|o| o.f_shear_n / 1e3)),
    ]
}

/// How a fitting run is stepped and sampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sampling {
    /// Output interval (and sub-step) after the inrush, s.
    pub dt_s: f64,
    /// Output interval (and sub-step) once the motor runs steadily near synchronous speed,
    /// s (`dt_s` to keep one interval throughout).
    pub dt_steady_s: f64,
    /// `|λ|·h` allowed in steady running (see [`drivetrain::SolverParams::max_lambda_h`]).
    pub lambda_h_steady: f64,
}

impl Sampling {
    /// The sampling of fitting runs: 2 ms after the inrush, 5 ms once the motor runs
    /// steadily (test `coarse_fitting_steps_match_fine_ones` bounds what that costs).
    pub const FIT: Sampling = Sampling {
        dt_s: FIT_SUBSTEP_S,
        dt_steady_s: 0.005,
        lambda_h_steady: 2.0,
    };

    /// One interval throughout (a reference).
    pub fn uniform(dt_s: f64) -> Sampling {
        Sampling {
            dt_s,
            dt_steady_s: dt_s,
            lambda_h_steady: 1.0,
        }
    }
}

/// The motor runs steadily: above 95 % of synchronous speed, accelerating less than
/// 20 rpm/s, 0.5 s after switch-on at the earliest.
fn steady_motor(t: f64, n_rpm: f64, dn_rpm_s: f64, n_sync: f64) -> bool {
    t > 0.5 && n_rpm > 0.95 * n_sync && dn_rpm_s.abs() < 20.0
}

/// Step a DOL start and sample it: the recorded phase's current every [`FINE_DT_S`] over
/// the first [`FINE_SPAN_S`] (while the stator DC offset makes the phases differ; with a
/// lagging meter its reading instead), then every channel at `s.dt_s`, coarser once the
/// motor runs steadily.
pub fn simulate_run(p: &DriveParams, t_end_s: f64, s: Sampling) -> Result<Run, String> {
    let mut d = Drive::new(p).map_err(|e| e.to_string())?;
    let lagged = p
        .effects
        .iter()
        .any(|e| matches!(e, Effect::MeterLag { .. }));
    let n_sync = 120.0 * p.supply.frequency_hz / p.motor.datasheet.poles as f64;
    let mut run = Run::default();
    for c in Channel::ALL {
        run.channels.insert(c, Series::default());
    }
    let mut prev = d.outputs();
    let (mut ia_prev, mut t, mut dt) = (prev.i_phase_a_a, 0.0, FINE_DT_S);
    let mut steady = false;
    let step_err = |e: drivetrain::Error| e.to_string();
    while t < t_end_s - 1e-12 {
        if t >= FINE_SPAN_S - 1e-12 && dt < s.dt_s {
            dt = s.dt_s;
        }
        let t_next = (t + dt).min(t_end_s);
        d.step(t_next - d.time_s()).map_err(step_err)?;
        let o = d.outputs();
        let h = t_next - t;
        let mid = |f: fn(&drivetrain::Outputs) -> f64| 0.5 * (f(&prev) + f(&o));
        let i = if lagged {
            mid(|o| o.i_rms_a)
        } else if t_next <= FINE_SPAN_S + 1e-12 {
            // the recorded phase while the DC offset lasts (a trapezoid on i²)
            (0.5 * (ia_prev * ia_prev + o.i_phase_a_a * o.i_phase_a_a)).sqrt()
        } else {
            ((o.i_ms_integral_a2s - prev.i_ms_integral_a2s) / h)
                .max(0.0)
                .sqrt()
        };
        for (c, v) in interval_values(&prev, &o, i) {
            if let Some(x) = run.channels.get_mut(&c) {
                x.ends_s.push(t_next);
                x.values.push(v);
            }
        }
        if !steady
            && s.dt_steady_s > s.dt_s
            && steady_motor(
                t_next,
                o.n_motor_rpm,
                (o.n_motor_rpm - prev.n_motor_rpm) / h,
                n_sync,
            )
        {
            steady = true;
            dt = s.dt_steady_s;
            d.set_substep_limits(s.dt_steady_s, s.lambda_h_steady)
                .map_err(step_err)?;
        }
        ia_prev = o.i_phase_a_a;
        prev = o;
        t = t_next;
    }
    Ok(run)
}

impl StartModel for DriveModel {
    fn catalogue(&self) -> Vec<EffectInfo> {
        self.catalogue
            .iter()
            .map(|entry| {
                let e = &entry.effect;
                let p0 = e.params();
                let bounds = e.bounds();
                let params: Vec<Param> = entry
                    .free()
                    .into_iter()
                    .map(|k| {
                        let (b, v) = (&bounds[k], p0[k]);
                        let w = b.max - b.min;
                        Param::uniform(
                            b.name,
                            b.min,
                            b.max,
                            v.clamp(b.min + 0.02 * w, b.max - 0.02 * w),
                        )
                    })
                    .collect();
                let modes = match e {
                    // both act on the hopper shear, which an empty belt does not have
                    Effect::HopperDrawdown { .. } | Effect::BreakawayFriction { .. } => {
                        vec![LoadMode::Loaded]
                    }
                    _ => vec![LoadMode::Loaded, LoadMode::Empty],
                };
                let replaces: &[&str] = match e {
                    Effect::SupplyVoltageSag { .. } => &["source_x_ohm"],
                    Effect::CouplingFillDelay { .. } => &["initial_fill", "delay_tau_s"],
                    Effect::BeltElasticity { .. } => &["belt_stiffness_n_m", "belt_damping_ratio"],
                    Effect::MotorMagnetizing { .. } => &["xm_scale"],
                    _ => &[],
                };
                // (effect parameter, machine parameter, side, the machine's own conflict
                // names the effect). The magnetizing reactance is not specific: the
                // calibrated X_m scale of another motor structure also moves beyond 3σ
                // under a phase unbalance, belt slip or a meter lag (docs/diagnose.md, "Decisions
                // made while looking at the development suites"); the supply reactance, the fill law and the belt stiffness
                // did not on any recording without their effect.
                let beyond: &[(&str, &str, Side, bool)] = match e {
                    Effect::SupplyVoltageSag { .. } => {
                        &[("source_x_ohm", "source_x_ohm", Side::Above, true)]
                    }
                    Effect::CouplingFillDelay { .. } => &[
                        ("tau_s", "delay_tau_s", Side::Above, true),
                        ("initial_fill", "initial_fill", Side::Below, true),
                    ],
                    Effect::BeltElasticity { .. } => {
                        &[("stiffness_n_m", "belt_stiffness_n_m", Side::Below, true)]
                    }
                    Effect::MotorMagnetizing { .. } => {
                        &[("scale", "xm_scale", Side::Either, false)]
                    }
                    _ => &[],
                };
                // only the parameters this variant fits
                let beyond: Vec<Beyond> = beyond
                    .iter()
                    .filter(|(p, _, _, _)| params.iter().any(|q: &Param| q.name == *p))
                    .map(|&(p, m, side, names)| Beyond {
                        effect_param: p.to_string(),
                        machine_param: m.to_string(),
                        side,
                        machine_conflict_names: names,
                    })
                    .collect();
                EffectInfo {
                    name: e.name().to_string(),
                    variant: entry.variant.to_string(),
                    description: describe(e),
                    params,
                    modes,
                    replaces: replaces.iter().map(|s| s.to_string()).collect(),
                    beyond,
                }
            })
            .collect()
    }

    fn machine(&self, mode: LoadMode) -> Vec<Param> {
        let mut v: Vec<Param> = self
            .machine_priors(mode)
            .iter()
            .map(|p| p.param())
            .collect();
        // the contactor's closing angle sets the DC offset of the recorded phase in the first
        // cycles; nothing about it is known
        // (periodic in 180°: the bounds reach past both ends so the optimum is never at one)
        v.push(Param::uniform("switch_angle_deg", -45.0, 225.0, 90.0));
        v
    }

    fn machine_prior(&self, name: &str) -> Option<Prior> {
        self.priors.get(name).cloned()
    }

    fn effect_start(&self, index: usize, mode: LoadMode, machine: &[f64]) -> Vec<f64> {
        let names = self.machine(mode);
        let get = |n: &str| names.iter().position(|p| p.name == n).map(|k| machine[k]);
        let cat = self.catalogue();
        let info = &cat[index];
        let mapped: Option<Vec<f64>> = match self.catalogue[index].effect {
            Effect::SupplyVoltageSag { .. } => {
                get("source_x_ohm").map(|x| vec![SOURCE_R_OVER_X * x, x])
            }
            Effect::CouplingFillDelay { .. } => get("delay_tau_s")
                .zip(get("initial_fill"))
                .map(|(t, f)| vec![t, f]),
            Effect::BeltElasticity { .. } => get("belt_stiffness_n_m")
                .zip(get("belt_damping_ratio"))
                .map(|(k, z)| vec![k, z]),
            Effect::MotorMagnetizing { .. } => get("xm_scale").map(|s| vec![s]),
            _ => None,
        };
        let start = mapped.unwrap_or_else(|| info.params.iter().map(|p| p.start).collect());
        start
            .iter()
            .zip(&info.params)
            .map(|(v, p)| {
                let w = p.hi - p.lo;
                v.clamp(p.lo + 1e-3 * w, p.hi - 1e-3 * w)
            })
            .collect()
    }

    fn absorb(&self, index: usize, mode: LoadMode, effect: &[f64], machine: &mut [f64]) {
        let names = self.machine(mode);
        let mut set = |n: &str, v: f64| {
            if let Some(k) = names.iter().position(|p| p.name == n) {
                machine[k] = v.clamp(names[k].lo, names[k].hi);
            }
        };
        match self.catalogue.get(index).map(|e| &e.effect) {
            Some(Effect::SupplyVoltageSag { .. }) => set("source_x_ohm", effect[1]),
            Some(Effect::CouplingFillDelay { .. }) => {
                set("delay_tau_s", effect[0]);
                set("initial_fill", effect[1]);
            }
            Some(Effect::BeltElasticity { .. }) => {
                set("belt_stiffness_n_m", effect[0]);
                set("belt_damping_ratio", effect[1]);
            }
            Some(Effect::MotorMagnetizing { .. }) => set("xm_scale", effect[0]),
            _ => {}
        }
    }

    fn simulate(
        &self,
        mode: LoadMode,
        machine: &[f64],
        effects: &[ActiveEffect],
        t_end_s: f64,
    ) -> Result<Run, String> {
        let p = self.configure(mode, machine, effects)?;
        simulate_run(&p, t_end_s, Sampling::FIT)
    }

    fn before_switch_on(&self, channel: Channel, machine: &[f64], mode: LoadMode) -> f64 {
        match channel {
            Channel::VLineV => self
                .machine(mode)
                .iter()
                .position(|p| p.name == "supply_v")
                .map(|k| machine[k])
                .unwrap_or(f64::NAN),
            _ => 0.0,
        }
    }

    fn effect_mode_hz(
        &self,
        mode: LoadMode,
        machine: &[f64],
        effect: &ActiveEffect,
    ) -> Option<f64> {
        let entry = self.catalogue.get(effect.index)?;
        if !matches!(entry.effect, Effect::BeltElasticity { .. }) {
            return None;
        }
        self.configure(mode, machine, std::slice::from_ref(effect))
            .ok()?
            .belt_mode_hz()
    }

    fn name(&self) -> String {
        "drivetrain: dq induction motor fitted to the data sheet, Voith 487 TSS coupling, \
         91.57:1 gearbox, 820 mm pulley, elastic belt strand (reference-data §8 typical values, \
         calibrated within models/diagnose_priors.toml)"
            .into()
    }
}

/// One line per effect for the report.
fn describe(e: &Effect) -> String {
    match e {
        Effect::SupplyVoltageSag { .. } => {
            "weak supply: source impedance beyond a stiff supply's, the terminal voltage sags in the inrush"
        }
        Effect::CouplingFillDelay { .. } => {
            "delay-chamber fill slower than the coupling's data: torque builds up late"
        }
        Effect::BreakawayFriction { .. } => {
            "static hopper shear above dynamic over the first travel"
        }
        Effect::BeltElasticity { .. } => {
            "belt/take-up softer than the belt's EA: a belt mode during acceleration"
        }
        Effect::MeterLag { .. } => {
            "the current's meter averages over a window longer than declared (clamp-meter lag; an RC detector has τ = window/2)"
        }
        Effect::HopperDrawdown { .. } => "hopper shear falling as the hopper empties",
        Effect::ColdCouplingOil { .. } => "viscous drag of cold coupling oil, fading with warm-up",
        Effect::MotorMagnetizing { .. } => {
            "magnetizing current beyond the data sheet's no-load range"
        }
    }
    .into()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An effect that stands for a machine parameter beyond its prior must reach at least as
    /// far on its side as the calibrated machine can: else a recording the machine already
    /// reads at its hard bound's side (a drain slower than the effect's range) is explained
    /// worse by the effect than by the machine, and the effect can never be named.
    #[test]
    fn an_effect_reaches_as_far_as_the_machine_parameter_it_stands_for() {
        let m = DriveModel::default_drive().unwrap();
        for mode in [LoadMode::Loaded, LoadMode::Empty] {
            let machine = m.machine(mode);
            for info in m.catalogue() {
                for b in &info.beyond {
                    let Some(q) = machine.iter().find(|q| q.name == b.machine_param) else {
                        continue;
                    };
                    let e = info
                        .params
                        .iter()
                        .find(|p| p.name == b.effect_param)
                        .unwrap();
                    let ((qlo, qhi), (elo, ehi)) = ((q.lo, q.hi), (e.lo, e.hi));
                    let reaches = match b.side {
                        Side::Above => ehi >= qhi,
                        Side::Below => elo <= qlo,
                        Side::Either => elo <= qlo && ehi >= qhi,
                    };
                    assert!(
                        reaches,
                        "{}.{} spans {elo}–{ehi}, the machine's {} {qlo}–{qhi} ({:?})",
                        info.name, b.effect_param, b.machine_param, b.side
                    );
                }
            }
        }
    }

    #[test]
    fn the_belt_mode_is_the_reference_datas_and_only_the_strand_adds_one() {
        let m = DriveModel::default_drive().unwrap();
        let k = m.index_of("belt_elasticity").unwrap();
        let hz = |mode: LoadMode, stiffness: f64| {
            let machine: Vec<f64> = m.machine(mode).iter().map(|p| p.start).collect();
            let e = ActiveEffect {
                index: k,
                params: vec![stiffness, 0.04],
            };
            m.effect_mode_hz(mode, &machine, &e).unwrap()
        };
        // reference-data §8: EA/L ≈ 1.9e6 N/m with belt and load swings at ≈ 1.5 Hz
        let loaded = hz(LoadMode::Loaded, 1.9e6);
        assert!((1.3..1.7).contains(&loaded), "{loaded} Hz");
        // f ∝ √k
        let soft = hz(LoadMode::Loaded, 1.9e6 / 4.0);
        assert!((soft / loaded - 0.5).abs() < 1e-9, "{soft} vs {loaded}");
        // the empty belt alone is lighter: a higher mode
        assert!(hz(LoadMode::Empty, 1.9e6) > 2.0 * loaded);
        // an effect that adds no mode
        let lag = m.index_of("meter_lag").unwrap();
        let machine: Vec<f64> = m
            .machine(LoadMode::Loaded)
            .iter()
            .map(|p| p.start)
            .collect();
        let e = ActiveEffect {
            index: lag,
            params: vec![0.5],
        };
        assert_eq!(m.effect_mode_hz(LoadMode::Loaded, &machine, &e), None);
    }
}
