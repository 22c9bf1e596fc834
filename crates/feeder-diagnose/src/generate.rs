//! Generator of same-model regression recordings: the diagnosis's own drive model with
//! effects hidden in it. Not a proof that the method works on another machine (that is the
//! independent plant under `tests/plant/`), but a regression test of the whole chain.
//!
//! Each [`Case`] hides one or two catalogue effects (parameters different from every
//! default), or none (controls), or one effect outside the catalogue (an eccentric drive
//! pulley), in a start simulated by the drivetrain, then measures it like a site would:
//! levels off nominal (shear, empty resistance, supply voltage), an unknown switch-on on the
//! recorder's clock, sampling at 50, 10 or 1 Hz as interval RMS or mean, Gaussian
//! instrument noise (deterministic seed), and a column subset (often the current only).

use drivetrain::{Drive, Inputs, ShearSpec};

use feeder_model::recording::{Averaging, Channel, LoadMode, Recording, RecordingMeta};

use super::drive::{DriveModel, Sampling, simulate_run};
use super::model::{Run, StartModel};
use super::signal;

/// Physics outside the catalogue, for the "unexplained" case.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Foreign {
    /// An eccentric drive pulley: the belt force is modulated once per pulley revolution,
    /// `F_shear·(1 + a·sin(2π·x/(π·D)))` with `x` the belt travel (≈ 0.27 Hz at 0.7 m/s).
    EccentricPulley {
        /// Relative amplitude `a` of the force modulation.
        amplitude: f64,
    },
}

/// One concealed recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Name (file stem).
    pub name: &'static str,
    /// Loaded or empty.
    pub mode: LoadMode,
    /// Hidden catalogue effects (name, parameters).
    pub effects: Vec<(&'static str, Vec<f64>)>,
    /// True level: shear [kN] when loaded, resistance [kN] when empty.
    pub level_kn: f64,
    /// True supply voltage [V].
    pub supply_v: f64,
    /// Sampling rate [Hz].
    pub rate_hz: f64,
    /// How the instrument forms a sample.
    pub averaging: Averaging,
    /// Columns written besides `t_s`.
    pub columns: Vec<Channel>,
    /// Current noise σ [A].
    pub noise_a: f64,
    /// Recorder clock at switch-on [s].
    pub switch_on_s: f64,
    /// Recorder clock at the first sample [s].
    pub t_first_s: f64,
    /// Length of the recording [s].
    pub duration_s: f64,
    /// Outside-catalogue physics.
    pub foreign: Option<Foreign>,
    /// Noise seed.
    pub seed: u64,
}

impl Case {
    /// Effects the diagnosis must name.
    pub fn expected(&self) -> Vec<&'static str> {
        self.effects.iter().map(|e| e.0).collect()
    }
}

