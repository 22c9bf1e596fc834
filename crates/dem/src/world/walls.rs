//! Walls of the world: their geometry and state, adding planes, cylinders, boxes and
//! meshes, prescribed motion and conveyor velocity, names, the force and torque the
//! particles exert on them and its time average, and resetting their contact history.

use nalgebra::{Unit, Vector3};
use serde::{Deserialize, Serialize};

use super::{WallId, World};
use crate::Error;
use crate::geometry::{Cylinder, MeshMotion, Plane, TriMesh};
use crate::material::MaterialId;

type V3 = Vector3<f64>;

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
    /// User name (checkpointed in the extension block, [`CheckpointExt`](super::checkpoint::CheckpointExt)).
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

impl World {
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
    pub(super) fn accumulate_wall_averages(&mut self) {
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
}
