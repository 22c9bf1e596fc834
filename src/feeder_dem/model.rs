//! The feeder DEM model: the world built from the generated geometry, the lattice fill with
//! fine particles under coarse ones (seed 10.4), the overburden as servo-controlled lid
//! segments at the Roberts / AS 3774 pressure, a conveyor belt whose speed is set from
//! outside every macro step, and the per-part forces.

use dem::{
    DischargeId, Interaction, LibraryVariant, MaterialId, MaterialTable, MeshMotion, Vec3, WallId,
    World, WorldConfig,
};
use serde::{Deserialize, Serialize};

use super::FeederDemError;
use super::config::{DemSettings, Friction, Overburden};
use super::geometry::{FeederGeometry, Part, generate, lid_mesh};

/// Roberts / AS 3774 plane-flow vertical pressure at any width of the converging hopper
/// (seed 8.4.2): with h = B/(2 tan α) the distance from the virtual apex,
/// `pv(B) = kFm·{γ·h/(j−1) + [ps − γ·hD/(j−1)]·(h/hD)^j}`, hD = D/(2 tan α).
/// At B = BF this is the seed's pvod.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobertsPressure {
    /// kFm.
    pub kfm: f64,
    /// j.
    pub j: f64,
    /// Surcharge pressure ps \[Pa\].
    pub ps_pa: f64,
    /// γ \[N/m³\].
    pub gamma_n_m3: f64,
    /// D \[m\].
    pub d_m: f64,
    /// tan α.
    pub tan_alpha: f64,
}

impl RobertsPressure {
    /// From the Method 2 intermediates.
    pub fn from_method2(
        m: &crate::calc::Method2,
        hopper: &crate::scenario::Hopper,
        gamma: f64,
    ) -> Self {
        Self {
            kfm: m.kfm,
            j: m.j,
            ps_pa: m.surcharge_pressure_pa,
            gamma_n_m3: gamma,
            d_m: hopper.diameter_m,
            tan_alpha: hopper.half_angle_rad.tan(),
        }
    }

    /// Vertical pressure where the hopper is `width_m` wide \[Pa\].
    pub fn pressure_pa(&self, width_m: f64) -> f64 {
        let h = width_m / (2.0 * self.tan_alpha);
        let hd = self.d_m / (2.0 * self.tan_alpha);
        let g = self.gamma_n_m3;
        self.kfm
            * (g * h / (self.j - 1.0)
                + (self.ps_pa - g * hd / (self.j - 1.0)) * (h / hd).powf(self.j))
    }
}

/// Ids of the walls and regions in the world.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Layout {
    /// (part, wall) pairs.
    pub parts: Vec<(Part, WallId)>,
    /// Lid segments: (wall, x0, x1).
    pub lids: Vec<(WallId, f64, f64)>,
    /// Discharge region.
    pub discharge: DischargeId,
    /// Material ids (coal, steel, rubber).
    pub coal: MaterialId,
    /// Steel.
    pub steel: MaterialId,
    /// Rubber.
    pub rubber: MaterialId,
}

/// One output sample (forces are averages over the steps since the previous sample).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Sample {
    /// Simulated time \[s\].
    pub t_s: f64,
    /// Belt speed \[m/s\].
    pub belt_speed_m_s: f64,
    /// Horizontal shear force of the material on the belt, resisting the belt motion
    /// (−Fx on the belt) \[N\].
    pub shear_belt_n: f64,
    /// Force along +x of the material on the skirt plates \[N\].
    pub fx_skirts_n: f64,
    /// Force along +x on the hopper liners \[N\].
    pub fx_hopper_n: f64,
    /// Force along +x on the front gate \[N\].
    pub fx_gate_n: f64,
    /// Vertical load of the material on the belt \[N\].
    pub fz_belt_n: f64,
    /// Belt power = shear × speed \[W\].
    pub belt_power_w: f64,
    /// Mean pressure applied by the lid segments \[Pa\].
    pub lid_pressure_pa: f64,
    /// Mean target pressure of the lid segments \[Pa\].
    pub lid_target_pa: f64,
    /// Lowest lid segment height \[m\].
    pub lid_min_z_m: f64,
    /// Mass discharged so far \[kg\].
    pub discharged_kg: f64,
    /// Bed height just downstream of the gate (90th percentile of particle tops) \[m\].
    pub bed_height_m: f64,
    /// Spheres in the world.
    pub particles: usize,
}

