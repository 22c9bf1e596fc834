//! The start-up run of `feeder dem SCENARIO`: fill and settle (cached by a checkpoint keyed
//! by a hash of the settings), belt ramp 0 → v over `ramp_time_s`, steady running; samples,
//! CSV, PNG, VTK snapshots, progress bar.

use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use super::output::{self, Row};
use super::section::{GateSection, Zone};
use super::{
    DemSettings, FeederDem, FeederDemError, RobertsPressure, fnv1a, io_err, overburden_law,
};
use feeder_model::scenario::Scenario;

/// Options of a start-up run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder (CSV, PNG, VTK, geometry, fill checkpoint).
    pub out_dir: PathBuf,
    /// Reuse the fill checkpoint when the settings are unchanged.
    pub use_cache: bool,
    /// Show a progress bar.
    pub progress: bool,
    /// Write VTK particle snapshots.
    pub write_vtk: bool,
    /// Override the steady running time \[s\].
    pub steady_time_s: Option<f64>,
}

/// What a start-up run measured.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Fidelity preset.
    pub fidelity: String,
    /// Spheres inserted (the fill and any resupply).
    pub particles: usize,
    /// Mass inserted (the fill and any resupply) \[t\].
    pub inserted_t: f64,
    /// Of it, resupplied from above during the belt run (`[dem] resupply`) \[t\].
    pub resupplied_t: f64,
    /// Of it, topped up in the fill (`[dem] fill_top_up`) \[t\].
    pub topped_up_t: f64,
    /// DEM time step \[s\].
    pub time_step_s: f64,
    /// Δt / T_R of the smallest particle.
    pub time_step_fraction: f64,
    /// Whether the fill came from the checkpoint.
    pub fill_from_cache: bool,
    /// Wall time of the fill \[s\] (0 from cache).
    pub wall_fill_s: f64,
    /// Wall time of ramp + steady \[s\].
    pub wall_run_s: f64,
    /// Overburden pressure at the outlet (Roberts pvod, this geometry's outlet width) \[kPa\].
    pub pvod_kpa: Option<f64>,
    /// Mean lid pressure at the end of the fill \[kPa\].
    pub lid_pressure_kpa: f64,
    /// Shear force at rest at the end of the fill \[kN\].
    pub shear_at_rest_kn: f64,
    /// Peak shear force during the ramp (breakaway) \[kN\].
    pub shear_peak_kn: f64,
    /// Mean shear force over the steady window \[kN\].
    pub shear_steady_kn: f64,
    /// Mean x-force on liners + skirts + gate over the steady window \[kN\].
    pub liners_steady_kn: f64,
    /// Mean vertical load on the belt over the steady window \[kN\].
    pub belt_load_steady_kn: f64,
    /// The shear zone beside Roberts / AS 3774 Method 2 (`None` without an overburden).
    pub shear_zone: Option<ShearZone>,
    /// Mean mass flow through the gate over the steady window \[t/h\].
    pub capacity_tph: f64,
    /// The gate flow over the steady window in 1-s blocks: error and trend.
    pub capacity_blocks: FlowBlocks,
    /// Mean mass flow into the discharge region over the steady window \[t/h\].
    pub capacity_discharge_tph: f64,
    /// The stream past the gate over the steady window (means of h, v̄, ρ̄; flow as
    /// `capacity_tph`): Q ≈ ρ̄·Bs·h·v̄.
    pub gate_stream_steady: GateStream,
    /// The flow through the opening in front of the gate split into height zones, each
    /// beside plug flow through its open area (see [`GateSection::zones`]).
    pub gate_zones: Vec<Zone>,
    /// The stream past the gate split into belt layer, skirt layers, corners under the side
    /// walls and core, each beside plug flow through its part of the skirt channel (see
    /// [`GateSection::stream_zones`]).
    pub stream_zones: Vec<Zone>,
    /// Steady window \[s\].
    pub steady_window_s: (f64, f64),
    /// Mass balance at the end: in the system, discharged, lost \[kg\].
    pub mass_balance_kg: (f64, f64, f64),
    /// Stated coal particle density \[kg/m³\] (`[dem] particle_density_kg_m3`; `None`: the
    /// data sheet's [`super::COAL_PARTICLE_DENSITY_KG_M3`]).
    pub particle_density_kg_m3: Option<f64>,
    /// Coal particle density used \[kg/m³\].
    pub coal_density_kg_m3: f64,
    /// Friction used.
    pub friction: super::Friction,
    /// Where it came from.
    pub friction_source: String,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Warnings (time step, depleted slice).
    pub warnings: Vec<String>,
}

