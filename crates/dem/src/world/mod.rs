//! The simulation world: particles (structure of arrays), clumps, walls, neighbour lists,
//! the time loop, insertion/removal, energy and statistics, checkpoints.

mod flow;
pub use flow::{FlowCount, FlowCounterId, FlowSurface};
mod forces;
mod kernel;
mod par;
pub use par::PartStats;
mod populate;
mod rebuild;
mod simd;

use std::sync::Arc;

use nalgebra::{Unit, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::clump::ClumpTemplate;
use crate::contact::{PairConstants, hertz_contact_time_s, hertz_energy};
use crate::geometry::{Cylinder, MeshMotion, Plane, TriMesh};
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

/// Wall geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum WallShape {
    /// Infinite plane.
    Plane(Plane),
    /// Cylinder (particles inside).
    Cylinder(Cylinder),
    /// Triangle mesh (two-sided contacts).
    Mesh(TriMesh),
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Wall {
    pub shape: WallShape,
    pub material: u16,
    pub motion: MeshMotion,
    pub conveyor_m_s: V3,
    pub force: V3,
    pub torque: V3,
    pub torque_ref: V3,
    pub disp_since_rebuild: f64,
    pub enabled: bool,
    /// User name (checkpointed in the extension block, [`CheckpointExt`]).
    #[serde(skip)]
    pub name: Option<String>,
    /// Running sums of the time average, when enabled (checkpointed like `name`).
    #[serde(skip)]
    pub avg: Option<ForceAccum>,
}

/// Running sums of a wall's time-averaged force ([`World::start_wall_force_average`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub(crate) struct ForceAccum {
    /// Σ F·Δt over the steps \[N s\].
    pub impulse: V3,
    /// Σ τ·Δt \[N m s\].
    pub angular_impulse: V3,
    /// Σ Δt \[s\].
    pub duration_s: f64,
    pub steps: u64,
}

/// Time average of the force and torque the particles exert on a wall
/// ([`World::wall_force_average`]): impulse over duration, every step counted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WallForceAverage {
    /// Steps averaged.
    pub steps: u64,
    /// Simulated time averaged \[s\].
    pub duration_s: f64,
    /// Σ F·Δt over those steps \[N s\].
    pub impulse_n_s: V3,
    /// Mean force impulse/duration \[N\] (zero before the first step).
    pub force_n: V3,
    /// Mean torque about the wall's torque reference point \[N m\] (zero before the first
    /// step).
    pub torque_n_m: V3,
}

/// State kept outside the main checkpoint block so that checkpoints of earlier versions
/// still load: wall names, wall force averages, flow counters.
#[derive(Debug, Default, Serialize, Deserialize)]
struct CheckpointExt {
    wall_names: Vec<Option<String>>,
    wall_averages: Vec<Option<ForceAccum>>,
    flows: Vec<flow::FlowCounter>,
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

/// Mass and count that left through a discharge region.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Discharged {
    /// Particles (bodies) removed.
    pub count: u64,
    /// Mass removed \[kg\].
    pub mass_kg: f64,
}

/// Energies of the system \[J\].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Energy {
    /// Σ ½ m v².
    pub kinetic_translational_j: f64,
    /// Σ ½ ωᵀ I ω.
    pub kinetic_rotational_j: f64,
    /// Σ −m g·x (zero at the origin).
    pub potential_gravity_j: f64,
    /// Hertz elastic energy Σ 8/15 E*√R* δ^(5/2) of all contacts.
    pub elastic_normal_j: f64,
    /// Tangential spring energy Σ ½ St |δt|².
    pub elastic_tangential_j: f64,
}

impl Energy {
    /// Sum of all terms.
    pub fn total_j(&self) -> f64 {
        self.kinetic_translational_j
            + self.kinetic_rotational_j
            + self.potential_gravity_j
            + self.elastic_normal_j
            + self.elastic_tangential_j
    }
}

/// Contact and neighbour-list statistics.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ContactStats {
    /// Spheres (including clump members).
    pub spheres: usize,
    /// Clump bodies.
    pub bodies: usize,
    /// Touching particle–particle pairs.
    pub pair_contacts: usize,
    /// Touching particle–wall contacts (after de-duplication).
    pub wall_contacts: usize,
    /// Pairs in the Verlet list.
    pub neighbor_pairs: usize,
    /// 2·pair_contacts / spheres.
    pub coordination: f64,
    /// Largest δn/R over all contacts.
    pub max_overlap_ratio: f64,
    /// Verlet list rebuilds so far.
    pub rebuilds: u64,
    /// Mass deleted because it left the domain \[kg\].
    pub lost_mass_kg: f64,
    /// Particles deleted because they left the domain.
    pub lost_count: u64,
}

/// Time spent in one phase of [`World::step`] \[s\], summed over the steps. The parallel
/// parts of a phase run as one particle range per thread; `parts.busy_s` is the sum of the
/// ranges' run times, so `busy_s / (par_wall_s × threads)` is the parallel efficiency of
/// those parts and `wall_s − par_wall_s` the time spent outside them (serial code, or
/// rayon iterators in the rebuild).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PhaseTiming {
    /// Wall-clock time of the phase.
    pub wall_s: f64,
    /// What its per-thread-range parts measured (serialized flat, beside `wall_s`).
    #[serde(flatten)]
    pub parts: par::PartStats,
}

impl PhaseTiming {
    fn add(&mut self, wall_s: f64, st: par::PartStats) {
        self.wall_s += wall_s;
        self.parts += st;
    }