/// Servo lid speed per unit relative force error \[m/s\] (see [`FeederDem::advance`]).
pub const LID_SERVO_SPEED_M_S: f64 = 0.3;
/// Lid segment length target \[m\] (8 segments on an 8.72 m hopper): the drawdown is not
/// uniform along the hopper, so each segment keeps its own pressure.
pub const LID_SEGMENT_M: f64 = 1.1;

/// The feeder DEM model.
#[derive(Debug)]
pub struct FeederDem {
    /// The DEM world.
    pub world: World,
    /// The geometry it was built from.
    pub geometry: FeederGeometry,
    /// Settings.
    pub settings: DemSettings,
    /// Wall ids.
    pub layout: Layout,
    /// Overburden pressure law (`None`: no lid).
    pub overburden: Option<RobertsPressure>,
    /// Mass inserted \[kg\].
    pub inserted_kg: f64,
    /// Particles inserted.
    pub inserted_count: usize,
    belt_speed_m_s: f64,
    acc: Acc,
}

#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    n: u64,
    f: [Vec3; 4],
    lid_f: f64,
}

/// The material table: coal, steel, rubber of SPEC §6 Tables 14–15 (G 1e6 for coal and
/// rubber, e 0.6 / 0.22 / 0.27) with the given friction coefficients.
pub fn materials(fr: &Friction) -> Result<(MaterialTable, [MaterialId; 3]), dem::Error> {
    let (mut t, ids) =
        MaterialTable::seed_library(LibraryVariant::Optimised, fr.mu_s_coal_coal, fr.mu_r)?;
    t.set_interaction(
        ids.coal,
        ids.coal,
        Interaction::new(0.6, fr.mu_s_coal_coal, fr.mu_r),
    )?;
    t.set_interaction(
        ids.coal,
        ids.steel,
        Interaction::new(0.22, fr.mu_s_coal_steel, fr.mu_r),
    )?;
    t.set_interaction(
        ids.coal,
        ids.rubber,
        Interaction::new(0.27, fr.mu_s_coal_rubber, fr.mu_r),
    )?;
    Ok((t, [ids.coal, ids.steel, ids.rubber]))
}

impl FeederDem {
    /// Builds the world (walls, discharge region, lid segments) and fills it. `overburden`
    /// is the pressure law for the lid (ignored when the settings say "none").
    pub fn new(
        settings: &DemSettings,
        overburden: Option<RobertsPressure>,
    ) -> Result<Self, FeederDemError> {
        let geometry = generate(settings)?;
        let (table, [coal, steel, rubber]) = materials(&settings.friction)?;
        let r_min = settings.fine_radius_m * (1.0 - settings.radius_spread);
        let tr = table.material(coal)?.rayleigh_time_s(r_min);
        let dt = settings.time_step_fraction * tr;
        let g = &geometry;
        let ymax = g.belt_half_width_m + 0.5;
        let cfg = WorldConfig::new(
            Vec3::new(-0.5, -ymax, -1.0),
            Vec3::new(g.x_discharge_m + 1.0, ymax, g.z_wall_top_m + 0.5),
            dt,
        );
        let mut world = World::new(cfg, table)?;
        world.set_num_threads(settings.threads)?;
        let mut parts = vec![];
        for (p, m) in &g.meshes {
            let mat = if *p == Part::Belt { rubber } else { steel };
            parts.push((*p, world.add_mesh(m.clone(), mat)?));
        }
        let discharge = world.add_discharge_region(
            Vec3::new(g.x_discharge_m, -ymax - 1.0, -2.0),
            Vec3::new(g.x_discharge_m + 3.0, ymax + 1.0, g.z_wall_top_m + 2.0),
        );
        let overburden = match settings.overburden {
            Overburden::None => None,
            _ => overburden,
        };
        let mut lids = vec![];
        if overburden.is_some() {
            let n = (g.hopper_length_m() / LID_SEGMENT_M).round().max(1.0) as usize;
            let l = g.hopper_length_m() / n as f64;
            for k in 0..n {
                let (xa, xb) = (g.x_back_m + k as f64 * l, g.x_back_m + (k + 1) as f64 * l);
                let m = lid_mesh(g, xa + 0.005, xb - 0.005, g.z_wall_top_m + 0.01)?;
                lids.push((world.add_mesh(m, steel)?, xa, xb));
            }
        }
        let mut s = Self {
            world,
            geometry,
            settings: settings.clone(),
            layout: Layout {
                parts,
                lids,
                discharge,
                coal,
                steel,
                rubber,
            },
            overburden,
            inserted_kg: 0.0,
            inserted_count: 0,
            belt_speed_m_s: 0.0,
            acc: Acc::default(),
        };
        s.lattice_fill()?;
        Ok(s)
    }