/// The DEM's shear zone beside Roberts / AS 3774 Method 2 (seed 8.4.2): Method 2 gives the
/// shear as Ff = μE·Vf, the vertical load through the outlet times an equivalent friction of
/// the coal's lab angles. The DEM imposes the load (the outlet servo's target, from the same
/// pressure law) and finds the shear, so their ratio is the DEM's equivalent friction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ShearZone {
    /// Mean load through the outlet plane over the steady window \[kN\]
    /// (`outlet_load_kn` of the CSV: belt load − weight below the outlet − weight past the gate).
    pub outlet_load_steady_kn: f64,
    /// The outlet servo's target pv(b)·b·Lh × `overburden_factor` \[kN\] (`None` with
    /// `overburden_at = "lid"`).
    pub outlet_target_kn: Option<f64>,
    /// Width b of the servo's load (`[dem] overburden_width_m`, else the outlet width wo of
    /// the DEM geometry) \[m\].
    pub load_width_m: f64,
    /// `overburden_factor`.
    pub overburden_factor: f64,
    /// Method 2's Vf = pvod·BF·Lh of the scenario's hopper (the seed's front width BF) \[kN\].
    pub method2_vf_kn: f64,
    /// Method 2's front width BF \[m\].
    pub method2_front_width_m: f64,
    /// Method 2's equivalent friction μE on the shear plane (from δ, ψ, θ).
    pub method2_mu_e: f64,
    /// The DEM's equivalent friction: steady shear ÷ steady outlet load.
    pub dem_mu_e: f64,
}

impl ShearZone {
    /// The outlet load at which this DEM's equivalent friction gives the shear `shear_kn`
    /// (e.g. the site's 90.89 kN) \[kN\].
    pub fn load_for_shear_kn(&self, shear_kn: f64) -> f64 {
        shear_kn / self.dem_mu_e
    }

    /// The steady shear at the servo's target load, μE × target \[kN\]: the shear had the
    /// servo held its target exactly (`feeder calibrate --match target-load` matches this).
    /// `None` without the outlet servo.
    pub fn shear_at_target_kn(&self) -> Option<f64> {
        self.outlet_target_kn.map(|t| self.dem_mu_e * t)
    }
}

/// Revision of the fill procedure (insertion, settling, overburden servo): bump it when a code
/// change alters the filled state for the same settings, so cached fills are not reused.
/// 2: gain update every 0.03 s of simulated time (was 100 steps), −25 % per update (was
/// −15 %), gain bound 40 (was 6).
pub const FILL_REVISION: u32 = 2;

/// Settings added after fills were first cached, as the `Debug` text of their default (off)
/// value: [`fill_key`] drops them, so the fills cached before each option existed keep their
/// keys (the data-sheet particle density is `None`). A new option of the fill appends its own.
const KEY_STABLE_DEFAULTS: [&str; 5] = [
    ", resupply: false",
    ", particle_density_kg_m3: None",
    ", cohesion_energy_density_j_m3: 0.0",
    ", fill_top_up: false",
    ", overburden_width_m: None",
];

/// Cache key of the fill: the settings that change the filled state, the crate version and
/// [`FILL_REVISION`].
pub fn fill_key(settings: &DemSettings, law: Option<&RobertsPressure>) -> u64 {
    let mut s = settings.clone();
    s.steady_time_s = 0.0;
    s.ramp_time_s = 0.0;
    s.vtk_interval_s = 0.0;
    s.sample_interval_s = 0.0;
    s.threads = 0;
    s.friction_source = String::new();
    // resupply acts only once the belt runs: not part of the fill's identity (and the text
    // without it keeps the keys of the fills cached before the option existed)
    s.resupply = false;
    let text = format!(
        "{}|r{FILL_REVISION}|{:?}|{:?}",
        env!("CARGO_PKG_VERSION"),
        s,
        law
    );
    let text = KEY_STABLE_DEFAULTS
        .iter()
        .fold(text, |t, default| t.replace(default, ""));
    // `fine_clumps: bool` became `fine_shape`: the shapes it could name write its old text,
    // so the fills cached before the rename keep their keys
    let text = match settings.fine_shape.legacy_fine_clumps() {
        Some(b) => text.replace(
            &format!(", fine_shape: {:?}", settings.fine_shape),
            &format!(", fine_clumps: {b}"),
        ),
        None => text,
    };
    fnv1a(text.as_bytes())
}

/// [`fill_key`] as 16 hexadecimal digits: the form the fill cache's file names and the DEM
/// FMU's `resources/fill.toml` carry.
pub fn fill_key_hex(settings: &DemSettings, law: Option<&RobertsPressure>) -> String {
    format!("{:016x}", fill_key(settings, law))
}

pub use super::section::GATE_SLAB_M;

/// The stream just past the gate, split so that Q = ρ̄·Bs·h·v̄ exactly: where a capacity
/// differs from the site, this says whether the bed is too low, too loose or too slow.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct GateStream {
    /// Mass flow Σ m·vx / L over the slab \[kg/s\].
    pub flow_kg_s: f64,
    /// Bed height (90th percentile of the particle tops in the slab) \[m\].
    pub bed_height_m: f64,
    /// Mass-weighted mean speed along the belt Σ m·vx / Σ m \[m/s\].
    pub mean_speed_m_s: f64,
    /// Bulk density of the stream: slab mass / (L · Bs · h) \[kg/m³\] (Bs the skirt width).
    pub bulk_density_kg_m3: f64,
}

