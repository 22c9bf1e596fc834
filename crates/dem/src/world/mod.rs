//! The simulation world: particles (structure of arrays), clumps, walls, neighbour lists,
//! the time loop, insertion/removal, energy and statistics, checkpoints.
//!
//! This file holds the world's state types, its construction and configuration, and the
//! time loop; the sub-modules add the rest of [`World`]'s methods: walls ([`walls`]),
//! particle access and discharge regions ([`access`]), the Verlet kicks and drift
//! ([`integrate`]), diagnostics and time-step checks ([`diagnostics`]), checkpoints
//! ([`checkpoint`]), insertion ([`populate`]), neighbour lists ([`rebuild`]), contact forces
//! ([`forces`]) and flow counters ([`flow`]).

mod access;
pub use access::Discharged;
mod checkpoint;
mod diagnostics;
pub use diagnostics::{ContactStats, Energy, PhaseTiming, TimeStepWarning, Timings};
mod flow;
pub use flow::{FlowCount, FlowCounterId, FlowSurface};
mod forces;
mod integrate;
mod kernel;
mod par;
pub use par::PartStats;
mod populate;
mod rebuild;
mod simd;
mod walls;
pub(crate) use walls::Wall;
pub use walls::{WallForceAverage, WallShape};

use std::sync::Arc;

use nalgebra::{UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::clump::ClumpTemplate;
use crate::contact::PairConstants;
use crate::insert::Source;
use crate::material::{MaterialId, MaterialTable};

type V3 = Vector3<f64>;

pub(crate) const NO_BODY: u32 = u32::MAX;

/// Index of the pair kernel's thread ranges ([`World::tpart`]).
pub(crate) const PHASE_PAIRS: usize = 0;
/// Index of the gather's thread ranges.
pub(crate) const PHASE_GATHER: usize = 1;

/// Id of a wall (plane, cylinder or mesh).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct WallId(pub u32);

/// Id of a rigid clump body (stable across resorting).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct BodyId(pub u64);

/// Id of a discharge region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct DischargeId(pub usize);

/// Id of a pour source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct SourceId(pub usize);

/// Global settings of a world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldConfig {
    /// Lower corner of the simulated domain \[m\]; particles leaving it are deleted (and
    /// counted in [`ContactStats::lost_mass_kg`]).
    pub domain_min_m: V3,
    /// Upper corner \[m\].
    pub domain_max_m: V3,
    /// Gravity \[m/s²\].
    pub gravity_m_s2: V3,
    /// Time step \[s\]; see [`World::rayleigh_time_s`] and [`World::check_time_step`].
    pub time_step_s: f64,
    /// Verlet skin \[m\]: neighbours within R_i + R_j + skin are listed, and the list is
    /// rebuilt when something has moved more than skin/2. LIGGGHTS' deck uses R/4.
    pub skin_m: f64,
    /// Linked-cell size \[m\]; `None` = 2 × smallest radius + skin (seed §11's 2 R_min,
    /// plus the skin so a monodisperse bed searches only the 27 adjacent cells).
    pub cell_size_m: Option<f64>,
    /// Re-sort particles into cell order every this many steps (at the next list rebuild);
    /// keeps memory access local. LIGGGHTS' default is 1000.
    pub sort_interval_steps: u64,
}

impl WorldConfig {
    /// A config with the given domain, gravity −9.81 ẑ, skin 0.01 m, sorting every 1000
    /// steps, and time step `dt_s`.
    pub fn new(domain_min_m: V3, domain_max_m: V3, dt_s: f64) -> Self {
        Self {
            domain_min_m,
            domain_max_m,
            gravity_m_s2: V3::new(0.0, 0.0, -9.81),
            time_step_s: dt_s,
            skin_m: 0.01,
            cell_size_m: None,
            sort_interval_steps: 1000,
        }
    }

