//! One calibration run at a friction scale: the target, the run times, the friction path,
//! the settle check, and the setup a calibration works from.

use super::*;

/// Site horizontal shear force, CV014 after alteration (reference-data §4) \[kN\].
pub const TARGET_SHEAR_KN: f64 = 90.89;
/// Calibration tolerance (reference-data §4: ± 2 %).
pub const TARGET_TOLERANCE: f64 = 0.02;
/// Bounds of the scale factor on the base friction vector.
pub const SCALE_BOUNDS: (f64, f64) = (0.3, 3.0);

/// Simulated times of one calibration run: a fresh fill and settle AT THE CANDIDATE'S OWN
/// FRICTION (the packing and the arching in the hopper depend on it; switching μ after a
/// fill made at another friction measures that other fill), a 1 s belt ramp and 3 s of
/// steady running, the shear averaged over the last 2.5 s.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CalTimes {
    /// Fill and settle \[s\].
    pub fill_s: f64,
    /// Belt ramp \[s\].
    pub ramp_s: f64,
    /// Steady running \[s\].
    pub steady_s: f64,
    /// Averaging window at the end of the steady running \[s\].
    pub window_s: f64,
    /// Blocks of the window for the standard error of the mean.
    pub blocks: usize,
}

/// Default calibration times. The 8 s fill (the scenario runs use 10 s) is checked by every
/// run's settle diagnostics (belt load change over the last second, lid drift, kinetic
/// energy, outlet load / Vf): the lids reach their pressure by ≈ 3.5 s and the outlet
/// servo converges within ≈ 3 s after that.
pub const CAL_TIMES: CalTimes = CalTimes {
    fill_s: 8.0,
    ramp_s: 1.0,
    steady_s: 3.0,
    window_s: 2.5,
    blocks: 10,
};

/// Settle state at the end of a fill (means over the last second vs the second before).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Settle {
    /// Relative change of the mean belt load between the two last seconds.
    pub belt_load_change: f64,
    /// Largest lid segment movement over the last second \[m\].
    pub lid_drift_m: f64,
    /// Mean lid pressure / target over the last second.
    pub lid_ratio: f64,
    /// Kinetic energy per particle mass at the end, as a speed √(2 E/m) \[m/s\].
    pub rms_speed_m_s: f64,
    /// Overburden gain at the end of the fill.
    pub lid_gain: f64,
    /// Force through the outlet plane at the end of the fill / Vf target (1 when the outlet
    /// servo is on and converged).
    pub outlet_ratio: f64,
    /// Largest contact overlap δn/R at the end of the fill (soft coal, G = 1 MPa).
    pub max_overlap_ratio: f64,
}

/// One calibration run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CalRun {
    /// What the run was for ("search" or "sensitivity <μ>").
    pub purpose: &'static str,
    /// Scale on the base friction (search runs; NaN for sensitivity runs).
    pub scale: f64,
    /// Friction of the run.
    pub friction: Friction,
    /// Plateau shear force on the belt (mean over the window) \[kN\].
    pub shear_kn: f64,
    /// Standard error of that mean (block means) \[kN\].
    pub shear_se_kn: f64,
    /// Peak shear during the ramp \[kN\].
    pub peak_kn: f64,
    /// Vertical load on the belt \[kN\].
    pub belt_load_kn: f64,
    /// Vertical force through the outlet plane (belt load − weight below the outlet −
    /// weight downstream) \[kN\].
    pub outlet_load_kn: f64,
    /// The outlet servo's target load \[kN\] (NaN without the outlet servo).
    pub outlet_target_kn: f64,
    /// Fx on the skirts, hopper liners, gate \[kN\].
    pub fx_walls_kn: [f64; 3],
    /// Mass flow through the gate \[t/h\].
    pub gate_flow_tph: f64,
    /// Particle (solid) density ρp of the run \[kg/m³\].
    pub particle_density_kg_m3: f64,
    /// Bulk density of the stream past the gate, mean of `gate_density_kg_m3` over the
    /// window \[kg/m³\].
    pub stream_density_kg_m3: f64,
    /// Settle diagnostics of the fill.
    pub settle: Settle,
    /// Whether the fill came from the checkpoint.
    pub fill_cached: bool,
    /// Wall time (fill + belt) \[s\].
    pub wall_s: f64,
    /// Generator seed of the fill (`[dem] fill_seed`).
    pub generator_seed: u64,
    /// Whether ρp was chosen by `--match-stream-density` (then it is part of the fill's
    /// identity, [`fill_identity`]).
    pub stream_matched: bool,
}