/// Σ m·vx and Σ m over the slab past the gate \[kg·m/s, kg\].
fn gate_slab_sums(m: &FeederDem) -> (f64, f64) {
    let xa = m.geometry.x_front_m + 0.3;
    let w = &m.world;
    let mass = super::model::sphere_mass_shares(w);
    let (mut q, mut mt) = (0.0, 0.0);
    for ((p, v), mi) in w.positions().iter().zip(w.velocities()).zip(&mass) {
        if p.x > xa && p.x < xa + GATE_SLAB_M {
            q += mi * v.x;
            mt += mi;
        }
    }
    (q, mt)
}

/// The stream through the slab past the gate (see [`GateStream`]); `bed_height_m` is the
/// sample's [`FeederDem::bed_height_m`] (taken once per sample, not sorted again here).
pub fn gate_stream(m: &FeederDem, bed_height_m: f64) -> GateStream {
    let (q, mt) = gate_slab_sums(m);
    let h = bed_height_m;
    let bs = 2.0 * m.geometry.skirt_half_width_m;
    GateStream {
        flow_kg_s: q / GATE_SLAB_M,
        bed_height_m: h,
        mean_speed_m_s: if mt > 0.0 { q / mt } else { 0.0 },
        bulk_density_kg_m3: if h > 0.0 {
            mt / (GATE_SLAB_M * bs * h)
        } else {
            0.0
        },
    }
}

/// Mass flow through the plane just past the gate: Σ m·vx over the slab
/// x ∈ [x_gate + 0.3, x_gate + 0.8] divided by its length \[kg/s\].
pub fn gate_flow_kg_s(m: &FeederDem) -> f64 {
    gate_slab_sums(m).0 / GATE_SLAB_M
}

/// Builds and fills the model, or loads the fill from the checkpoint in `out_dir`.
/// Returns the model, whether it came from the cache, the fill rows and the fill wall time.
pub fn prepare(
    settings: &DemSettings,
    law: Option<RobertsPressure>,
    out_dir: &Path,
    use_cache: bool,
    bar: Option<&ProgressBar>,
) -> Result<(FeederDem, bool, Vec<Row>, f64), FeederDemError> {
    std::fs::create_dir_all(out_dir).map_err(|e| io_err(out_dir, e))?;
    let key = fill_key(settings, law.as_ref());
    let ckpt = out_dir.join(format!("fill-{key:016x}.ckpt"));
    if use_cache && ckpt.exists() {
        let bytes = std::fs::read(&ckpt).map_err(|e| io_err(&ckpt, e))?;
        if let Ok(m) = FeederDem::load(&bytes, settings, law) {
            return Ok((m, true, vec![], 0.0));
        }
    }
    let t0 = Instant::now();
    let mut m = FeederDem::new(settings, law)?;
    m.set_belt_speed(0.0)?;
    let mut rows = vec![];
    let dt_out = settings.sample_interval_s;
    while m.time_s() < settings.fill_time_s - 0.5 * m.time_step_s() {
        m.advance(dt_out.min(settings.fill_time_s - m.time_s()))?;
        let s = m.take_sample()?;
        let g = gate_stream(&m, s.bed_height_m);
        rows.push(Row {
            s,
            stage: "fill",
            gate_flow_tph: g.flow_kg_s * 3.6,
            discharge_flow_tph: 0.0,
            gate_speed_m_s: g.mean_speed_m_s,
            gate_density_kg_m3: g.bulk_density_kg_m3,
        });
        if let Some(b) = bar {
            b.set_position((s.t_s * 1000.0) as u64);
            b.set_message(format!(
                "fill/settle · {} particles · shear {:.1} kN · lid {:.1}/{:.1} kPa",
                s.particles,
                s.shear_belt_n / 1e3,
                s.lid_pressure_pa / 1e3,
                s.lid_target_pa / 1e3
            ));
        }
    }
    let bytes = m.save()?;
    feeder_model::atomic::write(&ckpt, bytes).map_err(|e| io_err(&ckpt, e))?;
    Ok((m, false, rows, t0.elapsed().as_secs_f64()))
}

/// The warning for a run whose outlet servo (`overburden_at = "outlet"`) sat at its gain
/// bound in the steady window with the outlet carrying less than 90 % of Vf: the overburden
/// was not applied (the slice carries the lid's pressure onto the hopper walls, e.g. when the
/// fill left it too low).
fn overburden_warning(m: &FeederDem, rows: &[Row], win: (f64, f64)) -> Option<String> {
    let vf = m
        .outlet_target_n()
        .filter(|_| m.settings.overburden_at_outlet)?;
    let sel: Vec<&Row> = rows
        .iter()
        .filter(|r| r.s.t_s >= win.0 && r.s.t_s <= win.1)
        .collect();
    if sel.is_empty() {
        return None;
    }
    let load = sel.iter().map(|r| r.s.outlet_load_n).sum::<f64>() / sel.len() as f64;
    let gain = sel.iter().map(|r| r.s.lid_gain).fold(0.0, f64::max);
    super::model::outlet_servo_warning(gain, load / vf, Some(vf))
        .map(|w| format!("in the steady window {w}"))
}

