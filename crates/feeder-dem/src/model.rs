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
pub use super::fine_shape::{FineShape, coal_clump};
use super::geometry::{FeederGeometry, Part, generate, lid_mesh};

mod checkpoint;
mod fill;
mod servo;

use fill::TopUp;
pub use fill::top_up;
pub(crate) use fill::{Lcg, shoemake_rotation};
use servo::update_due;
pub use servo::{
    GAIN_BOUNDS, GAIN_EXPONENT, GAIN_UPDATE_S, LID_SEGMENT_M, gain_update_allowed,
    outlet_servo_saturated, outlet_servo_warning,
};

/// Roberts / AS 3774 plane-flow vertical pressure at any width of the converging hopper
/// (seed 8.4.2): with h = B/(2 tan α) the distance from the virtual apex,
/// `pv(B) = kFm·{γ·h/(j−1) + [ps − γ·hD/(j−1)]·(h/hD)^j}`, hD = D/(2 tan α).
/// At B = BF (the seed's front width) this is the seed's pvod; the DEM's outlet servo takes
/// it at its own outlet width wo ([`FeederDem::outlet_target_n`]).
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
        m: &feeder_model::calc::Method2,
        hopper: &feeder_model::scenario::Hopper,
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
    /// Weight of the material downstream of the front gate (carried by the belt there) \[N\].
    pub w_downstream_n: f64,
    /// Weight of the material under the hopper below the outlet (ledge) plane z < h(x) \[N\].
    pub w_below_outlet_n: f64,
    /// Vertical force transmitted through the outlet plane onto the material below it:
    /// `fz_belt − w_downstream − w_below_outlet` \[N\] (skirt and ledge friction neglected).
    /// The analytic methods call this Vf = pvod·BF·Lh (the servo's target is pv(wo)·wo·Lh).
    pub outlet_load_n: f64,
    /// Overburden gain: lid pressure = gain × factor × Roberts pv(lid width) (1 for
    /// `overburden_at = "lid"`; servoed to Vf through the outlet for `"outlet"`).
    pub lid_gain: f64,
    /// Mass resupplied from above so far (`[dem] resupply`) \[kg\].
    pub resupplied_kg: f64,
}

/// Servo lid speed per unit relative force error \[m/s\] (see [`FeederDem::advance`]).
pub const LID_SERVO_SPEED_M_S: f64 = 0.3;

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
    /// Mass inserted by the resupply from above during the belt run \[kg\] (part of
    /// `inserted_kg`).
    pub resupplied_kg: f64,
    /// Lid segment heights when the belt first moved (the resupply's reference) \[m\].
    lid_home_z: Option<Vec<f64>>,
    /// Mass inserted by the top-up in the fill (`[dem] fill_top_up`) \[kg\] (part of
    /// `inserted_kg`).
    pub topped_up_kg: f64,
    top_up: TopUp,
    belt_speed_m_s: f64,
    lid_gain: f64,
    acc: Acc,
    gain_acc: (u64, f64),
    resupply_steps: u64,
}

/// Wall forces summed since the last [`FeederDem::take_sample`].
#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    n: u64,
    f: [Vec3; 4],
    lid_f: f64,
}

/// Translational kinetic energy over N·m̄·g·r̄ (N spheres, m̄ and r̄ their means): ≈ 0 for a
/// bed at rest, ≈ 1 for spheres moving at √(2·g·r̄).
pub fn ke_ratio(w: &World) -> f64 {
    let n = w.sphere_count();
    if n == 0 {
        return 0.0;
    }
    let mut ke = 0.0;
    let mut m_sum = 0.0;
    for (i, v) in w.velocities().iter().enumerate() {
        let m = w.mass_of(i);
        ke += 0.5 * m * v.norm_squared();
        m_sum += m;
    }
    let r_mean = w.radii().iter().sum::<f64>() / n as f64;
    ke / (m_sum * 9.81 * r_mean)
}