    /// Wall time outside the per-thread parts \[s\].
    pub fn outside_s(&self) -> f64 {
        (self.wall_s - self.parts.par_wall_s).max(0.0)
    }
}

/// Wall-clock time spent in each phase of [`World::step`] since the world was created or
/// loaded (for profiling; not part of checkpoints; [`World::reset_timings`] clears it).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Timings {
    /// Steps timed.
    pub steps: u64,
    /// Threads of the pool of the last step.
    pub threads: usize,
    /// Opening velocity Verlet half kick, drift and mesh motion (the closing half kick is
    /// fused into the gather, [`Timings::gather_walls`]).
    pub drift: PhaseTiming,
    /// Skin check, deletion checks and sources.
    pub checks: PhaseTiming,
    /// Verlet list rebuilds (incl. sorting and wall candidates).
    pub rebuild: PhaseTiming,
    /// Pair kernel.
    pub pairs: PhaseTiming,
    /// Per-particle gather, wall contacts and the closing half kick.
    pub gather_walls: PhaseTiming,
    /// Clump sums and kick, per-wall sums (serial).
    pub reduce: PhaseTiming,
}

impl Timings {
    /// The phases with their names, in step order.
    pub fn phases(&self) -> [(&'static str, PhaseTiming); 6] {
        [
            ("drift", self.drift),
            ("checks", self.checks),
            ("rebuild", self.rebuild),
            ("pairs", self.pairs),
            ("gather+walls", self.gather_walls),
            ("reduce", self.reduce),
        ]
    }

    /// Wall-clock time of all phases \[s\].
    pub fn total_s(&self) -> f64 {
        self.phases().iter().map(|p| p.1.wall_s).sum()
    }
}

impl std::fmt::Display for Timings {
    /// One line per phase: wall time per step, share of the step, time outside the
    /// parallel parts, busy share of the threads in them, imbalance, start delay, and
    /// the calls that ran serially.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let st = self.steps.max(1) as f64;
        let tot = self.total_s().max(1e-300);
        let nt = self.threads.max(1) as f64;
        writeln!(
            f,
            "{:<13} {:>9} {:>6} {:>9} {:>6} {:>9} {:>9} {:>9}",
            "phase", "us/step", "share", "outside", "busy", "spread", "delay", "serial"
        )?;
        for (name, p) in self.phases() {
            let eff = if p.parts.par_wall_s > 0.0 {
                format!("{:.0}%", 100.0 * p.parts.busy_s / (p.parts.par_wall_s * nt))
            } else {
                "-".into()
            };
            writeln!(
                f,
                "{:<13} {:>9.1} {:>5.1}% {:>9.1} {:>6} {:>9.1} {:>9.1} {:>4}/{:<4}",
                name,
                1e6 * p.wall_s / st,
                100.0 * p.wall_s / tot,
                1e6 * p.outside_s() / st,
                eff,
                1e6 * p.parts.spread_s / st,
                1e6 * p.parts.start_delay_s / st,
                p.parts.serialised,
                p.parts.calls
            )?;
        }
        write!(
            f,
            "total {:.1} us/step over {} steps on {} thread(s) (us/step: wall; outside: not in a \
             per-thread part; busy: thread busy share inside the parts; spread: longest - \
             shortest part; delay: until the last part started; serial: calls run on one thread)",
            1e6 * tot / st,
            self.steps,
            self.threads
        )
    }
}

/// Why the time step may be unsafe (returned, never printed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum TimeStepWarning {
    /// Δt exceeds 20 % of the Rayleigh time of a material/size present.
    RayleighFraction {
        /// Material name.
        material: String,
        /// Smallest radius of that material \[m\].
        radius_m: f64,
        /// Its Rayleigh time \[s\].
        rayleigh_time_s: f64,
        /// Δt / T_R.
        fraction: f64,
    },
    /// Δt exceeds 20 % of the Hertz contact time at the current largest speed.
    HertzTime {
        /// Largest particle speed \[m/s\].
        speed_m_s: f64,
        /// Hertz duration of an impact at twice that speed \[s\].
        contact_time_s: f64,
        /// Δt / t_H.
        fraction: f64,
    },
    /// A particle travels more than half the skin per step: contacts could be missed.
    SkinTravel {
        /// Largest particle speed \[m/s\].
        speed_m_s: f64,
        /// Distance per step \[m\].
        travel_per_step_m: f64,
        /// Skin \[m\].
        skin_m: f64,
    },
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
    /// Flow counters (checkpointed in the extension block, [`CheckpointExt`]).
    #[serde(skip)]
    pub(crate) flows: Vec<flow::FlowCounter>,
}