/// The concealed-data matrix: one case per catalogue effect, two controls, two combined
/// cases, one outside the catalogue.
pub fn cases() -> Vec<Case> {
    use Averaging::{Mean, Rms};
    use Channel::{IMotorA, PKw, VLineV};
    use LoadMode::{Empty, Loaded};
    let base = |name, mode, level_kn| Case {
        name,
        mode,
        effects: vec![],
        level_kn,
        supply_v: 525.0,
        rate_hz: 10.0,
        averaging: Rms,
        columns: vec![IMotorA],
        noise_a: 0.8,
        switch_on_s: 2.81,
        t_first_s: 0.0,
        duration_s: 35.0,
        foreign: None,
        seed: 1,
    };
    vec![
        Case {
            seed: 11,
            duration_s: 40.0,
            ..base("control_loaded", Loaded, 84.0)
        },
        Case {
            seed: 12,
            switch_on_s: 1003.37,
            t_first_s: 1000.0,
            ..base("control_empty", Empty, 19.0)
        },
        Case {
            effects: vec![("supply_voltage_sag", vec![0.035, 0.07])],
            rate_hz: 50.0,
            columns: vec![IMotorA, VLineV],
            supply_v: 510.0,
            seed: 13,
            ..base("supply_voltage_sag", Loaded, 86.0)
        },
        Case {
            effects: vec![("coupling_fill_delay", vec![16.0, 0.25])],
            averaging: Mean,
            duration_s: 40.0,
            switch_on_s: 4.13,
            seed: 14,
            ..base("coupling_fill_delay", Loaded, 95.0)
        },
        Case {
            effects: vec![("breakaway_friction", vec![1.6, 0.4])],
            rate_hz: 50.0,
            seed: 15,
            ..base("breakaway_friction", Loaded, 88.0)
        },
        Case {
            effects: vec![("belt_elasticity", vec![8e5, 0.04])],
            rate_hz: 50.0,
            seed: 16,
            ..base("belt_elasticity", Loaded, 92.0)
        },
        Case {
            effects: vec![("meter_lag", vec![1.2, 0.0])],
            rate_hz: 50.0,
            seed: 17,
            ..base("meter_lag", Loaded, 90.0)
        },
        Case {
            effects: vec![("hopper_drawdown", vec![0.006])],
            rate_hz: 1.0,
            averaging: Mean,
            duration_s: 120.0,
            switch_on_s: 5.4,
            seed: 18,
            ..base("hopper_drawdown", Loaded, 97.0)
        },
        Case {
            effects: vec![("cold_coupling_oil", vec![0.09, 25.0])],
            duration_s: 60.0,
            seed: 19,
            ..base("cold_coupling_oil", Empty, 22.0)
        },
        Case {
            effects: vec![("motor_magnetizing", vec![0.8])],
            columns: vec![IMotorA, PKw],
            seed: 20,
            ..base("motor_magnetizing", Empty, 18.0)
        },
        Case {
            effects: vec![
                ("coupling_fill_delay", vec![16.0, 0.28]),
                ("hopper_drawdown", vec![0.005]),
            ],
            duration_s: 90.0,
            seed: 21,
            ..base("combined_fill_delay_drawdown", Loaded, 89.0)
        },
        Case {
            effects: vec![
                ("supply_voltage_sag", vec![0.03, 0.08]),
                ("belt_elasticity", vec![7e5, 0.05]),
            ],
            rate_hz: 50.0,
            columns: vec![IMotorA, VLineV],
            seed: 22,
            ..base("combined_sag_elasticity", Loaded, 87.0)
        },
        Case {
            foreign: Some(Foreign::EccentricPulley { amplitude: 0.07 }),
            duration_s: 60.0,
            seed: 23,
            ..base("eccentric_pulley", Loaded, 91.0)
        },
    ]
}

/// Deterministic standard normal numbers (64-bit LCG + Box–Muller).
pub struct Gauss(u64);

impl Gauss {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Gauss {
        Gauss(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(1))
    }
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    /// The next standard normal number.
    pub fn sample(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    }
}

/// The machine vector of a case: the prior centres with the case's supply voltage and level.
fn machine_of(model: &DriveModel, case: &Case) -> Vec<f64> {
    model
        .machine(case.mode)
        .iter()
        .map(|p| match p.name.as_str() {
            "supply_v" => case.supply_v,
            "shear_kn" | "empty_resistance_kn" => case.level_kn,
            _ => p.start,
        })
        .collect()
}