impl CalRun {
    /// The force matched to the site value and its SE \[kN\] ([`Matched::force`]; NaN when
    /// the run lacks what `m` needs).
    pub fn matched(&self, m: Matched) -> (f64, f64) {
        let load = Some((self.outlet_load_kn, self.outlet_target_kn));
        m.force(self.shear_kn, self.shear_se_kn, Some(self.peak_kn), load)
            .unwrap_or((f64::NAN, f64::NAN))
    }

    /// The matched force alone \[kN\] ([`CalRun::matched`]).
    pub fn matched_kn(&self, m: Matched) -> f64 {
        self.matched(m).0
    }
}

/// Friction scaled along the search path: μ = s × base (all four coefficients together).
pub fn scaled(base: &Friction, s: f64) -> Friction {
    FrictionPath::from(*base).at(s)
}

/// The search path of the calibration: μ = s × base for every coefficient except the held
/// ones (`[dem] calibration_held`), which keep their base value at every s — e.g. the
/// coal–steel μs set from the lab's wall friction while the rest is fitted to the site shear.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FrictionPath {
    /// The scenario's own `[dem]` friction (not an earlier calibration's).
    pub base: Friction,
    /// Which coefficients are held at their base value, in the order of [`FRICTION_KEYS`].
    pub held: [bool; 4],
}

impl From<Friction> for FrictionPath {
    /// The plain path: every coefficient scaled.
    fn from(base: Friction) -> Self {
        Self {
            base,
            held: [false; 4],
        }
    }
}

pub(super) fn friction_values(f: &Friction) -> [f64; 4] {
    [
        f.mu_s_coal_coal,
        f.mu_s_coal_steel,
        f.mu_s_coal_rubber,
        f.mu_r,
    ]
}

impl FrictionPath {
    /// The path of `base` with the coefficients named in `held` (`[dem] calibration_held`)
    /// held; an unknown name, a repeated one, or all four held is an error naming the key.
    pub fn new(base: Friction, held: &[String]) -> Result<Self, FeederDemError> {
        let held = held_flags(held).map_err(|why| {
            FeederDemError::Invalid(format!("[dem] calibration_held = {held:?}: {why}"))
        })?;
        Ok(Self { base, held })
    }

    /// The friction at scale s.
    pub fn at(&self, s: f64) -> Friction {
        let b = friction_values(&self.base);
        let v: [f64; 4] = std::array::from_fn(|k| if self.held[k] { b[k] } else { b[k] * s });
        Friction {
            mu_s_coal_coal: v[0],
            mu_s_coal_steel: v[1],
            mu_s_coal_rubber: v[2],
            mu_r: v[3],
        }
    }

    /// The largest |μ − path(s)| of `fr` (NaN if any is NaN).
    pub fn offset(&self, fr: &Friction, s: f64) -> f64 {
        let p = friction_values(&self.at(s));
        friction_values(fr)
            .iter()
            .zip(p)
            .map(|(m, q)| (m - q).abs())
            .fold(
                0.0,
                |a: f64, d| if d.is_nan() { f64::NAN } else { a.max(d) },
            )
    }

    /// The scale of a friction on this path, read off its first scaled coefficient.
    pub fn scale_of(&self, fr: &Friction) -> f64 {
        let k = self.held.iter().position(|h| !h).unwrap_or(0);
        friction_values(fr)[k] / friction_values(&self.base)[k]
    }

    /// The names of the held coefficients.
    pub fn held_names(&self) -> Vec<&'static str> {
        FRICTION_KEYS
            .iter()
            .zip(self.held)
            .filter_map(|(k, h)| h.then_some(*k))
            .collect()
    }

    /// "μ = s × base (base μs cc …)" and the held values, for logs and the file's note.
    pub fn text(&self) -> String {
        let b = &self.base;
        let mut t = format!(
            "μ = s × base (base μs cc {:.3}, cs {:.3}, cr {:.3}, μr {:.3})",
            b.mu_s_coal_coal, b.mu_s_coal_steel, b.mu_s_coal_rubber, b.mu_r
        );
        if self.held.iter().any(|&h| h) {
            let v = friction_values(b);
            let held: Vec<String> = FRICTION_KEYS
                .iter()
                .zip(self.held)
                .zip(v)
                .filter(|((_, h), _)| *h)
                .map(|((k, _), x)| format!("{k} {x:.4}"))
                .collect();
            t.push_str(&format!(
                " except {} held at the base value (`[dem] calibration_held`)",
                held.join(", ")
            ));
        }
        t
    }
}