/// Belt speed of the start-up ramp at simulated time t (linear 0 → v over the ramp).
pub fn ramp_speed(settings: &DemSettings, t_s: f64) -> f64 {
    let t = t_s - settings.fill_time_s;
    if t <= 0.0 {
        0.0
    } else if t >= settings.ramp_time_s {
        settings.belt_speed_m_s
    } else {
        settings.belt_speed_m_s * t / settings.ramp_time_s
    }
}

/// Runs the belt from the current state to `t_end_s` with the ramp, sampling every
/// `sample_interval_s`; fills the discharge flow with a 1 s window. Writes VTK snapshots if
/// `vtk_dir` is given.
pub fn run_belt(
    m: &mut FeederDem,
    t_end_s: f64,
    rows: &mut Vec<Row>,
    vtk_dir: Option<&Path>,
    bar: Option<&ProgressBar>,
    files: &mut Vec<PathBuf>,
) -> Result<(), FeederDemError> {
    run_belt_observed(m, t_end_s, rows, vtk_dir, bar, files, &mut |_| {})
}

/// [`run_belt`] that also hands the model to `observe` after every sample (e.g. to average
/// the [`GateSection`] maps over the steady window).
pub fn run_belt_observed(
    m: &mut FeederDem,
    t_end_s: f64,
    rows: &mut Vec<Row>,
    vtk_dir: Option<&Path>,
    bar: Option<&ProgressBar>,
    files: &mut Vec<PathBuf>,
    observe: &mut dyn FnMut(&FeederDem),
) -> Result<(), FeederDemError> {
    let st = m.settings.clone();
    let dt_out = st.sample_interval_s;
    let mut next_vtk = m.time_s();
    let mut hist: Vec<(f64, f64)> = rows.iter().map(|r| (r.s.t_s, r.s.discharged_kg)).collect();
    while m.time_s() < t_end_s - 0.5 * m.time_step_s() {
        let v = ramp_speed(&st, m.time_s() + 0.5 * dt_out);
        m.set_belt_speed(v)?;
        m.advance(dt_out.min(t_end_s - m.time_s()))?;
        let s = m.take_sample()?;
        hist.push((s.t_s, s.discharged_kg));
        let t_win = s.t_s - 1.0;
        let old = hist
            .iter()
            .rev()
            .find(|(t, _)| *t <= t_win)
            .copied()
            .unwrap_or(hist[0]);
        let dq = if s.t_s - old.0 > 0.05 {
            (s.discharged_kg - old.1) / (s.t_s - old.0) * 3.6
        } else {
            0.0
        };
        let stage = if s.t_s <= st.fill_time_s {
            "fill"
        } else if s.t_s <= st.fill_time_s + st.ramp_time_s {
            "ramp"
        } else {
            "steady"
        };
        let g = gate_stream(m, s.bed_height_m);
        observe(m);
        rows.push(Row {
            s,
            stage,
            gate_flow_tph: g.flow_kg_s * 3.6,
            discharge_flow_tph: dq,
            gate_speed_m_s: g.mean_speed_m_s,
            gate_density_kg_m3: g.bulk_density_kg_m3,
        });
        if let Some(dir) = vtk_dir
            && st.vtk_interval_s > 0.0
            && s.t_s >= next_vtk - 1e-9
        {
            let p = dir.join(format!(
                "particles_{:06}.vtk",
                (s.t_s * 1000.0).round() as u64
            ));
            feeder_model::atomic::write(&p, output::particles_vtk(&m.world))
                .map_err(|e| io_err(&p, e))?;
            files.push(p);
            next_vtk += st.vtk_interval_s;
        }
        if let Some(b) = bar {
            b.set_position((s.t_s * 1000.0) as u64);
            b.set_message(format!(
                "{stage} · v {:.3} m/s · {} particles · shear {:.1} kN · gate flow {:.0} t/h",
                s.belt_speed_m_s,
                s.particles,
                s.shear_belt_n / 1e3,
                g.flow_kg_s * 3.6
            ));
        }
    }
    Ok(())
}

/// The steady window after a ramp ending at `t_ramp_end` followed by `steady_s` of steady
/// running \[s\]: it starts `settle` after the ramp and ends with the run, settle = 1 s for
/// runs of up to 5 s steady (half the steady time below 2 s), rising with the steady time to 4 s
/// from 8 s on: min(4, max(min(1, steady/2), steady − 4)). After the ramp the stream past the
/// gate densifies for about 4 s (CV013, 15–28 s of steady running at the fine-layer default:
/// 826 kg/m³ over 14–15 s, 832–842 over 15–18 s, 849–867 from 18 s on; gate flow over 15–18 s
/// 2246 t/h against 2269 t/h over 18–28 s), so a run with the time for it measures after that transient.
pub fn steady_window(t_ramp_end: f64, steady_s: f64) -> (f64, f64) {
    let settle = (1.0_f64.min(0.5 * steady_s)).max(steady_s - 4.0).min(4.0);
    (t_ramp_end + settle, t_ramp_end + steady_s)
}