    fn validate(&self) -> Result<(), Error> {
        let bad = |f: &str, v: f64, r: &str| Error::InvalidParameter {
            field: format!("world.{f}"),
            value: v,
            reason: r.into(),
        };
        for k in 0..3 {
            if !(self.domain_min_m[k].is_finite()
                && self.domain_max_m[k].is_finite()
                && self.domain_max_m[k] > self.domain_min_m[k])
            {
                return Err(bad(
                    "domain_max_m",
                    self.domain_max_m[k],
                    "must exceed domain_min_m",
                ));
            }
        }
        if !(self.time_step_s.is_finite() && self.time_step_s > 0.0) {
            return Err(bad("time_step_s", self.time_step_s, "must be > 0"));
        }
        if !(self.skin_m.is_finite() && self.skin_m > 0.0) {
            return Err(bad("skin_m", self.skin_m, "must be > 0"));
        }
        if let Some(c) = self.cell_size_m {
            if !(c.is_finite() && c > 0.0) {
                return Err(bad("cell_size_m", c, "must be > 0"));
            }
        }
        if !self.gravity_m_s2.iter().all(|g| g.is_finite()) {
            return Err(bad("gravity_m_s2", f64::NAN, "must be finite"));
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct Particles {
    pub x: Vec<V3>,
    pub v: Vec<V3>,
    pub w: Vec<V3>,
    pub f: Vec<V3>,
    pub t: Vec<V3>,
    pub r: Vec<f64>,
    /// Contact mass (body mass for clump members) \[kg\].
    pub m: Vec<f64>,
    /// 1/m for free spheres, 0 for clump members.
    pub inv_m: Vec<f64>,
    /// 1/I (sphere; for members 1/I_min of the body) for the rolling limiter and integration.
    pub inv_i: Vec<f64>,
    pub mat: Vec<u16>,
    pub id: Vec<u64>,
    pub body: Vec<u32>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.x.len()
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Body {
    pub id: u64,
    pub template: u32,
    pub scale: f64,
    pub x: V3,
    pub v: V3,
    pub q: UnitQuaternion<f64>,
    /// Angular momentum, world frame \[kg m²/s\].
    pub l: V3,
    pub w: V3,
    pub mass: f64,
    pub inertia: V3,
    pub members: Vec<u32>,
    pub f: V3,
    pub t: V3,
}

impl Body {
    fn omega_from_l(&self) -> V3 {
        let lb = self.q.inverse() * self.l;
        self.q * lb.component_div(&self.inertia)
    }
}

/// Per-pair output of the pair kernel.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub(crate) struct PairOut {
    /// Force on i (−f acts on j) \[N\].
    pub f: V3,
    /// Torque on j \[N m\].
    pub tj: V3,
}

/// Per-pair constants (no longer stored: the kernel recomputes R* and m*; the list stays
/// empty, kept for the checkpoint layout, and version-2 checkpoints that hold it still load).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub(crate) struct PairStat {
    /// R* = RiRj/(Ri+Rj) \[m\].
    pub r_eff: f64,
    /// [`PairConstants::gamma_coef`] for m* of the pair.
    pub gamma_coef: f64,
    /// Index into the pair-constant table.
    pub cidx: u32,
}

/// Half Verlet list: pairs (i, j), j > i, grouped by i.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct PairList {
    pub i: Vec<u32>,
    pub j: Vec<u32>,
    /// Empty (see [`PairStat`]).
    pub stat: Vec<PairStat>,
    pub hist: Vec<V3>,
    /// Unused since the j-side output moved to [`PairList::jout`]; kept (empty) so the
    /// checkpoint layout stays the same.
    pub out: Vec<PairOut>,
    /// Row offsets (n + 1): pairs of particle i as first are row_start\[i\]..row_start\[i+1\].
    pub row_start: Vec<u32>,
    /// Incidence CSR (n + 1): pair indices where the particle is second.
    pub inc_start: Vec<u32>,
    pub inc: Vec<u32>,
    /// Position of each pair in `inc` (the inverse permutation; rebuilt after a load).
    #[serde(skip)]
    pub slot: Vec<u32>,
    /// j-side output of the pair kernel (force on i, torque on j: 6 values per pair) stored
    /// in incidence order, so each particle's gather reads one contiguous run.
    #[serde(skip)]
    pub jout: JOut,
    /// Per pair (list order): 1 when its history or j-side output may be non-zero (it
    /// touched in the last kernel, or the list was just rebuilt), 0 when both are zero.
    #[serde(skip)]
    pub live: Vec<u8>,
}

/// Per-pair j-side output written by the pair kernel at each pair's incidence slot (disjoint
/// slots, relaxed atomic stores = plain stores; read after the kernel's join).
#[derive(Debug, Default)]
pub(crate) struct JOut(pub Vec<std::sync::atomic::AtomicU64>);

impl Clone for JOut {
    fn clone(&self) -> Self {
        use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
        JOut(
            self.0
                .iter()
                .map(|a| AtomicU64::new(a.load(Relaxed)))
                .collect(),
        )
    }
}

/// Wall contact candidates per particle (CSR).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct WallCands {
    pub start: Vec<u32>,
    pub wall: Vec<u32>,
    pub tri: Vec<u32>,
    pub hist: Vec<V3>,
    /// Force on the wall \[N\].
    pub fw: Vec<V3>,
    /// Torque on the wall about its reference point \[N m\].
    pub tw: Vec<V3>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct Grid {
    pub origin: V3,
    pub cell: f64,
    pub dims: [usize; 3],
    pub r_max: f64,
    /// Triangle lists per cell (meshes only): CSR over cells.
    pub tri_start: Vec<u32>,
    pub tri_items: Vec<(u32, u32)>,
    pub tri_valid: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Discharge {
    pub min: V3,
    pub max: V3,
    pub count: u64,
    pub mass_kg: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct SourceState {
    pub spec: Source,
    pub rng: ChaCha8Rng,
    pub start_time_s: f64,
    pub inserted_kg: f64,
    pub failed_attempts: u64,
}

/// The DEM world. Step it with [`World::step`].
#[derive(Debug, Serialize, Deserialize)]
pub struct World {
    pub(crate) cfg: WorldConfig,
    pub(crate) materials: MaterialTable,
    pub(crate) pc: Vec<PairConstants>,
    pub(crate) nm: usize,
    pub(crate) time_s: f64,
    pub(crate) steps: u64,
    pub(crate) p: Particles,
    pub(crate) bodies: Vec<Body>,
    pub(crate) templates: Vec<ClumpTemplate>,
    pub(crate) walls: Vec<Wall>,
    pub(crate) nl: PairList,
    pub(crate) wc: WallCands,
    pub(crate) grid: Grid,
    pub(crate) ref_x: Vec<V3>,
    pub(crate) remove: Vec<bool>,
    pub(crate) need_rebuild: bool,
    pub(crate) forces_valid: bool,
    pub(crate) discharges: Vec<Discharge>,
    pub(crate) sources: Vec<SourceState>,
    pub(crate) next_id: u64,
    pub(crate) steps_since_sort: u64,
    pub(crate) stats: ContactStats,
    #[serde(skip)]
    pub(crate) pool: Option<Arc<rayon::ThreadPool>>,
    #[serde(skip)]
    pub(crate) timings: Timings,
    /// Set by the drift: whether a free sphere left the domain or entered a discharge
    /// region (consumed by the exit check, which then skips its own scan).
    #[serde(skip)]
    pub(crate) exit_scan: Option<bool>,
    /// Set by a gather that did the next step's drift of the free spheres
    /// ([`World::compute_forces`]): (largest squared displacement since the last rebuild,
    /// whether a free sphere left the domain or entered a discharge region).
    #[serde(skip)]
    pub(crate) predrift: Option<(f64, bool)>,
    /// Run the hot loops' baseline build even when the CPU has the features of a faster
    /// clone ([`World::set_simd_dispatch`]).
    #[serde(skip)]
    pub(crate) no_simd: bool,
    /// Particle range of each pool thread (threads + 1 offsets; see [`par`]) for the pair
    /// kernel (and the neighbour search) and for the gather (and the drift); recomputed
    /// when stale (after a rebuild, a change of the thread count or a balance move).
    #[serde(skip)]
    pub(crate) tpart: [Vec<usize>; 2],
    /// Estimated work prefix of each of those phases (cleared at each rebuild).
    #[serde(skip)]
    pub(crate) wprefix: [Vec<u64>; 2],
    /// Measured-time balance of each of those phases.
    #[serde(skip)]
    pub(crate) bal: [par::Balance; 2],
    /// Touching pairs of each particle's row in the last pair kernel (for the thread
    /// balance only; carried through re-sorting, empty after a load).
    #[serde(skip)]
    pub(crate) touch: Vec<u32>,
    /// Cached assumptions of the pair kernel (cleared at each rebuild and material change).
    #[serde(skip)]
    pub(crate) hints: Option<forces::KernelHints>,
    /// Flow counters (checkpointed in the extension block, [`CheckpointExt`](checkpoint::CheckpointExt)).
    #[serde(skip)]
    pub(crate) flows: Vec<flow::FlowCounter>,
}

impl World {
    /// A new empty world with the given materials (every pair must have an interaction).
    pub fn new(cfg: WorldConfig, materials: MaterialTable) -> Result<Self, Error> {
        cfg.validate()?;
        materials.check_complete()?;
        if materials.is_empty() {
            return Err(Error::InvalidParameter {
                field: "materials".into(),
                value: 0.0,
                reason: "at least one material is needed".into(),
            });
        }
        let mut w = Self {
            cfg,
            materials: MaterialTable::new(),
            pc: vec![],
            nm: 0,
            time_s: 0.0,
            steps: 0,
            p: Particles::default(),
            bodies: vec![],
            templates: vec![],
            walls: vec![],
            nl: PairList::default(),
            wc: WallCands::default(),
            grid: Grid::default(),
            ref_x: vec![],
            remove: vec![],
            need_rebuild: true,
            forces_valid: false,
            discharges: vec![],
            sources: vec![],
            next_id: 0,
            steps_since_sort: 0,
            stats: ContactStats::default(),
            pool: None,
            timings: Timings::default(),
            exit_scan: None,
            predrift: None,
            no_simd: false,
            tpart: Default::default(),
            wprefix: Default::default(),
            bal: Default::default(),
            touch: vec![],
            hints: None,
            flows: vec![],
        };
        w.set_materials(materials)?;
        Ok(w)
    }

    /// Replaces the material table (same number of materials or more) and recomputes the
    /// pair constants. Used e.g. by a calibration that changes μs between runs.
    pub fn set_materials(&mut self, materials: MaterialTable) -> Result<(), Error> {
        materials.check_complete()?;
        if materials.len() < self.nm {
            return Err(Error::InvalidParameter {
                field: "materials".into(),
                value: materials.len() as f64,
                reason: format!("fewer materials than in use ({})", self.nm),
            });
        }
        let n = materials.len();
        let ms = materials.materials();
        let mut pc = Vec::with_capacity(n * n);
        for a in 0..n {
            for b in 0..n {
                let inter = materials
                    .interaction(MaterialId(a as u16), MaterialId(b as u16))
                    .ok_or_else(|| {
                        Error::MissingInteraction(ms[a].name.clone(), ms[b].name.clone())
                    })?;
                pc.push(PairConstants::mix(&ms[a], &ms[b], inter));
            }
        }
        self.pc = pc;
        self.nm = n;
        self.hints = None;
        self.materials = materials;
        Ok(())
    }

    /// The material table.
    pub fn materials(&self) -> &MaterialTable {
        &self.materials
    }

    /// Runs the engine on `n` threads (a private rayon pool); `0` = rayon's global pool.
    /// Results are bit-identical for any `n`.
    pub fn set_num_threads(&mut self, n: usize) -> Result<(), Error> {
        self.pool = if n == 0 {
            None
        } else {
            Some(Arc::new(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .map_err(|e| Error::Threads(e.to_string()))?,
            ))
        };
        Ok(())
    }

    /// Whether the hot loops may run their clone for the CPU's vector extensions (AVX2 on
    /// x86-64, chosen at run time; default `true`), or only the baseline build. Results
    /// are bit-identical either way (tested); this is for measuring and testing.
    pub fn set_simd_dispatch(&mut self, enabled: bool) {
        self.no_simd = !enabled;
    }

    /// The configuration.
    pub fn config(&self) -> &WorldConfig {
        &self.cfg
    }

    /// Simulated time \[s\].
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Steps done.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Time step \[s\].
    pub fn time_step_s(&self) -> f64 {
        self.cfg.time_step_s
    }

    /// Sets the time step \[s\]; returns the warnings of [`World::check_time_step`].
    pub fn set_time_step_s(&mut self, dt: f64) -> Result<Vec<TimeStepWarning>, Error> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::InvalidParameter {
                field: "time_step_s".into(),
                value: dt,
                reason: "must be > 0".into(),
            });
        }
        self.cfg.time_step_s = dt;
        Ok(self.check_time_step())
    }