    /// Fills the hopper slice on a jittered cubic lattice (≈ 52 % solids, settles to ≈ 58 %):
    /// fine particles up to `fine_layer_m` above the highest side edge, coarse above.
    fn lattice_fill(&mut self) -> Result<(), FeederDemError> {
        let g = self.geometry.clone();
        let s = &self.settings;
        let z_fine = g.h0_m.max(g.h1_m) + s.fine_layer_m;
        let mut rng = Lcg(0x9e37_79b9_7f4a_7c15);
        let layers = [
            (s.fine_radius_m, 0.0, z_fine),
            (s.coarse_radius_m, z_fine, g.z_wall_top_m),
        ];
        for (r_nom, z_lo, z_hi) in layers {
            let d = 2.0 * r_nom * 1.03;
            let nx = ((g.hopper_length_m()) / d).floor() as i64;
            let ny = ((2.0
                * g.hopper_half_width_m(g.z_wall_top_m)
                    .max(g.skirt_half_width_m))
                / d)
                .floor() as i64;
            let nz = ((z_hi - z_lo) / d).floor() as i64;
            let y0 = -0.5 * ny as f64 * d;
            for k in 0..nz.max(0) {
                for j in 0..=ny {
                    for i in 0..nx.max(0) {
                        let p = Vec3::new(
                            g.x_back_m + (i as f64 + 0.5) * d + rng.jitter(0.01 * r_nom),
                            y0 + j as f64 * d + rng.jitter(0.01 * r_nom),
                            z_lo + (k as f64 + 0.5) * d,
                        );
                        if !g.inside_hopper(p, r_nom + 0.005) {
                            continue;
                        }
                        let r = r_nom * (1.0 - s.radius_spread * rng.unit());
                        let id = self.world.add_sphere(
                            p,
                            Vec3::zeros(),
                            Vec3::zeros(),
                            r,
                            self.layout.coal,
                        )?;
                        let idx = self.world.index_of(id)?;
                        self.inserted_kg += self.world.mass_of(idx);
                        self.inserted_count += 1;
                    }
                }
            }
        }
        Ok(())
    }

    /// Wall id of a part.
    pub fn wall(&self, part: Part) -> WallId {
        self.layout
            .parts
            .iter()
            .find(|(p, _)| *p == part)
            .map(|(_, w)| *w)
            .expect("every part has a wall")
    }

    /// Sets the belt (conveyor surface) speed \[m/s\]; takes effect at the next step. The
    /// co-simulation calls this every macro step with the drive's belt speed.
    pub fn set_belt_speed(&mut self, v_m_s: f64) -> Result<(), FeederDemError> {
        self.world
            .set_conveyor_velocity(self.wall(Part::Belt), Vec3::new(v_m_s, 0.0, 0.0))?;
        self.belt_speed_m_s = v_m_s;
        Ok(())
    }

    /// Current belt speed \[m/s\].
    pub fn belt_speed_m_s(&self) -> f64 {
        self.belt_speed_m_s
    }

    /// DEM time step \[s\].
    pub fn time_step_s(&self) -> f64 {
        self.world.time_step_s()
    }

    /// Simulated time \[s\].
    pub fn time_s(&self) -> f64 {
        self.world.time_s()
    }

    /// Lid segment heights \[m\].
    pub fn lid_heights_m(&self) -> Vec<f64> {
        self.layout
            .lids
            .iter()
            .map(|(w, _, _)| match self.world.wall_shape(*w) {
                Ok(dem::WallShape::Mesh(m)) => {
                    m.vertices.iter().map(|v| v.z).sum::<f64>() / m.vertices.len() as f64
                }
                _ => f64::NAN,
            })
            .collect()
    }