/// The gate flow over \[a, b\] in 1-s blocks: the mean of the block means ± its standard
/// error, and the least-squares trend of the block means ± its standard error \[t/h, t/h per s\]
/// (NaN where there are too few blocks: 2 for the error, 3 for the trend's). The trend says
/// whether the window is steady ([`FlowBlocks::steady`]).
pub fn flow_blocks(rows: &[Row], a: f64, b: f64) -> FlowBlocks {
    let n = ((b - a) + 1e-9).floor().max(0.0) as usize;
    let blocks: Vec<(f64, f64)> = (0..n)
        .filter_map(|k| {
            let (lo, hi) = (a + k as f64, a + k as f64 + 1.0);
            let q: Vec<f64> = rows
                .iter()
                .filter(|r| r.s.t_s > lo && r.s.t_s <= hi + 1e-9)
                .map(|r| r.gate_flow_tph)
                .collect();
            (!q.is_empty()).then(|| (lo + 0.5, q.iter().sum::<f64>() / q.len() as f64))
        })
        .collect();
    block_statistics(&blocks)
}

/// Mean ± SE and least-squares trend ± SE of block means `(t, q)` (see [`flow_blocks`]).
pub fn block_statistics(blocks: &[(f64, f64)]) -> FlowBlocks {
    let m = blocks.len() as f64;
    let mean = blocks.iter().map(|x| x.1).sum::<f64>() / m;
    let var = blocks.iter().map(|x| (x.1 - mean).powi(2)).sum::<f64>() / (m - 1.0);
    let tm = blocks.iter().map(|x| x.0).sum::<f64>() / m;
    let sxx = blocks.iter().map(|x| (x.0 - tm).powi(2)).sum::<f64>();
    let slope = blocks
        .iter()
        .map(|x| (x.0 - tm) * (x.1 - mean))
        .sum::<f64>()
        / sxx;
    let rss = blocks
        .iter()
        .map(|x| (x.1 - mean - slope * (x.0 - tm)).powi(2))
        .sum::<f64>();
    let slope_se = if blocks.len() >= 3 {
        (rss / (m - 2.0) / sxx).sqrt()
    } else {
        f64::NAN
    };
    FlowBlocks {
        blocks: blocks.len(),
        mean_tph: mean,
        se_tph: if blocks.len() >= 2 {
            (var / m).sqrt()
        } else {
            f64::NAN
        },
        trend_tph_per_s: if blocks.len() >= 2 { slope } else { f64::NAN },
        trend_se_tph_per_s: slope_se,
    }
}

/// The gate flow over the steady window in 1-s blocks (see [`flow_blocks`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlowBlocks {
    /// Number of 1-s blocks.
    pub blocks: usize,
    /// Mean of the block means \[t/h\].
    pub mean_tph: f64,
    /// Its standard error \[t/h\].
    pub se_tph: f64,
    /// Least-squares trend of the block means \[t/h per s\].
    pub trend_tph_per_s: f64,
    /// Its standard error \[t/h per s\].
    pub trend_se_tph_per_s: f64,
}

impl FlowBlocks {
    /// Whether the window is steady: the two-sided t test of the least-squares trend against
    /// zero at the 5 % significance level, |trend| ≤ t(0.975, blocks − 2) × its SE (true with
    /// too few blocks to tell).
    ///
    /// Why this rule: for a steady flow whose 1-s block means scatter independently and
    /// normally about a constant, trend / SE follows Student's t with blocks − 2 degrees of
    /// freedom, so the quantile holds the false alarm rate ("NOT steady" for a steady flow)
    /// at 5 % for any number of blocks. A fixed multiple of the SE does not: 2 SE flags 18 %
    /// of steady windows of 4 blocks and 30 % of 3. The level is the conventional 5 %, the
    /// same for every scenario and window; it is not set from any run's trend. What the rule
    /// cannot do with few blocks: with 4 blocks only a trend beyond 4.3 SE is flagged, so
    /// "steady" means no trend detectable at 5 %, not a shown absence of one; more steady
    /// time gives more blocks and a sharper test. Block means that are positively correlated
    /// (a flow that wanders slower than 1 s) raise the false alarm rate above 5 %.
    pub fn steady(&self) -> bool {
        let (t, se) = (self.trend_tph_per_s, self.trend_se_tph_per_s);
        t.is_nan() || se.is_nan() || t.abs() <= student_t975(self.blocks.saturating_sub(2)) * se
    }
}

/// The two-sided 95 % quantile t(0.975, ν) of Student's t distribution (ν 0: infinite).
pub fn student_t975(dof: usize) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    match StudentsT::new(0.0, 1.0, dof as f64) {
        Ok(t) if dof > 0 => t.inverse_cdf(0.975),
        _ => f64::INFINITY,
    }
}

