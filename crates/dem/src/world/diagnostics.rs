//! Diagnostics of a world: energies, contact statistics, memory per sphere, phase
//! timings, and the time-step safety checks.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{NO_BODY, PairOut, PairStat, World, par};
use crate::contact::{hertz_contact_time_s, hertz_energy};

type V3 = Vector3<f64>;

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
    pub(super) fn add(&mut self, wall_s: f64, st: par::PartStats) {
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

impl World {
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

    /// Clears the [`Timings`].
    pub fn reset_timings(&mut self) {
        self.timings = Timings::default();
    }

    /// Time spent per phase so far.
    pub fn timings(&self) -> Timings {
        self.timings
    }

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
}