    /// Target force of each lid segment at its current height \[N\] (pressure × hopper
    /// cross-section under the segment).
    fn lid_targets_n(&self, z: &[f64]) -> Vec<(f64, f64)> {
        let g = &self.geometry;
        let f = self.settings.overburden_factor;
        self.layout
            .lids
            .iter()
            .zip(z)
            .map(|((_, xa, xb), &z)| {
                let w = 2.0 * g.hopper_half_width_m(z);
                let p = self.overburden.map(|o| o.pressure_pa(w) * f).unwrap_or(0.0);
                (p, p * (xb - xa) * w)
            })
            .collect()
    }

    /// Servo: each lid segment moves down while the material pushes it with less than its
    /// target force and up while more, at `LID_SERVO_SPEED_M_S × relative error` (clamped).
    fn servo_lids(&mut self) -> Result<(), FeederDemError> {
        if self.layout.lids.is_empty() {
            return Ok(());
        }
        let z = self.lid_heights_m();
        let targets = self.lid_targets_n(&z);
        for (k, (w, _, _)) in self.layout.lids.clone().iter().enumerate() {
            let f = self.world.wall_force(*w)?.z;
            let tgt = targets[k].1.max(1.0);
            let e = ((tgt - f) / tgt).clamp(-1.0, 1.0);
            let mut vz = -LID_SERVO_SPEED_M_S * e;
            // never push the lid below the hopper outlet
            if z[k] < self.geometry.h0_m.max(self.geometry.h1_m) + 2.0 * self.settings.fine_radius_m
                && vz < 0.0
            {
                vz = 0.0;
            }
            self.world.set_wall_motion(
                *w,
                MeshMotion {
                    velocity_m_s: Vec3::new(0.0, 0.0, vz),
                    ..Default::default()
                },
            )?;
        }
        Ok(())
    }

    /// Runs whole steps covering `dt_s` (at least one), servoing the lids every step, and
    /// accumulating the wall forces for [`FeederDem::take_sample`].
    pub fn advance(&mut self, dt_s: f64) -> Result<(), FeederDemError> {
        let n = ((dt_s / self.world.time_step_s()).round() as u64).max(1);
        let walls: Vec<WallId> = Part::ALL.iter().map(|p| self.wall(*p)).collect();
        for _ in 0..n {
            self.servo_lids()?;
            self.world.step();
            for (k, w) in walls.iter().enumerate() {
                self.acc.f[k] += self.world.wall_force(*w)?;
            }
            let mut lf = 0.0;
            for (w, _, _) in &self.layout.lids {
                lf += self.world.wall_force(*w)?.z;
            }
            self.acc.lid_f += lf;
            self.acc.n += 1;
        }
        Ok(())
    }

    /// The sample averaged since the last call (or the instantaneous one if no step ran).
    pub fn take_sample(&mut self) -> Result<Sample, FeederDemError> {
        let n = self.acc.n.max(1) as f64;
        let mut f = [Vec3::zeros(); 4];
        if self.acc.n == 0 {
            for (k, p) in Part::ALL.iter().enumerate() {
                f[k] = self.world.wall_force(self.wall(*p))?;
            }
        } else {
            for (k, item) in f.iter_mut().enumerate() {
                *item = self.acc.f[k] / n;
            }
        }
        let z = self.lid_heights_m();
        let targets = self.lid_targets_n(&z);
        let area: f64 = self
            .layout
            .lids
            .iter()
            .zip(&z)
            .map(|((_, xa, xb), &z)| (xb - xa) * 2.0 * self.geometry.hopper_half_width_m(z))
            .sum();
        let lid_f = if self.acc.n == 0 {
            0.0
        } else {
            self.acc.lid_f / n
        };
        let target_f: f64 = targets.iter().map(|t| t.1).sum();
        self.acc = Acc::default();
        let shear = -f[0].x;
        Ok(Sample {
            t_s: self.world.time_s(),
            belt_speed_m_s: self.belt_speed_m_s,
            shear_belt_n: shear,
            fx_skirts_n: f[1].x,
            fx_hopper_n: f[2].x,
            fx_gate_n: f[3].x,
            fz_belt_n: -f[0].z,
            belt_power_w: shear * self.belt_speed_m_s,
            lid_pressure_pa: if area > 0.0 { lid_f / area } else { 0.0 },
            lid_target_pa: if area > 0.0 { target_f / area } else { 0.0 },
            lid_min_z_m: z.iter().copied().fold(f64::NAN, f64::min),
            discharged_kg: self.world.discharged(self.layout.discharge)?.mass_kg,
            bed_height_m: self.bed_height_m(),
            particles: self.world.sphere_count(),
        })
    }