/// Checkpoint magic. Version 2 has the same layout as 1 but leaves the (now unused) per-pair
/// output buffer empty, which version-1 readers cannot run with; version 3 also leaves the
/// per-pair constants empty (recomputed by the kernel), which older readers reject; version 4
/// is version 3 followed by an extension block ([`CheckpointExt`]). All four are read.
const CHECKPOINT_MAGIC: &[u8; 8] = b"DEMCKPT4";
const CHECKPOINT_MAGIC_V3: &[u8; 8] = b"DEMCKPT3";
const CHECKPOINT_MAGIC_V2: &[u8; 8] = b"DEMCKPT2";
const CHECKPOINT_MAGIC_V1: &[u8; 8] = b"DEMCKPT1";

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

    /// Smallest Rayleigh time of the particles present \[s\] (`None` without particles).
    pub fn rayleigh_time_s(&self) -> Option<f64> {
        let ms = self.materials.materials();
        (0..self.p.len())
            .map(|i| ms[self.p.mat[i] as usize].rayleigh_time_s(self.p.r[i]))
            .reduce(f64::min)
    }

    /// Checks Δt against the Rayleigh time of every material/size present (20 %), the Hertz
    /// contact time at the current largest speed (20 %), and the skin travel per step.
    pub fn check_time_step(&self) -> Vec<TimeStepWarning> {
        let dt = self.cfg.time_step_s;
        let mut out = vec![];
        let ms = self.materials.materials();
        let mut rmin = vec![f64::INFINITY; self.nm];
        for i in 0..self.p.len() {
            let k = self.p.mat[i] as usize;
            rmin[k] = rmin[k].min(self.p.r[i]);
        }
        for (k, &r) in rmin.iter().enumerate() {
            if r.is_finite() {
                let tr = ms[k].rayleigh_time_s(r);
                if dt > 0.2 * tr {
                    out.push(TimeStepWarning::RayleighFraction {
                        material: ms[k].name.clone(),
                        radius_m: r,
                        rayleigh_time_s: tr,
                        fraction: dt / tr,
                    });
                }
            }
        }
        let mut vmax: f64 = 0.0;
        let mut imax = 0;
        for i in 0..self.p.len() {
            let s = self.p.v[i].norm_squared();
            if s > vmax {
                vmax = s;
                imax = i;
            }
        }
        let vmax = vmax.sqrt();
        if vmax > 0.0 {
            // stiffest pair the fastest particle can meet: itself or a wall material
            let k = self.p.mat[imax] as usize;
            let mut e_star: f64 = self.pc[k * self.nm + k].e_star;
            for w in &self.walls {
                e_star = e_star.max(self.pc[k * self.nm + w.material as usize].e_star);
            }
            let r = self.p.r[imax];
            let th = hertz_contact_time_s(self.p.m[imax] / 2.0, r / 2.0, e_star, 2.0 * vmax);
            if dt > 0.2 * th {
                out.push(TimeStepWarning::HertzTime {
                    speed_m_s: vmax,
                    contact_time_s: th,
                    fraction: dt / th,
                });
            }
            if vmax * dt > 0.5 * self.cfg.skin_m {
                out.push(TimeStepWarning::SkinTravel {
                    speed_m_s: vmax,
                    travel_per_step_m: vmax * dt,
                    skin_m: self.cfg.skin_m,
                });
            }
        }
        out
    }

    // ----------------------------------------------------------------- walls

    fn push_wall(&mut self, shape: WallShape, material: MaterialId) -> Result<WallId, Error> {
        if material.0 as usize >= self.nm {
            return Err(Error::UnknownMaterial(material.0 as usize));
        }
        self.walls.push(Wall {
            shape,
            material: material.0,
            motion: MeshMotion::default(),
            conveyor_m_s: V3::zeros(),
            force: V3::zeros(),
            torque: V3::zeros(),
            torque_ref: V3::zeros(),
            disp_since_rebuild: 0.0,
            enabled: true,
            name: None,
            avg: None,
        });
        self.need_rebuild = true;
        self.forces_valid = false;
        self.grid.tri_valid = false;
        Ok(WallId((self.walls.len() - 1) as u32))
    }

    /// Adds an infinite plane through `point_m` with `normal` pointing to the particles.
    pub fn add_plane(
        &mut self,
        point_m: V3,
        normal: V3,
        material: MaterialId,
    ) -> Result<WallId, Error> {
        if !(normal.norm() > 0.0) || !point_m.iter().all(|x| x.is_finite()) {
            return Err(Error::InvalidParameter {
                field: "plane.normal".into(),
                value: normal.norm(),
                reason: "must be a finite non-zero vector".into(),
            });
        }
        self.push_wall(
            WallShape::Plane(Plane {
                point_m,
                normal: Unit::new_normalize(normal),
            }),
            material,
        )
    }

    /// Adds a cylinder wall (particles inside).
    pub fn add_cylinder(
        &mut self,
        point_m: V3,
        axis: V3,
        radius_m: f64,
        material: MaterialId,
    ) -> Result<WallId, Error> {
        if !(axis.norm() > 0.0 && radius_m > 0.0) {
            return Err(Error::InvalidParameter {
                field: "cylinder.radius_m".into(),
                value: radius_m,
                reason: "needs radius > 0 and a non-zero axis".into(),
            });
        }
        self.push_wall(
            WallShape::Cylinder(Cylinder {
                point_m,
                axis: Unit::new_normalize(axis),
                radius_m,
            }),
            material,
        )
    }

    /// Adds the five (open top) or six planes of an axis-aligned box, normals inward.
    pub fn add_box_planes(
        &mut self,
        min: V3,
        max: V3,
        material: MaterialId,
        closed_top: bool,
    ) -> Result<Vec<WallId>, Error> {
        let mut ids = vec![];
        for k in 0..3 {
            let mut n = V3::zeros();
            n[k] = 1.0;
            ids.push(self.add_plane(min, n, material)?);
            if k < 2 || closed_top {
                ids.push(self.add_plane(max, -n, material)?);
            }
        }
        Ok(ids)
    }

    /// Adds a triangle mesh wall.
    pub fn add_mesh(&mut self, mesh: TriMesh, material: MaterialId) -> Result<WallId, Error> {
        if mesh.triangles.is_empty() {
            return Err(Error::Mesh("mesh without triangles".into()));
        }
        let (lo, hi) = mesh.bounds();
        let id = self.push_wall(WallShape::Mesh(mesh), material)?;
        self.walls[id.0 as usize].torque_ref = (lo + hi) * 0.5;
        Ok(id)
    }

    fn wall_mut(&mut self, id: WallId) -> Result<&mut Wall, Error> {
        self.walls
            .get_mut(id.0 as usize)
            .ok_or(Error::UnknownWall(id.0))
    }

    fn wall(&self, id: WallId) -> Result<&Wall, Error> {
        self.walls
            .get(id.0 as usize)
            .ok_or(Error::UnknownWall(id.0))
    }

    /// Sets the prescribed motion of a mesh wall (can change every step).
    pub fn set_wall_motion(&mut self, id: WallId, motion: MeshMotion) -> Result<(), Error> {
        let w = self.wall_mut(id)?;
        if !matches!(w.shape, WallShape::Mesh(_)) {
            return Err(Error::InvalidParameter {
                field: format!("wall {}.motion", id.0),
                value: 0.0,
                reason: "only mesh walls move; use a mesh for a moving plane".into(),
            });
        }
        w.motion = motion;
        Ok(())
    }

    /// Sets the conveyor surface velocity of a wall \[m/s\]: material in contact is dragged
    /// as if the surface moved with `v` (its component in each contact's tangent plane),
    /// while the geometry stays put. Can be changed every step (the drive model's belt speed).
    pub fn set_conveyor_velocity(&mut self, id: WallId, v_m_s: V3) -> Result<(), Error> {
        if !v_m_s.iter().all(|x| x.is_finite()) {
            return Err(Error::InvalidParameter {
                field: format!("wall {}.conveyor_velocity", id.0),
                value: f64::NAN,
                reason: "must be finite".into(),
            });
        }
        self.wall_mut(id)?.conveyor_m_s = v_m_s;
        Ok(())
    }

    /// Enables or disables a wall (a disabled wall has no contacts; e.g. lifting the
    /// cylinder of an angle-of-repose test).
    pub fn set_wall_enabled(&mut self, id: WallId, enabled: bool) -> Result<(), Error> {
        self.wall_mut(id)?.enabled = enabled;
        self.need_rebuild = true;
        Ok(())
    }

    /// Reference point for a wall's torque \[m\] (default: mesh bounding-box centre, origin
    /// for planes and cylinders).
    pub fn set_torque_reference(&mut self, id: WallId, point_m: V3) -> Result<(), Error> {
        self.wall_mut(id)?.torque_ref = point_m;
        Ok(())
    }

    /// Total force the particles exert on a wall in the last step \[N\] (e.g. the belt's
    /// horizontal shear force is its component along the belt).
    pub fn wall_force(&self, id: WallId) -> Result<V3, Error> {
        Ok(self.wall(id)?.force)
    }

    /// Same as [`World::wall_force`] (name used by the feeder).
    pub fn mesh_force(&self, id: WallId) -> Result<V3, Error> {
        self.wall_force(id)
    }

    /// Torque of the particle forces on a wall about its reference point \[N m\].
    pub fn wall_torque(&self, id: WallId) -> Result<V3, Error> {
        Ok(self.wall(id)?.torque)
    }

    /// Current geometry of a wall (meshes move with their motion).
    pub fn wall_shape(&self, id: WallId) -> Result<&WallShape, Error> {
        Ok(&self.wall(id)?.shape)
    }

    /// Number of walls.
    pub fn wall_count(&self) -> usize {
        self.walls.len()
    }

    /// Names a wall (unique, non-empty; renaming replaces the old name). Names are kept in
    /// checkpoints, so after [`World::load_checkpoint`] [`World::wall_id`] finds the same
    /// walls (a LIGGGHTS mesh ID across a restart).
    pub fn set_wall_name(&mut self, id: WallId, name: &str) -> Result<(), Error> {
        self.wall(id)?;
        if name.is_empty() {
            return Err(Error::InvalidParameter {
                field: format!("wall {}.name", id.0),
                value: 0.0,
                reason: "must not be empty".into(),
            });
        }
        if let Ok(other) = self.wall_id(name) {
            if other != id {
                return Err(Error::InvalidParameter {
                    field: format!("wall {}.name '{name}'", id.0),
                    value: other.0 as f64,
                    reason: "already names another wall (value: its id)".into(),
                });
            }
        }
        self.wall_mut(id)?.name = Some(name.to_string());
        Ok(())
    }

    /// The wall of a name given by [`World::set_wall_name`].
    pub fn wall_id(&self, name: &str) -> Result<WallId, Error> {
        self.walls
            .iter()
            .position(|w| w.name.as_deref() == Some(name))
            .map(|k| WallId(k as u32))
            .ok_or_else(|| Error::UnknownWallName(name.to_string()))
    }

    /// The name of a wall (`None` if unnamed).
    pub fn wall_name(&self, id: WallId) -> Result<Option<&str>, Error> {
        Ok(self.wall(id)?.name.as_deref())
    }

    /// Starts (or restarts from zero) the time average of the force and torque on a wall:
    /// from the next step on, every step adds its force × Δt, also inside [`World::run`].
    /// A wall without an average costs nothing.
    pub fn start_wall_force_average(&mut self, id: WallId) -> Result<(), Error> {
        self.wall_mut(id)?.avg = Some(ForceAccum::default());
        Ok(())
    }

    /// Ends the time average of a wall (its sums are dropped).
    pub fn stop_wall_force_average(&mut self, id: WallId) -> Result<(), Error> {
        self.wall_mut(id)?.avg = None;
        Ok(())
    }

    /// The time-averaged force and torque on a wall since [`World::start_wall_force_average`]
    /// (an error if it was not started).
    pub fn wall_force_average(&self, id: WallId) -> Result<WallForceAverage, Error> {
        let a = self.wall(id)?.avg.ok_or_else(|| Error::InvalidParameter {
            field: format!("wall {}.force_average", id.0),
            value: 0.0,
            reason: "not started (World::start_wall_force_average)".into(),
        })?;
        let mean = |s: V3| {
            if a.duration_s > 0.0 {
                s / a.duration_s
            } else {
                V3::zeros()
            }
        };
        Ok(WallForceAverage {
            steps: a.steps,
            duration_s: a.duration_s,
            impulse_n_s: a.impulse,
            force_n: mean(a.impulse),
            torque_n_m: mean(a.angular_impulse),
        })
    }

    /// Adds the last step's wall forces to the running averages.
    fn accumulate_wall_averages(&mut self) {
        let dt = self.cfg.time_step_s;
        for w in self.walls.iter_mut() {
            if let Some(a) = &mut w.avg {
                a.impulse += w.force * dt;
                a.angular_impulse += w.torque * dt;
                a.duration_s += dt;
                a.steps += 1;
            }
        }
    }

    /// Forgets the tangential contact history (spring) of every particle with a wall:
    /// the next step's tangential springs against it start from zero, as for new contacts
    /// (e.g. after the geometry was replaced or moved by hand).
    pub fn reset_wall_contact_history(&mut self, id: WallId) -> Result<(), Error> {
        self.wall(id)?;
        for (h, &w) in self.wc.hist.iter_mut().zip(&self.wc.wall) {
            if w == id.0 {
                *h = V3::zeros();
            }
        }
        Ok(())
    }

    /// [`World::reset_wall_contact_history`] for all walls.
    pub fn reset_all_wall_contact_histories(&mut self) {
        self.wc.hist.iter_mut().for_each(|h| *h = V3::zeros());
    }

    // ----------------------------------------------------------------- discharge

    /// Adds a discharge region: particles (clumps: their centre of mass) entering the box
    /// are deleted and their mass counted.
    pub fn add_discharge_region(&mut self, min: V3, max: V3) -> DischargeId {
        self.discharges.push(Discharge {
            min,
            max,
            count: 0,
            mass_kg: 0.0,
        });
        DischargeId(self.discharges.len() - 1)
    }

    /// What left through a discharge region so far.
    pub fn discharged(&self, id: DischargeId) -> Result<Discharged, Error> {
        let d = self.discharges.get(id.0).ok_or(Error::InvalidParameter {
            field: "discharge id".into(),
            value: id.0 as f64,
            reason: "unknown".into(),
        })?;
        Ok(Discharged {
            count: d.count,
            mass_kg: d.mass_kg,
        })
    }

    // ----------------------------------------------------------------- access

    /// Number of spheres (clump members included).
    pub fn sphere_count(&self) -> usize {
        self.p.len()
    }

    /// Number of clump bodies.
    pub fn body_count(&self) -> usize {
        self.bodies.len()
    }

    /// Sphere centres \[m\] (storage order changes at re-sorting; use [`World::ids`]).
    pub fn positions(&self) -> &[V3] {
        &self.p.x
    }
    /// Sphere velocities \[m/s\].
    pub fn velocities(&self) -> &[V3] {
        &self.p.v
    }
    /// Sphere angular velocities \[rad/s\].
    pub fn angular_velocities(&self) -> &[V3] {
        &self.p.w
    }
    /// Contact forces on each sphere in the last step \[N\] (gravity excluded).
    pub fn forces(&self) -> &[V3] {
        &self.p.f
    }
    /// Contact torques on each sphere \[N m\].
    pub fn torques(&self) -> &[V3] {
        &self.p.t
    }
    /// Sphere radii \[m\].
    pub fn radii(&self) -> &[f64] {
        &self.p.r
    }
    /// Persistent sphere ids.
    pub fn ids(&self) -> &[u64] {
        &self.p.id
    }
    /// Material index of each sphere.
    pub fn material_indices(&self) -> &[u16] {
        &self.p.mat
    }
    /// Clump body id of each sphere (`None` for free spheres).
    pub fn body_of(&self, index: usize) -> Option<BodyId> {
        self.p
            .body
            .get(index)
            .and_then(|&b| (b != NO_BODY).then(|| BodyId(self.bodies[b as usize].id)))
    }

    /// Current storage index of a sphere id.
    pub fn index_of(&self, id: u64) -> Result<usize, Error> {
        self.p
            .id
            .iter()
            .position(|&x| x == id)
            .ok_or(Error::UnknownParticle(id))
    }

    /// Mass of a sphere (free) or of its clump \[kg\].
    pub fn mass_of(&self, index: usize) -> f64 {
        self.p.m.get(index).copied().unwrap_or(0.0)
    }

    /// Sets a free sphere's velocity and angular velocity (clump members: the body's).
    pub fn set_velocity(&mut self, id: u64, v: V3, w: V3) -> Result<(), Error> {
        let i = self.index_of(id)?;
        let b = self.p.body[i];
        if b == NO_BODY {
            self.p.v[i] = v;
            self.p.w[i] = w;
        } else {
            let body = &mut self.bodies[b as usize];
            body.v = v;
            let lb = body.q.inverse() * w;
            body.l = body.q * lb.component_mul(&body.inertia);
            body.w = w;
            self.update_members(b as usize);
        }
        Ok(())
    }

    /// Clump state: centre of mass \[m\], velocity \[m/s\], orientation, angular velocity
    /// \[rad/s\], mass \[kg\], principal inertia \[kg m²\].
    #[allow(clippy::type_complexity)]
    pub fn body_state(
        &self,
        id: BodyId,
    ) -> Result<(V3, V3, UnitQuaternion<f64>, V3, f64, V3), Error> {
        let b = self
            .bodies
            .iter()
            .find(|b| b.id == id.0)
            .ok_or(Error::UnknownParticle(id.0))?;
        Ok((b.x, b.v, b.q, b.w, b.mass, b.inertia))
    }

    /// Total particle mass in the world \[kg\].
    pub fn total_mass_kg(&self) -> f64 {
        let free: f64 = (0..self.p.len())
            .filter(|&i| self.p.body[i] == NO_BODY)
            .map(|i| self.p.m[i])
            .sum();
        free + self.bodies.iter().map(|b| b.mass).sum::<f64>()
    }

    /// Marks a sphere (or its whole clump) for deletion at the next step.
    pub fn remove_particle(&mut self, id: u64) -> Result<(), Error> {
        let i = self.index_of(id)?;
        self.mark_remove(i);
        self.need_rebuild = true;
        Ok(())
    }

    pub(crate) fn mark_remove(&mut self, i: usize) {
        if self.remove.len() < self.p.len() {
            self.remove.resize(self.p.len(), false);
        }
        let b = self.p.body[i];
        if b == NO_BODY {
            self.remove[i] = true;
        } else {
            for &k in &self.bodies[b as usize].members {
                self.remove[k as usize] = true;
            }
        }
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

    /// Clears the [`Timings`].
    pub fn reset_timings(&mut self) {
        self.timings = Timings::default();
    }

    /// Time spent per phase so far.
    pub fn timings(&self) -> Timings {
        self.timings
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

    /// Opening velocity Verlet half kick and drift: v += (F/m + g)·h, ω += τ/I·h,
    /// x += v·Δt; returns the largest squared displacement of a sphere since the last list
    /// rebuild (after the drift), and notes whether a free sphere left the domain or entered
    /// a discharge region (for the exit check). The closing half kick is fused into the
    /// force gather ([`World::compute_forces`]).
    fn drift(&mut self, h: f64) -> f64 {
        if let Some((maxd2, out)) = self.predrift.take() {
            // the free spheres were drifted by the last gather
            self.exit_scan = Some(out);
            return maxd2.max(self.kick_bodies(h, true));
        }
        let g = self.cfg.gravity_m_s2;
        let dt = self.cfg.time_step_s;
        let tp = self.thread_ranges(PHASE_GATHER);
        let p = &mut self.p;
        let have_ref = self.ref_x.len() == p.x.len();
        let refx = &self.ref_x;
        let (lo, hi) = (self.cfg.domain_min_m, self.cfg.domain_max_m);
        let discharges = &self.discharges;
        let parts: Vec<_> = par::split_at_offsets(&mut p.x, &tp)
            .into_iter()
            .zip(par::split_at_offsets(&mut p.v, &tp))
            .zip(par::split_at_offsets(&mut p.w, &tp))
            .collect();
        let (f, t, inv_m, inv_i) = (&p.f, &p.t, &p.inv_m, &p.inv_i);
        // per thread: (largest squared displacement, a free sphere outside the domain or in
        // a discharge region); plain loops over slices
        let res: Vec<(f64, bool)> = par::each_part(parts, |c, ((xc, vc), wc)| {
            let (i0, i1) = (tp[c], tp[c + 1]);
            let (fc, tc) = (&f[i0..i1], &t[i0..i1]);
            let (imc, iic) = (&inv_m[i0..i1], &inv_i[i0..i1]);
            let mut md2 = 0.0f64;
            let mut out = false;
            let rc = if have_ref { &refx[i0..i1] } else { &[] };
            for k in 0..xc.len() {
                let im = imc[k];
                if im > 0.0 {
                    let (v, w) = half_kick(vc[k], wc[k], fc[k], tc[k], im, iic[k] * h, g, h);
                    vc[k] = v;
                    wc[k] = w;
                    let (x, d2, o) = drift_one(xc[k], v, dt, rc.get(k), lo, hi);
                    xc[k] = x;
                    md2 = md2.max(d2);
                    out |= o;
                }
            }
            if !discharges.is_empty() {
                out |= (0..xc.len()).any(|k| {
                    imc[k] > 0.0
                        && discharges
                            .iter()
                            .any(|d| (0..3).all(|a| xc[k][a] >= d.min[a] && xc[k][a] <= d.max[a]))
                });
            }
            (md2, out)
        });
        let maxd2 = res.iter().map(|q| q.0).fold(0.0, f64::max);
        self.exit_scan = Some(res.iter().any(|q| q.1));
        maxd2.max(self.kick_bodies(h, true))
    }

    /// Half kick of the clump bodies (and their drift when `drift`), member spheres placed
    /// from their body; returns the largest squared member displacement since the last list
    /// rebuild (0 without drift).
    fn kick_bodies(&mut self, h: f64, drift: bool) -> f64 {
        use rayon::prelude::*;
        if self.bodies.is_empty() {
            return 0.0;
        }
        let g = self.cfg.gravity_m_s2;
        let dt = self.cfg.time_step_s;
        let have_ref = self.ref_x.len() == self.p.x.len();
        let bodies = &mut self.bodies;
        bodies.par_iter_mut().with_min_len(256).for_each(|b| {
            b.v += (b.f / b.mass + g) * h;
            b.l += b.t * h;
            b.w = b.omega_from_l();
            if drift {
                b.x += b.v * dt;
                let rot = UnitQuaternion::from_scaled_axis(b.w * dt);
                b.q = UnitQuaternion::new_normalize((rot * b.q).into_inner());
                b.w = b.omega_from_l();
            }
        });
        for k in 0..self.bodies.len() {
            self.update_members(k);
        }
        let mut maxd2 = 0.0f64;
        if drift && have_ref {
            for b in &self.bodies {
                for &m in &b.members {
                    let m = m as usize;
                    maxd2 = maxd2.max((self.p.x[m] - self.ref_x[m]).norm_squared());
                }
            }
        }
        maxd2
    }

    /// Sets member sphere positions and velocities from their body.
    pub(crate) fn update_members(&mut self, k: usize) {
        let b = &self.bodies[k];
        let t = &self.templates[b.template as usize];
        for (m, &i) in b.members.iter().enumerate() {
            let i = i as usize;
            let off = b.q * (t.offsets_m[m] * b.scale);
            self.p.x[i] = b.x + off;
            self.p.v[i] = b.v + b.w.cross(&off);
            self.p.w[i] = b.w;
        }
    }

    // ----------------------------------------------------------------- diagnostics

    /// Kinetic, gravitational and elastic energies.
    pub fn energy(&self) -> Energy {
        let g = self.cfg.gravity_m_s2;
        let mut e = Energy::default();
        for i in 0..self.p.len() {
            if self.p.body[i] == NO_BODY {
                let m = self.p.m[i];
                e.kinetic_translational_j += 0.5 * m * self.p.v[i].norm_squared();
                e.kinetic_rotational_j += 0.5 * self.p.w[i].norm_squared() / self.p.inv_i[i];
                e.potential_gravity_j -= m * g.dot(&self.p.x[i]);
            }
        }
        for b in &self.bodies {
            e.kinetic_translational_j += 0.5 * b.mass * b.v.norm_squared();
            e.kinetic_rotational_j += 0.5 * b.w.dot(&b.l);
            e.potential_gravity_j -= b.mass * g.dot(&b.x);
        }
        for k in 0..self.nl.i.len() {
            let (i, j) = (self.nl.i[k] as usize, self.nl.j[k] as usize);
            let d = (self.p.x[i] - self.p.x[j]).norm();
            let delta = self.p.r[i] + self.p.r[j] - d;
            if delta > 0.0 {
                let c = &self.pc[self.p.mat[i] as usize * self.nm + self.p.mat[j] as usize];
                let reff = self.p.r[i] * self.p.r[j] / (self.p.r[i] + self.p.r[j]);
                e.elastic_normal_j += hertz_energy(c, reff, delta);
                let st = c.c_st * (reff * delta).sqrt();
                e.elastic_tangential_j += 0.5 * st * self.nl.hist[k].norm_squared();
            }
        }
        for i in 0..self.p.len() {
            let r = self.p.r[i];
            for k in self.wc.start[i] as usize..self.wc.start[i + 1] as usize {
                if let Some((delta, _, _)) = self.wall_geometry(i, k) {
                    let w = &self.walls[self.wc.wall[k] as usize];
                    let c = &self.pc[self.p.mat[i] as usize * self.nm + w.material as usize];
                    if self.wc.fw[k] != V3::zeros() {
                        e.elastic_normal_j += hertz_energy(c, r, delta);
                        let st = c.c_st * (r * delta).sqrt();
                        e.elastic_tangential_j += 0.5 * st * self.wc.hist[k].norm_squared();
                    }
                }
            }
        }
        e
    }

    /// Contact statistics of the current state.
    pub fn contact_stats(&self) -> ContactStats {
        let mut s = self.stats;
        s.spheres = self.p.len();
        s.bodies = self.bodies.len();
        s.neighbor_pairs = self.nl.i.len();
        s.pair_contacts = 0;
        s.max_overlap_ratio = 0.0;
        for k in 0..self.nl.i.len() {
            let (i, j) = (self.nl.i[k] as usize, self.nl.j[k] as usize);
            let d = (self.p.x[i] - self.p.x[j]).norm();
            let delta = self.p.r[i] + self.p.r[j] - d;
            if delta > 0.0 {
                s.pair_contacts += 1;
                s.max_overlap_ratio = s
                    .max_overlap_ratio
                    .max(delta / self.p.r[i].min(self.p.r[j]));
            }
        }
        s.wall_contacts = self.wc.fw.iter().filter(|f| **f != V3::zeros()).count();
        s.coordination = if s.spheres > 0 {
            2.0 * s.pair_contacts as f64 / s.spheres as f64
        } else {
            0.0
        };
        s
    }

    /// Bytes of particle, neighbour and wall-contact storage per sphere (a measured
    /// figure, from the lengths and capacities of the arrays).
    pub fn memory_per_sphere_bytes(&self) -> f64 {
        let n = self.p.len().max(1) as f64;
        let v3 = std::mem::size_of::<V3>();
        let p = &self.p;
        let part = p.x.capacity() * v3 * 5
            + (p.r.capacity() + p.m.capacity() + p.inv_m.capacity() + p.inv_i.capacity()) * 8
            + p.mat.capacity() * 2
            + p.id.capacity() * 8
            + p.body.capacity() * 4
            + self.ref_x.capacity() * v3
            + self.remove.capacity();
        let nl = &self.nl;
        let pairs = (nl.i.capacity() + nl.j.capacity()) * 4
            + nl.hist.capacity() * v3
            + nl.stat.capacity() * std::mem::size_of::<PairStat>()
            + nl.out.capacity() * std::mem::size_of::<PairOut>()
            + nl.jout.0.capacity() * 8
            + nl.slot.capacity() * 4
            + nl.live.capacity()
            + self.touch.capacity() * 4
            + (nl.row_start.capacity() + nl.inc_start.capacity() + nl.inc.capacity()) * 4;
        let wc = &self.wc;
        let walls = (wc.start.capacity() + wc.wall.capacity() + wc.tri.capacity()) * 4
            + (wc.hist.capacity() + wc.fw.capacity() + wc.tw.capacity()) * v3;
        (part + pairs + walls) as f64 / n
    }

    // ----------------------------------------------------------------- checkpoint

    /// Serialises the complete state (particles, clumps, walls, contact history, neighbour
    /// lists, sources with their RNG state) so that a restarted run continues bit for bit.
    pub fn save_checkpoint(&self) -> Result<Vec<u8>, Error> {
        let mut out = CHECKPOINT_MAGIC.to_vec();
        let err = |e: bincode::Error| Error::Checkpoint(e.to_string());
        bincode::serialize_into(&mut out, self).map_err(err)?;
        let ext = CheckpointExt {
            wall_names: self.walls.iter().map(|w| w.name.clone()).collect(),
            wall_averages: self.walls.iter().map(|w| w.avg).collect(),
            flows: self.flows.clone(),
        };
        bincode::serialize_into(&mut out, &ext).map_err(err)?;
        Ok(out)
    }

    /// Restores a world written by [`World::save_checkpoint`] (single-threaded pool unless
    /// [`World::set_num_threads`] is called).
    pub fn load_checkpoint(bytes: &[u8]) -> Result<Self, Error> {
        if bytes.len() < 8
            || ![
                CHECKPOINT_MAGIC,
                CHECKPOINT_MAGIC_V3,
                CHECKPOINT_MAGIC_V2,
                CHECKPOINT_MAGIC_V1,
            ]
            .iter()
            .any(|m| &bytes[..8] == *m)
        {
            return Err(Error::Checkpoint(
                "not a dem checkpoint (bad magic or version)".into(),
            ));
        }
        let err = |e: bincode::Error| Error::Checkpoint(e.to_string());
        let mut rest = &bytes[8..];
        let mut w: World = bincode::deserialize_from(&mut rest).map_err(err)?;
        if &bytes[..8] == CHECKPOINT_MAGIC {
            let ext: CheckpointExt = bincode::deserialize_from(&mut rest).map_err(err)?;
            let nw = w.walls.len();
            if ext.wall_names.len() != nw || ext.wall_averages.len() != nw {
                return Err(Error::Checkpoint("inconsistent wall extension".into()));
            }
            for ((wall, name), avg) in w
                .walls
                .iter_mut()
                .zip(ext.wall_names)
                .zip(ext.wall_averages)
            {
                wall.name = name;
                wall.avg = avg;
            }
            w.flows = ext.flows;
        }
        let nl = &w.nl;
        let npairs = nl.j.len();
        let lists_ok = nl.inc.len() == npairs
            && nl.i.len() == npairs
            && nl.hist.len() == npairs
            && (nl.stat.is_empty() || nl.stat.len() == npairs)
            && nl.inc.iter().all(|&q| (q as usize) < npairs)
            && nl.inc_start.last().is_none_or(|&e| e as usize == npairs);
        if w.pc.len() != w.nm * w.nm || w.ref_x.len() != w.p.len() && w.forces_valid || !lists_ok {
            return Err(Error::Checkpoint("inconsistent checkpoint".into()));
        }
        Ok(w)
    }
}

/// Half kick of one free sphere: v + (f·m⁻¹ + g)·h and ω + t·ih with ih = I⁻¹·h, component by
/// component (the arithmetic of every kick, so the fused and the plain paths give the same bits).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn half_kick(v: V3, w: V3, f: V3, t: V3, im: f64, ih: f64, g: V3, h: f64) -> (V3, V3) {
    (
        V3::new(
            v.x + (f.x * im + g.x) * h,
            v.y + (f.y * im + g.y) * h,
            v.z + (f.z * im + g.z) * h,
        ),
        V3::new(w.x + t.x * ih, w.y + t.y * ih, w.z + t.z * ih),
    )
}

/// Drift of one sphere x + v·dt: the new position, its squared displacement from the
/// neighbour-list reference `r` (0 without one) and whether it left the box [lo, hi].
#[inline(always)]
pub(super) fn drift_one(x0: V3, v: V3, dt: f64, r: Option<&V3>, lo: V3, hi: V3) -> (V3, f64, bool) {
    let x = V3::new(x0.x + v.x * dt, x0.y + v.y * dt, x0.z + v.z * dt);
    let d2 = r.map_or(0.0, |r| {
        let (dx, dy, dz) = (x.x - r.x, x.y - r.y, x.z - r.z);
        dx * dx + dy * dy + dz * dz
    });
    // non-short-circuit: one predictable test per sphere
    let out = !((x.x >= lo.x)
        & (x.y >= lo.y)
        & (x.z >= lo.z)
        & (x.x <= hi.x)
        & (x.y <= hi.y)
        & (x.z <= hi.z));
    (x, d2, out)
}
