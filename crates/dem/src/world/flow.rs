//! Mass-flow counters through a plane or a triangle mesh (LIGGGHTS `massflow/mesh`).
//!
//! Each step, after the drift, the straight path of every free sphere's centre and every
//! clump's centre of mass over the step, from x − v·Δt to x (v is the velocity of the drift),
//! is tested against the surface; a crossing is counted forward (along the normal) or
//! backward. Counting costs nothing without counters; with them it is one parallel scan per
//! step whose crossings are summed in storage order (the same bits for any thread count).

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{NO_BODY, World};
use crate::Error;
use crate::geometry::{Plane, TriMesh};

type V3 = Vector3<f64>;

/// Id of a flow counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct FlowCounterId(pub usize);

/// The surface a flow counter counts through.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum FlowSurface {
    /// An infinite plane; forward is along its normal.
    Plane(Plane),
    /// A triangle mesh (e.g. an outlet cross-section, need not be closed); forward is along
    /// each triangle's normal (b − a) × (c − a). A path through a shared edge may count on
    /// both triangles or on neither (a set of measure zero).
    Mesh(TriMesh),
}

/// Particles and mass that crossed a flow counter's surface so far.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct FlowCount {
    /// Crossings along the normal (particles or clumps).
    pub forward_count: u64,
    /// Their mass \[kg\].
    pub forward_mass_kg: f64,
    /// Crossings against the normal.
    pub backward_count: u64,
    /// Their mass \[kg\].
    pub backward_mass_kg: f64,
}

impl FlowCount {
    /// Net mass along the normal, forward − backward \[kg\].
    pub fn net_mass_kg(&self) -> f64 {
        self.forward_mass_kg - self.backward_mass_kg
    }

    /// Net crossings along the normal, forward − backward.
    pub fn net_count(&self) -> i64 {
        self.forward_count as i64 - self.backward_count as i64
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct FlowCounter {
    surface: FlowSurface,
    /// Mesh bounds (for a quick rejection of paths far from the mesh).
    lo: V3,
    hi: V3,
    count: FlowCount,
}

impl FlowCounter {
    /// +1 when the path a → b crosses forward, −1 backward, 0 if it does not cross.
    /// A point is on the forward side when its signed distance is > 0; a path crosses when
    /// its end points are on different sides, so consecutive steps (where one's end point is
    /// the next one's start) count each passage once.
    #[inline]
    fn crossing(&self, a: V3, b: V3) -> i8 {
        match &self.surface {
            FlowSurface::Plane(p) => {
                let (da, db) = (
                    p.normal.dot(&(a - p.point_m)),
                    p.normal.dot(&(b - p.point_m)),
                );
                side_change(da, db)
            }
            FlowSurface::Mesh(m) => {
                let (lo, hi) = (a.inf(&b), a.sup(&b));
                if (0..3).any(|k| hi[k] < self.lo[k] || lo[k] > self.hi[k]) {
                    return 0;
                }
                let mut c = 0i8;
                for t in &m.triangles {
                    let [p0, p1, p2] = t.map(|q| m.vertices[q as usize]);
                    let n = (p1 - p0).cross(&(p2 - p0));
                    let (da, db) = (n.dot(&(a - p0)), n.dot(&(b - p0)));
                    let s = side_change(da, db);
                    if s == 0 {
                        continue;
                    }
                    // where the path meets the triangle's plane, inside the triangle?
                    let x = a + (b - a) * (da / (da - db));
                    let inside = [(p0, p1), (p1, p2), (p2, p0)]
                        .iter()
                        .all(|(u, v)| (v - u).cross(&(x - u)).dot(&n) >= 0.0);
                    if inside {
                        c += s;
                    }
                }
                c.signum()
            }
        }
    }
}

#[inline]
fn side_change(da: f64, db: f64) -> i8 {
    match (da > 0.0, db > 0.0) {
        (false, true) => 1,
        (true, false) => -1,
        _ => 0,
    }
}

impl World {
    /// Adds a mass-flow counter through a plane or a mesh (LIGGGHTS `massflow/mesh`); it
    /// counts from the next step on, also inside [`World::run`]. Unlike LIGGGHTS' default
    /// `count once`, a particle that crosses back is counted backward, and again forward if
    /// it returns: [`FlowCount::net_mass_kg`] is the mass that went through.
    pub fn add_flow_counter(&mut self, surface: FlowSurface) -> Result<FlowCounterId, Error> {
        let (lo, hi) = match &surface {
            FlowSurface::Plane(p) => {
                if !(p.point_m.iter().all(|x| x.is_finite())
                    && p.normal.iter().all(|x| x.is_finite()))
                {
                    return Err(Error::InvalidParameter {
                        field: "flow counter plane".into(),
                        value: f64::NAN,
                        reason: "point and normal must be finite".into(),
                    });
                }
                (V3::repeat(f64::NEG_INFINITY), V3::repeat(f64::INFINITY))
            }
            FlowSurface::Mesh(m) => {
                if m.triangles.is_empty() {
                    return Err(Error::Mesh("flow counter mesh without triangles".into()));
                }
                m.bounds()
            }
        };
        self.flows.push(FlowCounter {
            surface,
            lo,
            hi,
            count: FlowCount::default(),
        });
        Ok(FlowCounterId(self.flows.len() - 1))
    }

    /// What crossed a flow counter's surface so far.
    pub fn flow_count(&self, id: FlowCounterId) -> Result<FlowCount, Error> {
        self.flows
            .get(id.0)
            .map(|f| f.count)
            .ok_or_else(|| unknown_counter(id))
    }

    /// Sets a flow counter's counts back to zero.
    pub fn reset_flow_count(&mut self, id: FlowCounterId) -> Result<(), Error> {
        let f = self
            .flows
            .get_mut(id.0)
            .ok_or_else(|| unknown_counter(id))?;
        f.count = FlowCount::default();
        Ok(())
    }

    /// Counts this step's crossings (after the drift, before deletions).
    pub(crate) fn count_flows(&mut self) {
        if self.flows.is_empty() {
            return;
        }
        let dt = self.cfg.time_step_s;
        let p = &self.p;
        let remove = &self.remove;
        let mut flows = std::mem::take(&mut self.flows);
        for fc in flows.iter_mut() {
            let f = &*fc;
            // crossings in storage order (an ordered collect: the same for any thread split)
            let hits: Vec<(usize, i8)> = (0..p.len())
                .into_par_iter()
                .with_min_len(4096)
                .filter_map(|i| {
                    if p.body[i] != NO_BODY || remove.get(i).copied().unwrap_or(false) {
                        return None;
                    }
                    let s = f.crossing(p.x[i] - p.v[i] * dt, p.x[i]);
                    (s != 0).then_some((i, s))
                })
                .collect();
            let mut c = fc.count;
            let mut add = |s: i8, m: f64| {
                if s > 0 {
                    c.forward_count += 1;
                    c.forward_mass_kg += m;
                } else {
                    c.backward_count += 1;
                    c.backward_mass_kg += m;
                }
            };
            for (i, s) in hits {
                add(s, p.m[i]);
            }
            for b in &self.bodies {
                if remove.get(b.members[0] as usize).copied().unwrap_or(false) {
                    continue;
                }
                let s = fc.crossing(b.x - b.v * dt, b.x);
                if s != 0 {
                    add(s, b.mass);
                }
            }
            fc.count = c;
        }
        self.flows = flows;
    }
}

fn unknown_counter(id: FlowCounterId) -> Error {
    Error::InvalidParameter {
        field: "flow counter id".into(),
        value: id.0 as f64,
        reason: "unknown".into(),
    }
}
