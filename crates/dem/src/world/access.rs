//! Access to the particles and clump bodies (state arrays, lookup, velocities, mass),
//! removing particles, and discharge regions.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::{BodyId, Discharge, DischargeId, NO_BODY, World};
use crate::Error;

type V3 = Vector3<f64>;

/// Mass and count that left through a discharge region.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Discharged {
    /// Particles (bodies) removed.
    pub count: u64,
    /// Mass removed \[kg\].
    pub mass_kg: f64,
}

impl World {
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
}