    /// Sets gravity \[m/s²\].
    pub fn set_gravity(&mut self, g: V3) {
        self.cfg.gravity_m_s2 = g;
    }

    // ----------------------------------------------------------------- stepping

    /// Advances the world by one time step (velocity Verlet).
    ///
    /// Order: half kick + drift, mesh motion, discharge/domain deletion, sources, Verlet
    /// list rebuild if needed, contact forces, half kick, wall force reduction.
    pub fn step(&mut self) {
        match self.pool.clone() {
            Some(pool) => pool.install(|| self.step_inner(false)),
            None => self.step_inner(false),
        }
    }

    /// Runs `n` steps (the same results as `n` calls of [`World::step`]; between two of
    /// its steps the gather of one does the drift of the next, see
    /// [`World::compute_forces`]).
    ///
    /// With more than one thread, the pool's other threads stay awake (spinning between
    /// the parallel parts) for the whole run (see `par::with_team`).
    pub fn run(&mut self, n: u64) {
        let steps = |w: &mut Self| {
            par::with_team(|| {
                for k in 0..n {
                    w.step_inner(k + 1 < n)
                }
            })
        };
        match self.pool.clone() {
            Some(pool) => pool.install(|| steps(self)),
            None => steps(self),
        }
    }

    /// One step; `more`: another step follows with nothing in between, so the gather may
    /// do its drift.
    fn step_inner(&mut self, more: bool) {
        let dt = self.cfg.time_step_s;
        if !self.forces_valid {
            self.predrift = None;
            self.apply_removals_and_sources(false);
            self.rebuild();
            self.compute_forces(None, false);
            self.forces_valid = true;
        }
        par::take_part_stats();
        let t0 = std::time::Instant::now();
        let max_disp2 = self.drift(0.5 * dt);
        for w in self.walls.iter_mut() {
            if let WallShape::Mesh(m) = &mut w.shape {
                if !w.motion.is_static() {
                    let d = w.motion.advance(&mut m.vertices, dt);
                    w.disp_since_rebuild += d;
                    self.grid.tri_valid = false;
                }
            }
        }
        self.time_s += dt;
        self.steps += 1;
        self.steps_since_sort += 1;
        let t1 = std::time::Instant::now();
        let s_drift = par::take_part_stats();
        self.apply_removals_and_sources(true);
        let rebuild = self.need_rebuild || self.displacement_exceeds_skin(max_disp2);
        let t2 = std::time::Instant::now();
        let s_checks = par::take_part_stats();
        if rebuild {
            self.rebuild();
        }
        let t3 = std::time::Instant::now();
        let s_rebuild = par::take_part_stats();
        // forces, and the closing half kick fused into their gather
        self.compute_forces(Some(0.5 * dt), more);
        self.accumulate_wall_averages();
        let tm = &mut self.timings;
        tm.steps += 1;
        tm.threads = par::threads();
        tm.drift.add((t1 - t0).as_secs_f64(), s_drift);
        tm.checks.add((t2 - t1).as_secs_f64(), s_checks);
        tm.rebuild.add((t3 - t2).as_secs_f64(), s_rebuild);
    }