/// Mean and standard error of `x` from `blocks` consecutive block means.
pub fn block_mean_se(x: &[f64], blocks: usize) -> (f64, f64) {
    let n = x.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let b = blocks.clamp(2, n.max(2));
    let len = n / b;
    if len == 0 {
        return (mean, f64::NAN);
    }
    let means: Vec<f64> = (0..b)
        .map(|k| x[k * len..(k + 1) * len].iter().sum::<f64>() / len as f64)
        .collect();
    let mb = means.iter().sum::<f64>() / b as f64;
    let var = means.iter().map(|m| (m - mb).powi(2)).sum::<f64>() / (b - 1) as f64;
    (mean, (var / b as f64).sqrt())
}

pub(super) fn settle_of(m: &FeederDem, rows: &[Row], t_fill: f64) -> Settle {
    let win = |a: f64, b: f64| -> Vec<&Row> {
        rows.iter()
            .filter(|r| r.s.t_s > a && r.s.t_s <= b)
            .collect()
    };
    let last = win(t_fill - 1.0, t_fill + 1e-9);
    let prev = win(t_fill - 2.0, t_fill - 1.0);
    let mean = |v: &[&Row], f: &dyn Fn(&Row) -> f64| {
        v.iter().map(|r| f(r)).sum::<f64>() / v.len().max(1) as f64
    };
    let fz1 = mean(&last, &|r| r.s.fz_belt_n);
    let fz0 = mean(&prev, &|r| r.s.fz_belt_n);
    let zmin: Vec<f64> = last.iter().map(|r| r.s.lid_min_z_m).collect();
    let drift = zmin.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - zmin.iter().copied().fold(f64::INFINITY, f64::min);
    let e = m.world.energy();
    let mass = m.world.total_mass_kg().max(1e-9);
    Settle {
        belt_load_change: if fz0.abs() > 0.0 {
            (fz1 - fz0) / fz0
        } else {
            f64::NAN
        },
        lid_drift_m: if drift.is_finite() { drift } else { f64::NAN },
        lid_ratio: mean(&last, &|r| {
            r.s.lid_pressure_pa / r.s.lid_target_pa.max(1e-9)
        }),
        rms_speed_m_s: (2.0 * e.kinetic_translational_j / mass).sqrt(),
        lid_gain: m.lid_gain(),
        outlet_ratio: m
            .outlet_target_n()
            .map(|t| mean(&last, &|r| r.s.outlet_load_n) / t)
            .unwrap_or(f64::NAN),
        max_overlap_ratio: m.world.contact_stats().max_overlap_ratio,
    }
}