/// Simulate with an eccentric pulley by stepping the drive with an external shear.
fn simulate_eccentric(
    model: &DriveModel,
    case: &Case,
    amplitude: f64,
    t_end_s: f64,
    dt_s: f64,
) -> Result<Run, String> {
    let mut p = model.configure(case.mode, &machine_of(model, case), &[])?;
    p.load.shear = ShearSpec::External;
    let d_pulley = p.conveyor.pulley_diameter_m;
    let mut d = Drive::new(&p).map_err(|e| e.to_string())?;
    let n = (t_end_s / dt_s).round() as usize;
    let mut run = Run::default();
    let mut prev = d.outputs();
    for k in 1..=n {
        let f = case.level_kn
            * 1e3
            * (1.0
                + amplitude
                    * (2.0 * std::f64::consts::PI * prev.x_belt_m
                        / (std::f64::consts::PI * d_pulley))
                        .sin());
        d.set_inputs(&Inputs {
            shear_force_n: Some(f),
            ..Inputs::default()
        })
        .map_err(|e| e.to_string())?;
        let t = k as f64 * dt_s;
        d.step(t - d.time_s()).map_err(|e| e.to_string())?;
        let o = d.outputs();
        let i = ((o.i_ms_integral_a2s - prev.i_ms_integral_a2s) / dt_s)
            .max(0.0)
            .sqrt();
        for (ch, v) in super::drive::interval_values(&prev, &o, i) {
            let s = run.channels.entry(ch).or_default();
            s.ends_s.push(t);
            s.values.push(v);
        }
        prev = o;
    }
    Ok(run)
}

/// Generate the recording of a case (in memory; [`Recording::to_csv`] writes it).
pub fn generate(model: &DriveModel, case: &Case) -> Result<Recording, String> {
    // finer than the diagnosis (2 ms): the data are not made at the model's resolution
    let dt = 0.001;
    let t_model_end = case.t_first_s + case.duration_s - case.switch_on_s + 0.5;
    let run = match case.foreign {
        Some(Foreign::EccentricPulley { amplitude }) => {
            simulate_eccentric(model, case, amplitude, t_model_end, dt)?
        }
        None => {
            let effects = case
                .effects
                .iter()
                .map(|(name, p)| model.active(name, p))
                .collect::<Result<Vec<_>, String>>()?;
            let p = model.configure(case.mode, &machine_of(model, case), &effects)?;
            simulate_run(&p, t_model_end, Sampling::uniform(dt))?
        }
    };
    let n = (case.duration_s * case.rate_hz).round() as usize;
    let t: Vec<f64> = (1..=n)
        .map(|k| case.t_first_s + k as f64 / case.rate_hz)
        .collect();
    let mut g = Gauss::new(case.seed);
    let mut channels = std::collections::BTreeMap::new();
    for &ch in &case.columns {
        let v = run.channels.get(&ch).ok_or("channel missing")?;
        let before = match ch {
            Channel::VLineV => case.supply_v,
            _ => 0.0,
        };
        let avg = match (ch, case.averaging) {
            (Channel::IMotorA | Channel::VLineV, a) => a,
            (_, Averaging::Rms) => Averaging::Mean,
            (_, a) => a,
        };
        let clean = signal::resample_pw(
            &v.ends_s,
            &v.values,
            before,
            &t,
            case.switch_on_s,
            None,
            avg,
        );
        let sigma = match ch {
            Channel::IMotorA => case.noise_a,
            Channel::VLineV => 0.8,
            Channel::PKw => 0.4,
            _ => 0.01,
        };
        // RMS readings are never negative (a clamp meter shows its noise floor at 0 A)
        let floor = match ch {
            Channel::IMotorA | Channel::VLineV => 0.0,
            _ => f64::NEG_INFINITY,
        };
        let noisy: Vec<f64> = clean
            .iter()
            .map(|x| (((x + sigma * g.sample()) * 100.0).round() / 100.0).max(floor))
            .collect();
        channels.insert(ch, noisy);
    }
    Ok(Recording {
        path: format!("{}.csv", case.name).into(),
        t_s: t,
        channels,
        extra: vec![],
        warnings: vec![],
        meta: RecordingMeta {
            device: Some(format!(
                "synthetic {} Hz {} logger (same-model case `{}`)",
                case.rate_hz, case.averaging, case.name
            )),
            averaging: case.averaging,
            window_s: None,
            switch_on_s: None,
            mode: None,
            notes: Some(
                "generated by feeder::diagnose::generate with the diagnosis's own drive model \
                 (a regression case, not a proof); the hidden truth is in the code, not here"
                    .into(),
            ),
        },
    })
}