    /// 90th percentile of particle tops (z + r) in the 0.5 m of belt starting 0.3 m past the
    /// gate \[m\] (0 when empty).
    pub fn bed_height_m(&self) -> f64 {
        let xa = self.geometry.x_front_m + 0.3;
        let mut tops: Vec<f64> = self
            .world
            .positions()
            .iter()
            .zip(self.world.radii())
            .filter(|(p, _)| p.x > xa && p.x < xa + 0.5)
            .map(|(p, r)| p.z + r)
            .collect();
        if tops.is_empty() {
            return 0.0;
        }
        tops.sort_by(|a, b| a.total_cmp(b));
        tops[((tops.len() - 1) as f64 * 0.9) as usize]
    }

    /// Mass in the world, discharged and lost (left the domain) \[kg\].
    pub fn mass_balance_kg(&self) -> Result<(f64, f64, f64), FeederDemError> {
        Ok((
            self.world.total_mass_kg(),
            self.world.discharged(self.layout.discharge)?.mass_kg,
            self.world.contact_stats().lost_mass_kg,
        ))
    }

    /// Replaces the friction coefficients (calibration: same fill, other μ).
    pub fn set_friction(&mut self, fr: &Friction) -> Result<(), FeederDemError> {
        let (t, _) = materials(fr)?;
        self.world.set_materials(t)?;
        self.settings.friction = *fr;
        Ok(())
    }

    /// Serialises the world and the model state (checkpoint for the cached fill).
    pub fn save(&self) -> Result<Vec<u8>, FeederDemError> {
        let meta = serde_json::to_vec(&CkptMeta {
            layout: self.layout.clone(),
            inserted_kg: self.inserted_kg,
            inserted_count: self.inserted_count,
            belt_speed_m_s: self.belt_speed_m_s,
        })
        .map_err(|e| FeederDemError::Checkpoint(e.to_string()))?;
        let mut out = (meta.len() as u64).to_le_bytes().to_vec();
        out.extend_from_slice(&meta);
        out.extend_from_slice(&self.world.save_checkpoint()?);
        Ok(out)
    }

    /// Restores a model saved by [`FeederDem::save`] for the same settings.
    pub fn load(
        bytes: &[u8],
        settings: &DemSettings,
        overburden: Option<RobertsPressure>,
    ) -> Result<Self, FeederDemError> {
        let bad = |m: &str| FeederDemError::Checkpoint(m.to_string());
        if bytes.len() < 8 {
            return Err(bad("truncated checkpoint"));
        }
        let n = u64::from_le_bytes(bytes[..8].try_into().map_err(|_| bad("truncated"))?) as usize;
        if bytes.len() < 8 + n {
            return Err(bad("truncated checkpoint"));
        }
        let meta: CkptMeta =
            serde_json::from_slice(&bytes[8..8 + n]).map_err(|e| bad(&e.to_string()))?;
        let mut world = World::load_checkpoint(&bytes[8 + n..])?;
        world.set_num_threads(settings.threads)?;
        let overburden = match settings.overburden {
            Overburden::None => None,
            _ => overburden,
        };
        Ok(Self {
            world,
            geometry: generate(settings)?,
            settings: settings.clone(),
            layout: meta.layout,
            overburden,
            inserted_kg: meta.inserted_kg,
            inserted_count: meta.inserted_count,
            belt_speed_m_s: meta.belt_speed_m_s,
            acc: Acc::default(),
        })
    }
}

#[derive(Serialize, Deserialize)]
struct CkptMeta {
    layout: Layout,
    inserted_kg: f64,
    inserted_count: usize,
    belt_speed_m_s: f64,
}

/// Small deterministic generator for the lattice jitter (no dependency on rand's API).
struct Lcg(u64);

impl Lcg {
    fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn jitter(&mut self, a: f64) -> f64 {
        a * (2.0 * self.unit() - 1.0)
    }
}