/// Mass of each sphere's share of its particle \[kg\]: a free sphere's mass, or the clump
/// mass divided by its member count (so sums over spheres count every clump once).
pub fn sphere_mass_shares(w: &World) -> Vec<f64> {
    let n = w.sphere_count();
    let mut out: Vec<f64> = (0..n).map(|i| w.mass_of(i)).collect();
    if w.body_count() == 0 {
        return out;
    }
    let mut count: std::collections::HashMap<u64, u32> = std::collections::HashMap::new();
    let bodies: Vec<Option<u64>> = (0..n).map(|i| w.body_of(i).map(|b| b.0)).collect();
    for b in bodies.iter().flatten() {
        *count.entry(*b).or_default() += 1;
    }
    for (i, b) in bodies.iter().enumerate() {
        if let Some(b) = b {
            out[i] /= f64::from(count[b]);
        }
    }
    out
}

/// The material table: coal, steel, rubber of reference-data §6 Tables 14–15 (the seed's optimised
/// G 1e6 for rubber; coal at `coal_shear_modulus_pa`, the seed's 1e6 by default;
/// e 0.6 / 0.22 / 0.27) with the given friction coefficients; the coal's particle density
/// is `coal_density_kg_m3` (the data sheet's [`super::COAL_PARTICLE_DENSITY_KG_M3`] unless
/// `[dem] particle_density_kg_m3` states another); `cohesion_j_m3` is the linear cohesion
/// k of the coal–coal pairs (`[dem] cohesion_energy_density_j_m3`, 0 = none; the walls none).
pub fn materials(
    fr: &Friction,
    coal_shear_modulus_pa: f64,
    coal_density_kg_m3: f64,
    cohesion_j_m3: f64,
) -> Result<(MaterialTable, [MaterialId; 3]), dem::Error> {
    let (lib, _) =
        MaterialTable::seed_library(LibraryVariant::Optimised, fr.mu_s_coal_coal, fr.mu_r)?;
    // the seed's library, with the coal at the scenario's stiffness and particle density
    let m = lib.materials();
    let mut coal = m[0].clone();
    coal.shear_modulus_pa = coal_shear_modulus_pa;
    coal.density_kg_m3 = coal_density_kg_m3;
    let mut t = MaterialTable::new();
    let ids = dem::LibraryIds {
        coal: t.add_material(coal)?,
        steel: t.add_material(m[1].clone())?,
        rubber: t.add_material(m[2].clone())?,
    };
    let i = |e| Interaction::new(e, fr.mu_s_coal_coal, fr.mu_r);
    t.set_interaction(ids.steel, ids.steel, i(0.5))?;
    t.set_interaction(ids.steel, ids.rubber, i(0.5))?;
    t.set_interaction(ids.rubber, ids.rubber, i(0.5))?;
    t.set_interaction(
        ids.coal,
        ids.coal,
        Interaction::new(0.6, fr.mu_s_coal_coal, fr.mu_r).with_cohesion(cohesion_j_m3),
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
        let (table, [coal, steel, rubber]) = materials(
            &settings.friction,
            settings.coal_shear_modulus_pa,
            settings.coal_density_kg_m3(),
            settings.cohesion_energy_density_j_m3,
        )?;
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
            resupplied_kg: 0.0,
            lid_home_z: None,
            topped_up_kg: 0.0,
            top_up: TopUp {
                done: !settings.fill_top_up,
                ..TopUp::default()
            },
            belt_speed_m_s: 0.0,
            lid_gain: 1.0,
            acc: Acc::default(),
            gain_acc: (0, 0.0),
            resupply_steps: 0,
        };
        s.lattice_fill(0)?;
        Ok(s)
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
        if v_m_s != 0.0 && self.lid_home_z.is_none() && !self.layout.lids.is_empty() {
            self.lid_home_z = Some(self.lid_heights_m());
        }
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
            if self.settings.overburden_at_outlet && self.overburden.is_some() {
                self.gain_acc.0 += 1;
                self.gain_acc.1 += -self.world.wall_force(walls[0])?.z;
                if self.gain_acc.0 as f64 * self.world.time_step_s() >= GAIN_UPDATE_S {
                    self.update_gain()?;
                }
            }
            if self.settings.resupply
                && update_due(&mut self.resupply_steps, self.world.time_step_s())
            {
                self.resupply()?;
            }
            if !self.top_up.done {
                self.top_up_step()?;
            }
        }
        Ok(())
    }

    /// Weight of the material downstream of the gate and below the outlet plane under the
    /// hopper \[N\].
    pub fn weight_split_n(&self) -> (f64, f64) {
        let g = &self.geometry;
        let m = sphere_mass_shares(&self.world);
        let (mut down, mut below) = (0.0, 0.0);
        for (p, mi) in self.world.positions().iter().zip(&m) {
            if p.x > g.x_front_m {
                down += mi;
            } else if p.x >= g.x_back_m && p.z < g.side_height_at(p.x) {
                below += mi;
            }
        }
        (down * 9.81, below * 9.81)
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
            // instantaneous (e.g. right after a checkpoint restored the contact forces)
            let mut lf = 0.0;
            for (w, _, _) in &self.layout.lids {
                lf += self.world.wall_force(*w)?.z;
            }
            lf
        } else {
            self.acc.lid_f / n
        };
        let target_f: f64 = targets.iter().map(|t| t.1).sum();
        self.acc = Acc::default();
        let shear = -f[0].x;
        let (w_down, w_below) = self.weight_split_n();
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
            w_downstream_n: w_down,
            w_below_outlet_n: w_below,
            outlet_load_n: -f[0].z - w_down - w_below,
            lid_gain: self.lid_gain,
            resupplied_kg: self.resupplied_kg,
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
        let (t, _) = materials(
            fr,
            self.settings.coal_shear_modulus_pa,
            self.settings.coal_density_kg_m3(),
            self.settings.cohesion_energy_density_j_m3,
        )?;
        self.world.set_materials(t)?;
        self.settings.friction = *fr;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fine_shapes_have_the_stated_size_volume_and_symmetry() {
        let r = 0.05;
        for shape in FineShape::ALL {
            assert_eq!(FineShape::from_key(shape.key()), Some(shape));
            let t = shape.template(r).unwrap();
            assert_eq!(t.radii_m.len(), shape.spheres());
            // about the voxel-integrated centre of mass: within 0.1 % of R of the exact one
            assert!(
                (t.bounding_radius_m() - shape.bounding_factor() * r).abs() < 1e-3 * r,
                "{shape:?}: bounding radius {} vs {} R",
                t.bounding_radius_m() / r,
                shape.bounding_factor()
            );
        }
        assert_eq!(FineShape::from_key("clump"), None);
        let unit = |v: f64| v / r.powi(3);
        // rod: three unit spheres 1 apart; neighbours overlap in a lens of
        // π(4 + d)(2 − d)²/12 = 5π/12, the end spheres touch: V = 4π − 10π/12
        let rod = FineShape::RodClumps.template(r).unwrap();
        let v_rod = 4.0 * std::f64::consts::PI - 10.0 * std::f64::consts::PI / 12.0;
        assert!(
            (unit(rod.volume_m3) / v_rod - 1.0).abs() < 5e-3,
            "{}",
            unit(rod.volume_m3)
        );
        // the tetrahedral clump is isotropic (cubic symmetry): three equal principal moments
        let tet = FineShape::TetraClumps.template(r).unwrap();
        let i = tet.inertia_per_density_m5;
        assert!((i.max() / i.min() - 1.0) < 1e-2, "{i:?}");
        // and its union lies between one sphere and four (centres 1.22 R apart overlap)
        let v = unit(tet.volume_m3) / (4.0 / 3.0 * std::f64::consts::PI);
        assert!(v > 1.5 && v < 4.0, "{v}");
        // the rod's long axis carries the least inertia: ≈ 0.4 m R² against ≈ 1.07 m R² across
        let i = rod.inertia_per_density_m5;
        assert!(i.min() < 0.5 * i.max(), "{i:?}");
    }

    #[test]
    fn gain_decreases_in_flow_whatever_the_lids_carry_increases_only_in_contact() {
        // at rest: the old rule, both directions only with the lids within 10 % of target
        for carry in [0.91, 1.0, 1.09] {
            assert!(gain_update_allowed(carry, 1.1, false));
            assert!(gain_update_allowed(carry, 0.9, false));
        }
        for carry in [0.0, 0.75, 1.2] {
            assert!(!gain_update_allowed(carry, 1.1, false));
            assert!(!gain_update_allowed(carry, 0.9, false));
        }
        // in flow: a decrease always; an increase while the lids press with half their
        // target or more (a lid lagging a draining bed), never with the lids out of contact
        for carry in [0.0, 0.3, 0.75, 1.0, 1.5] {
            assert!(gain_update_allowed(carry, 0.8, true));
        }
        assert!(gain_update_allowed(0.75, 1.1, true));
        assert!(!gain_update_allowed(0.3, 1.1, true));
        assert!(!gain_update_allowed(0.0, 1.1, true));
    }

    /// `[dem] coal_shear_modulus_pa` reaches the coal of the material table: the Rayleigh
    /// time T_R = πR√(ρ/G)/(0.1631ν + 0.8766) falls as 1/√G (reference-data §6), steel and rubber
    /// keep the seed's values.
    #[test]
    fn coal_stiffness_sets_the_rayleigh_time() {
        let fr = Friction {
            mu_s_coal_coal: 0.5,
            mu_s_coal_steel: 0.4,
            mu_s_coal_rubber: 0.6,
            mu_r: 0.1,
        };
        let (soft, [c1, s1, r1]) = materials(&fr, 1e6, 1357.0, 0.0).unwrap();
        let (stiff, [c2, s2, r2]) = materials(&fr, 1e8, 1357.0, 0.0).unwrap();
        let r = 0.045;
        let t_soft = soft.material(c1).unwrap().rayleigh_time_s(r);
        let t_stiff = stiff.material(c2).unwrap().rayleigh_time_s(r);
        // reference-data §6 worked value at G 1e6, R 0.04: ≈ 5.1e-3 s; here R 0.045
        let expect = std::f64::consts::PI * r * (1357.0_f64 / 1e6).sqrt() / (0.1631 * 0.2 + 0.8766);
        assert!((t_soft / expect - 1.0).abs() < 1e-3, "{t_soft} vs {expect}");
        assert!((t_soft / t_stiff - 10.0).abs() < 1e-9);
        for (a, b) in [(s1, s2), (r1, r2)] {
            assert_eq!(
                soft.material(a).unwrap().shear_modulus_pa,
                stiff.material(b).unwrap().shear_modulus_pa
            );
        }
        assert!(stiff.check_complete().is_ok());
    }

    /// `[dem] cohesion_energy_density_j_m3` is the coal–coal pairs' linear cohesion k; the
    /// coal–wall pairs stay cohesionless, and k = 0 is the cohesionless table of before.
    #[test]
    fn cohesion_reaches_the_coal_pairs_only() {
        let fr = Friction::default();
        let (t, [c, s, r]) = materials(&fr, 1e8, 1357.0, 2.5e6).unwrap();
        let k = |a, b| t.interaction(a, b).unwrap().cohesion_energy_density_j_m3;
        assert_eq!(k(c, c), 2.5e6);
        assert_eq!(k(c, s), 0.0);
        assert_eq!(k(c, r), 0.0);
        let (t0, [c0, ..]) = materials(&fr, 1e8, 1357.0, 0.0).unwrap();
        assert_eq!(
            t0.interaction(c0, c0).unwrap().cohesion_energy_density_j_m3,
            0.0
        );
        assert!(materials(&fr, 1e8, 1357.0, -1.0).is_err());
    }
}