/// One calibration run: fill and settle at the friction `fr` (checkpoint cached in
/// `out_dir`, keyed by the settings including the friction), ramp, steady running.
pub fn calibration_run(
    settings: &DemSettings,
    law: Option<RobertsPressure>,
    fr: &Friction,
    times: &CalTimes,
    out_dir: &Path,
    purpose: &'static str,
    scale: f64,
) -> Result<CalRun, FeederDemError> {
    let t0 = Instant::now();
    let st = run_settings(settings, fr, times);
    let (mut m, cached, mut rows, _) = prepare(&st, law, out_dir, true, None)?;
    let key = crate::run::fill_key(&st, law.as_ref());
    let side = out_dir.join(format!("fill-{key:016x}.settle.json"));
    let settle = if cached {
        std::fs::read(&side)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or_default()
    } else {
        let s = settle_of(&m, &rows, st.fill_time_s);
        let _ =
            feeder_model::atomic::write(&side, serde_json::to_vec_pretty(&s).unwrap_or_default());
        s
    };
    let t_end = st.fill_time_s + st.ramp_time_s + st.steady_time_s;
    let mut files = vec![];
    run_belt(&mut m, t_end, &mut rows, None, None, &mut files)?;
    let csv = out_dir.join(format!("run-{key:016x}.csv"));
    crate::output::write_csv(&csv, &rows)?;
    let wa = t_end - times.window_s;
    let sel: Vec<&Row> = rows.iter().filter(|r| r.s.t_s > wa).collect();
    let shear: Vec<f64> = sel.iter().map(|r| r.s.shear_belt_n / 1e3).collect();
    let (mean, se) = block_mean_se(&shear, times.blocks);
    let avg =
        |f: &dyn Fn(&Row) -> f64| sel.iter().map(|r| f(r)).sum::<f64>() / sel.len().max(1) as f64;
    let peak = rows
        .iter()
        .filter(|r| r.s.t_s > st.fill_time_s && r.s.t_s <= st.fill_time_s + st.ramp_time_s + 0.5)
        .map(|r| r.s.shear_belt_n / 1e3)
        .fold(0.0, f64::max);
    Ok(CalRun {
        purpose,
        scale,
        friction: *fr,
        shear_kn: mean,
        shear_se_kn: se,
        peak_kn: peak,
        belt_load_kn: avg(&|r| r.s.fz_belt_n / 1e3),
        outlet_load_kn: avg(&|r| r.s.outlet_load_n / 1e3),
        outlet_target_kn: m
            .outlet_target_n()
            .filter(|_| st.overburden_at_outlet)
            .map_or(f64::NAN, |t| t / 1e3),
        fx_walls_kn: [
            avg(&|r| r.s.fx_skirts_n / 1e3),
            avg(&|r| r.s.fx_hopper_n / 1e3),
            avg(&|r| r.s.fx_gate_n / 1e3),
        ],
        gate_flow_tph: avg(&|r| r.gate_flow_tph),
        particle_density_kg_m3: st.coal_density_kg_m3(),
        stream_density_kg_m3: avg(&|r| r.gate_density_kg_m3),
        settle,
        fill_cached: cached,
        wall_s: t0.elapsed().as_secs_f64(),
        generator_seed: st.fill_seed,
        stream_matched: false,
    })
}

/// Result of `feeder calibrate`.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    /// Which simulated force was matched to the site value.
    pub target: &'static str,
    /// The search path: the base friction (the scenario's `[dem]` values) and the held
    /// coefficients.
    pub path: FrictionPath,
    /// Fitted scale on the base vector: s* of the pooled response line when it crosses the
    /// target inside [`SCALE_BOUNDS`] with a positive slope, else the run nearest the target.
    pub scale: f64,
    /// Standard error of s* (NaN without a response line).
    pub scale_se: f64,
    /// Fitted friction.
    pub friction: Friction,
    /// Matched force at the fitted friction \[kN\]: the line's F(s*) (the target), or the
    /// nearest run's.
    pub shear_kn: f64,
    /// Its standard error \[kN\] (the line's at s*, or the run's).
    pub shear_se_kn: f64,
    /// Whether the fitted force is within ± 2 % of 90.89 kN: the line's SE at s* (pooled)
    /// or the nearest run's |F − 90.89| (no line); with `--match-stream-density` also the
    /// stream density of the run nearest s* within ± 2 % of the site's
    /// ([`StreamMatch::within_tolerance`]).
    pub within_tolerance: bool,
    /// Why the search stopped.
    pub stop: String,
    /// Run times.
    pub times: CalTimes,
    /// The new runs of this invocation, in order.
    pub runs: Vec<CalRun>,
    /// Earlier runs pooled with them.
    pub prior: Vec<RunRecord>,
    /// dF/ds along the path at the fitted point (secant of the two nearest runs) \[kN per
    /// unit s\].
    pub slope_kn_per_scale: f64,
    /// Weighted straight line through the pooled runs near the target (None with < 2
    /// distinct s).
    pub response: Option<ResponseLine>,
    /// `--match-stream-density`: the fitted particle density ρp = ρ_site / φ̂(s*) \[kg/m³\]
    /// (None in the default mode, or without a run with a stream density).
    pub particle_density_kg_m3: Option<f64>,
    /// `--match-stream-density`: how the stream density was matched.
    pub stream_match: Option<StreamMatch>,
}