    /// Whether the Verlet list may miss a contact: largest particle displacement since the
    /// last rebuild (`max_disp2`, squared, from the drift) plus the largest wall displacement
    /// exceeds skin/2.
    fn displacement_exceeds_skin(&self, max_disp2: f64) -> bool {
        let wall_d = self
            .walls
            .iter()
            .map(|w| w.disp_since_rebuild)
            .fold(0.0, f64::max);
        let half = 0.5 * self.cfg.skin_m - wall_d;
        half <= 0.0 || max_disp2 > half * half || self.ref_x.len() != self.p.len()
    }

    /// Particle range of each thread of the current pool for `phase` ([`PHASE_PAIRS`] or
    /// [`PHASE_GATHER`]; see [`par`]).
    pub(crate) fn thread_ranges(&mut self, phase: usize) -> Vec<usize> {
        let nt = par::threads();
        let n = self.p.len();
        let tp = &self.tpart[phase];
        if tp.len() != nt + 1 || tp.last() != Some(&n) {
            if self.wprefix[phase].len() != n + 1 {
                self.wprefix = self.work_prefixes();
            }
            self.tpart[phase] = self.bal[phase].ranges(&self.wprefix[phase], nt);
        }
        self.tpart[phase].clone()
    }

    /// Prefix sums (n + 1) of the estimated work per particle in the pair kernel and in the
    /// gather, weights from the instruction counts of the phases: pair kernel 3 per
    /// particle, 2 per pair in its row (distance test, j-side output) and 25 per touching
    /// pair in its row (contact law, counts from the last kernel, [`World::touch`]);
    /// gather 8 per particle (gather, kick, drift), 2 per pair as second particle and 10
    /// per wall candidate. [`par::Balance`] corrects them by measured times.
    fn work_prefixes(&self) -> [Vec<u64>; 2] {
        use rayon::prelude::*;
        let n = self.p.len();
        let (rs, is, ws) = (&self.nl.row_start, &self.nl.inc_start, &self.wc.start);
        let pairs = rs.len() == n + 1 && is.len() == n + 1;
        let walls = ws.len() == n + 1;
        let touch = self.touch.len() == n;
        // work of each particle (in parallel), then the prefix sums
        let w: Vec<(u32, u32)> = (0..n)
            .into_par_iter()
            .with_min_len(4096)
            .map(|i| {
                let (mut a, mut b) = (3, 8);
                if pairs {
                    a += 2 * (rs[i + 1] - rs[i]);
                    b += 2 * (is[i + 1] - is[i]);
                }
                if walls {
                    b += 10 * (ws[i + 1] - ws[i]);
                }
                if touch {
                    a += 25 * self.touch[i];
                }
                (a, b)
            })
            .collect();
        let mut out = [Vec::with_capacity(n + 1), Vec::with_capacity(n + 1)];
        let (mut acc_a, mut acc_b) = (0u64, 0u64);
        out[0].push(0);
        out[1].push(0);
        for (a, b) in w {
            acc_a += a as u64;
            acc_b += b as u64;
            out[0].push(acc_a);
            out[1].push(acc_b);
        }
        out
    }
}