/// Means of (shear, liners, belt load, gate flow, discharge flow, bed height past the gate,
/// stream speed past the gate, stream bulk density past the gate, load through the outlet)
/// over rows with t in \[a, b\].
pub fn window_means(rows: &[Row], a: f64, b: f64) -> [f64; 9] {
    let sel: Vec<&Row> = rows
        .iter()
        .filter(|r| r.s.t_s >= a && r.s.t_s <= b)
        .collect();
    let n = sel.len().max(1) as f64;
    let mut out = [0.0; 9];
    for r in sel {
        out[0] += r.s.shear_belt_n / 1e3;
        out[1] += (r.s.fx_hopper_n + r.s.fx_skirts_n + r.s.fx_gate_n) / 1e3;
        out[2] += r.s.fz_belt_n / 1e3;
        out[3] += r.gate_flow_tph;
        out[4] += r.discharge_flow_tph;
        out[5] += r.s.bed_height_m;
        out[6] += r.gate_speed_m_s;
        out[7] += r.gate_density_kg_m3;
        out[8] += r.s.outlet_load_n / 1e3;
    }
    out.map(|x| x / n)
}

/// A progress bar over simulated time (ms) with stage, particles and ETA.
pub fn progress_bar(total_s: f64, show: bool) -> Option<ProgressBar> {
    if !show {
        return None;
    }
    let b = ProgressBar::new((total_s * 1000.0) as u64);
    b.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] sim {pos:>6}/{len} ms  ETA {eta}  {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    Some(b)
}

/// `feeder dem SCENARIO`: the whole start-up with outputs.
pub fn run_startup(scenario: &Scenario, opts: &RunOptions) -> Result<RunSummary, FeederDemError> {
    Ok(run_startup_rows(scenario, opts)?.0)
}