/// The stream-density match of a `--match-stream-density` calibration.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StreamMatch {
    /// The site's bulk density of the stream past the gate \[kg/m³\].
    pub target_kg_m3: f64,
    /// Packing fraction φ̂(s*) of the stream ([`phi_hat`]).
    pub packing_fraction: f64,
    /// Runs behind φ̂.
    pub runs: usize,
    /// (s, stream density \[kg/m³\]) of the pooled run nearest s* that recorded one.
    pub nearest_run: Option<(f64, f64)>,
    /// Whether that run's stream density is within ± 2 % of the target.
    pub within_tolerance: bool,
}

/// The model set-up of a calibration: settings, overburden law, base friction, run times
/// and their fingerprint.
#[derive(Debug, Clone)]
pub struct CalSetup {
    /// The scenario's DEM settings.
    pub settings: DemSettings,
    /// Overburden law.
    pub law: Option<RobertsPressure>,
    /// The search path: the base friction (the scenario's own `[dem]` values, not an earlier
    /// calibration's) and the coefficients `[dem] calibration_held` holds at it.
    pub path: FrictionPath,
    /// Run times.
    pub times: CalTimes,
    /// Fingerprint of the runs this set-up makes.
    pub fingerprint: Fingerprint,
    /// The calibration file: the one the scenario reads (`[dem] calibration_file`), else
    /// `dem_calibration.toml` next to it.
    pub file: PathBuf,
    /// The site's bulk density of the stream past the gate (`outlet.bulk_density_kg_m3`,
    /// seed 9.1/9.4: 860) \[kg/m³\].
    pub site_density_kg_m3: f64,
    /// `--match-stream-density`: each run's ρp is chosen so that the stream past the gate
    /// has the site's bulk density ([`stream_matched_density`]); the fingerprint is
    /// [`Fingerprint::with_stream_matching`].
    pub match_stream_density: bool,
}

impl CalSetup {
    /// The set-up of `scenario` with the default [`CAL_TIMES`] (the default mode: ρp the
    /// scenario's).
    pub fn new(scenario: &Scenario) -> Result<Self, FeederDemError> {
        Self::with_mode(scenario, false)
    }

    /// The set-up of `scenario`, with `match_stream_density` the mode of
    /// `--match-stream-density`.
    pub fn with_mode(
        scenario: &Scenario,
        match_stream_density: bool,
    ) -> Result<Self, FeederDemError> {
        let mut settings = DemSettings::from_scenario(scenario)?;
        let mut plain = scenario.clone();
        if let Some(d) = plain.dem.as_mut() {
            d.calibration_file = Some(String::new());
        }
        let own = DemSettings::from_scenario(&plain)?;
        let held = scenario
            .dem
            .as_ref()
            .and_then(|d| d.calibration_held.clone())
            .unwrap_or_default();
        let path = FrictionPath::new(own.friction, &held)?;
        // ρp is the scenario's own, not one an earlier calibration wrote into the calibration
        // file (the runs of the default mode keep their fingerprint)
        settings.particle_density_kg_m3 = own.particle_density_kg_m3;
        let law = overburden_law(scenario, &settings)?.map(|l| l.0);
        let times = CAL_TIMES;
        let mut fingerprint = fingerprint(
            &run_settings(&settings, &Friction::default(), &times),
            law.as_ref(),
            &times,
            &path,
        );
        if match_stream_density {
            fingerprint = fingerprint.with_stream_matching();
        }
        Ok(Self {
            settings,
            law,
            path,
            times,
            fingerprint,
            // the file the scenario reads its friction from (`[dem] calibration_file`); a
            // scenario that names none ("") still calibrates into the default name beside it
            file: crate::calibration_path(scenario)
                .unwrap_or_else(|| crate::scenario_relative(scenario, crate::CALIBRATION_FILE)),
            site_density_kg_m3: scenario.outlet.bulk_density_kg_m3,
            match_stream_density,
        })
    }
}

/// The settings of one calibration run: `settings` at the friction `fr` with the
/// calibration times.
pub fn run_settings(settings: &DemSettings, fr: &Friction, times: &CalTimes) -> DemSettings {
    let mut st = settings.clone();
    st.friction = *fr;
    st.fill_time_s = times.fill_s;
    st.ramp_time_s = times.ramp_s;
    st.steady_time_s = times.steady_s;
    st
}