/// Same as [`run_startup`], also returning the samples.
pub fn run_startup_rows(
    scenario: &Scenario,
    opts: &RunOptions,
) -> Result<(RunSummary, Vec<Row>), FeederDemError> {
    let mut settings = DemSettings::from_scenario(scenario)?;
    if let Some(t) = opts.steady_time_s {
        settings.steady_time_s = t;
    }
    let law = overburden_law(scenario, &settings)?;
    let out = &opts.out_dir;
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let mut files = output::write_geometry(
        &super::geometry::generate(&settings)?,
        &out.join("geometry"),
    )?;
    let t_end = settings.fill_time_s + settings.ramp_time_s + settings.steady_time_s;
    let bar = progress_bar(t_end, opts.progress);
    let (mut m, cached, mut rows, wall_fill) = prepare(
        &settings,
        law.as_ref().map(|l| l.0),
        out,
        opts.use_cache,
        bar.as_ref(),
    )?;
    // the bed at rest as the belt starts, read the same way after a fresh fill and from its
    // checkpoint: the fill's last sample emptied the accumulator, so this is the state itself
    let rest = m.take_sample()?;
    let vtk_dir = out.join("vtk");
    if opts.write_vtk {
        std::fs::create_dir_all(&vtk_dir).map_err(|e| io_err(&vtk_dir, e))?;
    }
    let t_ramp_end = settings.fill_time_s + settings.ramp_time_s;
    let win = steady_window(t_ramp_end, settings.steady_time_s);
    let mut section = GateSection::new(&m.geometry);
    let t0 = Instant::now();
    run_belt_observed(
        &mut m,
        t_end,
        &mut rows,
        opts.write_vtk.then_some(vtk_dir.as_path()),
        bar.as_ref(),
        &mut files,
        &mut |m| {
            if m.time_s() >= win.0 - 1e-9 && m.time_s() <= win.1 + 1e-9 {
                section.add_sample(m);
            }
        },
    )?;
    let wall_run = t0.elapsed().as_secs_f64();
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let means = window_means(&rows, win.0, win.1);
    let peak = rows
        .iter()
        .filter(|r| r.s.t_s > settings.fill_time_s && r.s.t_s <= t_ramp_end)
        .map(|r| r.s.shear_belt_n / 1e3)
        .fold(0.0, f64::max);
    let mut warnings = vec![];
    for w in m.world.check_time_step() {
        warnings.push(format!("time step: {w:?}"));
    }
    let zmin = m
        .lid_heights_m()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    // depleted: a lid went down into the fine layer, or through half the slice where the fine
    // layer fills it (a lid starts inside a fine layer that reaches the slice top)
    let h_out = m.geometry.h0_m.max(m.geometry.h1_m);
    let z_warn = h_out + settings.fine_layer_m.min(0.5 * settings.slice_height_m);
    if zmin.is_finite() && zmin < z_warn {
        warnings.push(format!(
            "a lid segment reached z = {zmin:.2} m (below {z_warn:.2} m: into the fine layer or \
             through half the slice): the slice is depleted; raise dem.slice_height_m or shorten \
             dem.steady_time_s"
        ));
    }
    if let Some(w) = overburden_warning(&m, &rows, win) {
        warnings.push(w);
    }
    let csv = out.join("feeder_dem.csv");
    output::write_csv(&csv, &rows)?;
    files.push(csv);
    let png = out.join("shear_force.png");
    output::plot(
        &png,
        &rows,
        &format!(
            "{}: DEM start-up (fill {:.0} s, ramp 0 → {} m/s over {:.0} s)",
            scenario.meta.name, settings.fill_time_s, settings.belt_speed_m_s, settings.ramp_time_s
        ),
        scenario.seed.site_shear_kn,
        scenario.outlet.measured_capacity_kg_s.map(|q| q * 3.6),
    )?;
    files.push(png);
    let rho_site = scenario.outlet.bulk_density_kg_m3;
    let gate_zones = section.zones(rho_site, settings.belt_speed_m_s);
    let stream_zones = if section.past.samples() > 0 {
        section.stream_zones(rho_site, settings.belt_speed_m_s)
    } else {
        vec![]
    };
    if section.opening.samples() > 0 {
        let p = out.join("gate_section.csv");
        section.write_csv(&p)?;
        files.push(p);
        let p = out.join("gate_section.png");
        section.plot(
            &p,
            &format!(
                "{}: where the stream through the gate comes from (mean over {:.1}–{:.1} s, {} samples)",
                scenario.meta.name,
                win.0,
                win.1,
                section.opening.samples()
            ),
            rho_site,
            settings.belt_speed_m_s,
        )?;
        files.push(p);
    }
    let front_width_m = match &law {
        Some(_) => super::full_hopper::scenario_hopper(scenario)?.front_width_m,
        None => 0.0,
    };
    let shear_zone = law.as_ref().map(|(_, m2)| {
        let load = means[8];
        ShearZone {
            outlet_load_steady_kn: load,
            outlet_target_kn: m
                .outlet_target_n()
                .filter(|_| settings.overburden_at_outlet)
                .map(|v| v / 1e3),
            load_width_m: settings.load_width_m(),
            overburden_factor: settings.overburden_factor,
            method2_vf_kn: m2.vertical_load_n / 1e3,
            method2_front_width_m: front_width_m,
            method2_mu_e: m2.mu_e,
            dem_mu_e: means[0] / load.max(1e-9),
        }
    });
    let r_min = settings.fine_radius_m * (1.0 - settings.radius_spread);
    let mut coal = dem::Material::coal_optimised();
    coal.shear_modulus_pa = settings.coal_shear_modulus_pa;
    coal.density_kg_m3 = settings.coal_density_kg_m3();
    let tr = coal.rayleigh_time_s(r_min);
    let summary = RunSummary {
        scenario: scenario.meta.name.clone(),
        fidelity: settings.fidelity.clone(),
        particles: m.inserted_count,
        inserted_t: m.inserted_kg / 1e3,
        resupplied_t: m.resupplied_kg / 1e3,
        topped_up_t: m.topped_up_kg / 1e3,
        time_step_s: m.time_step_s(),
        time_step_fraction: m.time_step_s() / tr,
        fill_from_cache: cached,
        wall_fill_s: wall_fill,
        wall_run_s: wall_run,
        pvod_kpa: law
            .as_ref()
            .map(|l| l.0.pressure_pa(settings.outlet_width_m) / 1e3),
        lid_pressure_kpa: rest.lid_pressure_pa / 1e3,
        shear_at_rest_kn: rest.shear_belt_n / 1e3,
        shear_peak_kn: peak,
        shear_steady_kn: means[0],
        liners_steady_kn: means[1],
        belt_load_steady_kn: means[2],
        shear_zone,
        capacity_tph: means[3],
        capacity_blocks: flow_blocks(&rows, win.0, win.1),
        capacity_discharge_tph: means[4],
        gate_stream_steady: GateStream {
            flow_kg_s: means[3] / 3.6,
            bed_height_m: means[5],
            mean_speed_m_s: means[6],
            bulk_density_kg_m3: means[7],
        },
        gate_zones,
        stream_zones,
        steady_window_s: win,
        mass_balance_kg: m.mass_balance_kg()?,
        particle_density_kg_m3: settings.particle_density_kg_m3,
        coal_density_kg_m3: settings.coal_density_kg_m3(),
        friction: settings.friction,
        friction_source: settings.friction_source.clone(),
        files,
        warnings,
    };
    let js = out.join("summary.json");
    feeder_model::atomic::write(
        &js,
        serde_json::to_string_pretty(&summary).map_err(|e| io_err(&js, e))?,
    )
    .map_err(|e| io_err(&js, e))?;
    Ok((summary, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows every 0.01 s over [a, b] with the gate flow `q(t)`.
    fn rows(a: f64, b: f64, q: impl Fn(f64) -> f64) -> Vec<Row> {
        let n = ((b - a) / 0.01).round() as usize;
        (0..=n)
            .map(|k| {
                let t = a + 0.01 * k as f64;
                Row {
                    s: dem_sample(t),
                    stage: "steady",
                    gate_flow_tph: q(t),
                    discharge_flow_tph: 0.0,
                    gate_speed_m_s: 0.0,
                    gate_density_kg_m3: 0.0,
                }
            })
            .collect()
    }

    fn dem_sample(t: f64) -> super::super::model::Sample {
        super::super::model::Sample {
            t_s: t,
            ..Default::default()
        }
    }

    #[test]
    fn the_window_waits_for_the_stream_when_the_run_is_long_enough() {
        // the shipped 4 s of steady running: 1 s after the ramp, as before
        assert_eq!(steady_window(14.0, 4.0), (15.0, 18.0));
        // a capacity prediction's 8 s: the last 4 s, after the densifying transient
        assert_eq!(steady_window(14.0, 8.0), (18.0, 22.0));
        // a long run keeps its long window: 4 s settle, then to the end
        assert_eq!(steady_window(14.0, 14.0), (18.0, 28.0));
        // in between the settle grows with the steady time; short runs keep half of it
        assert_eq!(steady_window(14.0, 6.0), (16.0, 20.0));
        assert_eq!(steady_window(14.0, 1.0), (14.5, 15.0));
    }

    #[test]
    fn the_blocks_tell_a_rising_flow_from_a_steady_one() {
        // steady 2260 t/h with ± 20 t/h alternating between the 1-s blocks
        let steady = rows(17.0, 22.0, |t| {
            2260.0
                + if (t.ceil() as i64) % 2 == 0 {
                    20.0
                } else {
                    -20.0
                }
        });
        let b = flow_blocks(&steady, 18.0, 22.0);
        assert_eq!(b.blocks, 4);
        assert!((b.mean_tph - 2260.0).abs() < 1.0, "{b:?}");
        // 4 blocks of ± 20: SD 23.1, SE 11.5
        assert!((b.se_tph - 40.0 / 3f64.sqrt() / 2.0).abs() < 0.5, "{b:?}");
        assert!(b.steady(), "{b:?}");
        // a stream still filling up, + 30 t/h per s with the same scatter
        let rising = rows(14.0, 19.0, |t| {
            2100.0
                + 30.0 * t
                + if (t.ceil() as i64) % 2 == 0 {
                    5.0
                } else {
                    -5.0
                }
        });
        let r = flow_blocks(&rising, 15.0, 19.0);
        assert!((r.trend_tph_per_s - 30.0).abs() < 3.0, "{r:?}");
        assert!(!r.steady(), "{r:?}");
        // against the printed table (3 decimals): t(0.975, ν) for ν 1, 2, 10, 20, 60
        for (dof, t) in [
            (1, 12.706),
            (2, 4.303),
            (10, 2.228),
            (20, 2.086),
            (60, 2.000),
        ] {
            assert!((student_t975(dof) - t).abs() < 5e-4, "ν {dof}");
        }
        assert!(student_t975(0).is_infinite());
        // one block: a mean, no error, no trend to tell
        let one = flow_blocks(&steady, 18.0, 19.0);
        assert_eq!(one.blocks, 1);
        assert!(one.se_tph.is_nan() && one.steady());
    }

    /// The steadiness rule is a test at the stated 5 % level: on steady flows (block means
    /// scattering independently and normally about a constant) it calls "NOT steady" in 5 %
    /// of windows, whatever the number of blocks. 20 000 windows per block count: the
    /// binomial SD of the rate is 0.15 %, the bound is 4 SD plus 0.25 % for the large-ν form
    /// of the quantile (1.96 + 2.4/ν is within 1.1 % of the table, which moves the level by
    /// at most 0.25 %, at ν 11). The same windows with a trend of one block SD per block are
    /// caught more often the more blocks there are, and nearly always with 20.
    #[test]
    fn the_steadiness_rule_calls_5_percent_of_steady_windows_unsteady() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2025);
        let mut normal = move || {
            // Box–Muller
            let (u1, u2): (f64, f64) = (rng.random(), rng.random());
            (-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let windows = 20_000;
        let mut caught_before = 0.0;
        for n in [3usize, 4, 5, 8, 12, 20] {
            let (mut false_alarms, mut caught) = (0usize, 0usize);
            for _ in 0..windows {
                let noise: Vec<f64> = (0..n).map(|_| normal()).collect();
                let steady: Vec<(f64, f64)> = (0..n)
                    .map(|k| (k as f64 + 0.5, 2900.0 + 20.0 * noise[k]))
                    .collect();
                if !block_statistics(&steady).steady() {
                    false_alarms += 1;
                }
                let rising: Vec<(f64, f64)> =
                    steady.iter().map(|&(t, q)| (t, q + 20.0 * t)).collect();
                if !block_statistics(&rising).steady() {
                    caught += 1;
                }
            }
            let rate = false_alarms as f64 / windows as f64;
            let sd = (0.05 * 0.95 / windows as f64).sqrt();
            assert!(
                (rate - 0.05).abs() < 4.0 * sd + 0.0025,
                "{n} blocks: {rate} of steady windows called unsteady"
            );
            let power = caught as f64 / windows as f64;
            eprintln!("{n} blocks: false alarm rate {rate}, power {power}");
            assert!(power >= caught_before, "{n} blocks: power {power}");
            caught_before = power;
        }
        assert!(caught_before > 0.99, "20 blocks: power {caught_before}");
    }
}
