//! DEM laboratory tests of the feeder's own particles (the multi-target calibration's
//! measurements): the same spheres, stiffness and friction as a `feeder dem` run, put through
//! the bulk-solids tests the case study's laboratory made on the coal (seed 7.1, reference-data §2)
//! and the DEM test the seed proposes for μs and μr (seed 10.2.2, Fig 24):
//!
//! - poured bulk density (seed 7.1.1) against ρe = 900 kg/m³ (in hopper) / 860 (site);
//! - angle of repose of a poured heap against φr = 38°;
//! - tilting plate (seed 10.2.2, Fig 24): the angle at which a bed slides off steel / rubber;
//! - Jenike shear cell (seed 7.1.2): effective angle of internal friction δ = 57° (coal on
//!   coal) and wall friction angle φw = 46° (coal on a steel liner plate).
//!
//! Every test returns [`LabFigure`]s: the DEM value beside the laboratory's, printed by
//! [`figure_table`].

pub mod cli;
pub mod density;
pub mod repose;
pub mod shear_cell;
pub mod tilt;

use dem::{ClumpTemplate, MaterialId, MaterialTable, Vec3, World, WorldConfig};
use indicatif::ProgressBar;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::FeederDemError;
use super::config::{DemSettings, Friction};
use super::model::{FineShape, materials, sphere_mass_shares};

/// The particles and contact law every laboratory test uses: the feeder run's shear-zone
/// (fine) particles with its stiffness, time step fraction and friction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LabMaterial {
    /// Nominal sphere radius \[m\] (the scenario's `fine_radius_m`).
    pub radius_m: f64,
    /// Relative radius spread (uniform ±).
    pub radius_spread: f64,
    /// Particle shape (`fine_particles`: spheres or one of the clumps).
    pub shape: FineShape,
    /// Coal shear modulus G \[Pa\].
    pub coal_shear_modulus_pa: f64,
    /// Δt as a fraction of the Rayleigh time.
    pub time_step_fraction: f64,
    /// Friction coefficients (μs coal–coal, coal–steel, coal–rubber, μr).
    pub friction: Friction,
    /// Worker threads.
    pub threads: usize,
    /// Seed of the random packing.
    pub seed: u64,
    /// Stated coal particle density \[kg/m³\] (`[dem] particle_density_kg_m3`); `None`: the
    /// data sheet's [`crate::COAL_PARTICLE_DENSITY_KG_M3`].
    pub particle_density_kg_m3: Option<f64>,
    /// Coal–coal linear cohesion k \[J/m³\] (`[dem] cohesion_energy_density_j_m3`; 0 = none).
    pub cohesion_energy_density_j_m3: f64,
}

impl LabMaterial {
    /// The fine particles and the friction of a resolved feeder DEM setting.
    pub fn from_settings(st: &DemSettings) -> Self {
        Self {
            radius_m: st.fine_radius_m,
            radius_spread: st.radius_spread,
            shape: st.fine_shape,
            coal_shear_modulus_pa: st.coal_shear_modulus_pa,
            time_step_fraction: st.time_step_fraction,
            friction: st.friction,
            threads: st.threads,
            seed: st.fill_seed,
            particle_density_kg_m3: st.particle_density_kg_m3,
            cohesion_energy_density_j_m3: st.cohesion_energy_density_j_m3,
        }
    }

    /// `sep` and the clump shape in words, for the tests' details; empty for spheres.
    pub fn shape_suffix(&self, sep: &str) -> String {
        if self.shape.is_clump() {
            format!("{sep}{}", self.shape.text())
        } else {
            String::new()
        }
    }

    /// Bounding radius of one particle at the nominal size \[m\]
    /// ([`FineShape::bounding_factor`] × R).
    pub fn bounding_radius_m(&self) -> f64 {
        self.radius_m * self.shape.bounding_factor()
    }

    /// Coal particle density used \[kg/m³\]: the stated one, else the data sheet's.
    pub fn coal_density_kg_m3(&self) -> f64 {
        crate::coal_density_kg_m3(self.particle_density_kg_m3)
    }

    /// The same particles with another friction.
    pub fn with_friction(self, friction: Friction) -> Self {
        Self { friction, ..self }
    }

    /// Checks every field; the error names the field and its value.
    pub fn check(&self) -> Result<(), FeederDemError> {
        let bad = |f: &str, v: f64, r: &str| {
            Err(FeederDemError::Invalid(format!(
                "lab material.{f} = {v}: {r}"
            )))
        };
        if !(self.radius_m.is_finite() && self.radius_m > 0.0) {
            return bad("radius_m", self.radius_m, "must be > 0");
        }
        if !(self.radius_spread.is_finite() && (0.0..0.9).contains(&self.radius_spread)) {
            return bad("radius_spread", self.radius_spread, "must be in [0, 0.9)");
        }
        if !(self.coal_shear_modulus_pa.is_finite() && self.coal_shear_modulus_pa > 0.0) {
            return bad(
                "coal_shear_modulus_pa",
                self.coal_shear_modulus_pa,
                "must be > 0",
            );
        }
        if !(self.time_step_fraction.is_finite()
            && self.time_step_fraction > 0.0
            && self.time_step_fraction <= 0.5)
        {
            return bad(
                "time_step_fraction",
                self.time_step_fraction,
                "must be in (0, 0.5] of the Rayleigh time",
            );
        }
        let rho = self.coal_density_kg_m3();
        if !(rho.is_finite() && rho > 0.0) {
            return bad("particle_density_kg_m3", rho, "must be > 0");
        }
        let f = &self.friction;
        for (name, v) in [
            ("friction.mu_s_coal_coal", f.mu_s_coal_coal),
            ("friction.mu_s_coal_steel", f.mu_s_coal_steel),
            ("friction.mu_s_coal_rubber", f.mu_s_coal_rubber),
            ("friction.mu_r", f.mu_r),
            (
                "cohesion_energy_density_j_m3",
                self.cohesion_energy_density_j_m3,
            ),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, v, "must be a finite number ≥ 0");
            }
        }
        Ok(())
    }

    /// Smallest sphere radius R(1 − spread) \[m\].
    pub fn min_radius_m(&self) -> f64 {
        self.radius_m * (1.0 - self.radius_spread)
    }

    /// Δt = `time_step_fraction` × the Rayleigh time of the smallest sphere of `coal` in
    /// `table` \[s\].
    pub fn time_step_s(&self, table: &MaterialTable, coal: MaterialId) -> Result<f64, dem::Error> {
        Ok(self.time_step_fraction * table.material(coal)?.rayleigh_time_s(self.min_radius_m()))
    }

    /// Mean radius of a sphere \[m\]: radii are uniform in [R(1 − spread), R]
    /// (as the feeder fill draws them).
    pub fn mean_radius_m(&self) -> f64 {
        self.radius_m * (1.0 - 0.5 * self.radius_spread)
    }
}

/// A small laboratory world: the feeder's material table (coal, steel, rubber at the
/// material's friction and stiffness), Δt = `time_step_fraction` × the Rayleigh time of the
/// smallest sphere, and a jittered-lattice filler of spheres or 3-sphere clumps.
pub(crate) struct LabWorld {
    pub world: World,
    pub coal: MaterialId,
    pub steel: MaterialId,
    pub rubber: MaterialId,
    pub m: LabMaterial,
    rng: ChaCha8Rng,
    clump: Option<(usize, ClumpTemplate)>,
}

impl LabWorld {
    /// An empty world over the box `lo`–`hi` (particles leaving it are deleted).
    pub fn new(m: &LabMaterial, lo: Vec3, hi: Vec3) -> Result<Self, FeederDemError> {
        m.check()?;
        let (table, [coal, steel, rubber]) = materials(
            &m.friction,
            m.coal_shear_modulus_pa,
            m.coal_density_kg_m3(),
            m.cohesion_energy_density_j_m3,
        )?;
        let dt = m.time_step_s(&table, coal)?;
        let mut cfg = WorldConfig::new(lo, hi, dt);
        // skin R/4 (the engine's default 0.01 m is for the 0.05 m feeder spheres)
        cfg.skin_m = (0.25 * m.radius_m).min(0.01);
        let mut world = World::new(cfg, table)?;
        world.set_num_threads(m.threads)?;
        let clump = if m.shape.is_clump() {
            let t = m.shape.template(1.0)?;
            Some((world.add_clump_template(t.clone()), t))
        } else {
            None
        };
        Ok(Self {
            world,
            coal,
            steel,
            rubber,
            m: *m,
            rng: ChaCha8Rng::seed_from_u64(m.seed),
            clump,
        })
    }

    /// Bounding radius of one particle at the nominal size \[m\] ([`FineShape::bounding_factor`] × R).
    pub fn bounding_radius_m(&self) -> f64 {
        self.clump
            .as_ref()
            .map(|(_, t)| t.bounding_radius_m() * self.m.radius_m)
            .unwrap_or(self.m.radius_m)
    }

    /// Solid density of the coal \[kg/m³\].
    pub fn particle_density_kg_m3(&self) -> Result<f64, FeederDemError> {
        Ok(self.world.materials().material(self.coal)?.density_kg_m3)
    }

    /// Fills the box `lo`–`hi` (where `keep(centre)` holds) with particles at rest at
    /// random non-overlapping positions (random sequential addition of the bounding spheres,
    /// the particles' bounding spheres at least 2 % of R apart) up to `solid_fraction` of the
    /// kept volume (≤ 0.3: random sequential addition jams near 0.38), radii uniform in
    /// [R(1 − spread), R], clumps in random orientations. A random loose "gas" that rains
    /// down under gravity: unlike a cubic lattice its particles do not land on top of each
    /// other in standing columns. Returns the number of particles added.
    pub fn fill_random(
        &mut self,
        lo: Vec3,
        hi: Vec3,
        keep: &dyn Fn(Vec3) -> bool,
        solid_fraction: f64,
    ) -> Result<usize, FeederDemError> {
        let rb = self.bounding_radius_m();
        let r0 = self.m.radius_m;
        let (a, b) = (lo.add_scalar(rb), hi.add_scalar(-rb));
        if (0..3).any(|k| b[k] <= a[k]) {
            return Err(FeederDemError::Invalid(format!(
                "lab fill: region {lo:?}–{hi:?} is smaller than one particle"
            )));
        }
        let u = |rng: &mut ChaCha8Rng| {
            Vec3::new(
                a.x + (b.x - a.x) * rng.random::<f64>(),
                a.y + (b.y - a.y) * rng.random::<f64>(),
                a.z + (b.z - a.z) * rng.random::<f64>(),
            )
        };
        // kept volume by sampling
        let samples = 20_000;
        let kept = (0..samples).filter(|_| keep(u(&mut self.rng))).count();
        let vol = (hi - lo).product() * kept as f64 / samples as f64;
        // mean solid volume of one particle (radii uniform in [R(1 − s), R])
        let s = self.m.radius_spread;
        let mean_r3 = if s > 0.0 {
            (1.0 - (1.0 - s).powi(4)) / (4.0 * s)
        } else {
            1.0
        } * r0.powi(3);
        let unit_vol = match &self.clump {
            Some((_, t)) => t.mass_kg(1.0),
            None => 4.0 / 3.0 * std::f64::consts::PI,
        };
        let target = (solid_fraction.clamp(0.0, 0.3) * vol / (unit_vol * mean_r3)) as usize;
        let dmin = 2.0 * rb + 0.02 * r0;
        let cell = dmin;
        let key = |p: Vec3| {
            (
                (p.x / cell).floor() as i64,
                (p.y / cell).floor() as i64,
                (p.z / cell).floor() as i64,
            )
        };
        let mut grid: std::collections::HashMap<(i64, i64, i64), Vec<Vec3>> = Default::default();
        let mut added = 0;
        let mut misses = 0usize;
        while added < target && misses < 2000 {
            let p = u(&mut self.rng);
            if !keep(p) {
                continue;
            }
            let (i, j, k) = key(p);
            let mut free = true;
            'n: for di in -1..=1 {
                for dj in -1..=1 {
                    for dk in -1..=1 {
                        if let Some(v) = grid.get(&(i + di, j + dj, k + dk)) {
                            if v.iter().any(|q| (q - p).norm_squared() < dmin * dmin) {
                                free = false;
                                break 'n;
                            }
                        }
                    }
                }
            }
            if !free {
                misses += 1;
                continue;
            }
            misses = 0;
            grid.entry((i, j, k)).or_default().push(p);
            let r = r0 * (1.0 - s * self.rng.random::<f64>());
            if let Some((ti, _)) = &self.clump {
                let q = random_rotation(&mut self.rng);
                self.world
                    .add_clump(*ti, r, p, q, Vec3::zeros(), Vec3::zeros(), self.coal)?;
            } else {
                self.world
                    .add_sphere(p, Vec3::zeros(), Vec3::zeros(), r, self.coal)?;
            }
            added += 1;
        }
        Ok(added)
    }

    /// Runs `t_s` of simulated time in chunks of about `chunk_s`, calling `each` after
    /// every chunk (it returns `false` to stop early) and moving the progress bar
    /// (simulated ms since `t_start_s` of the test).
    pub fn run_for(
        &mut self,
        t_s: f64,
        chunk_s: f64,
        bar: Option<&ProgressBar>,
        t_start_s: f64,
        each: &mut dyn FnMut(&mut World) -> Result<bool, FeederDemError>,
    ) -> Result<(), FeederDemError> {
        let dt = self.world.time_step_s();
        let n_chunk = ((chunk_s / dt).round() as u64).max(1);
        let t_end = self.world.time_s() + t_s;
        while self.world.time_s() < t_end - 0.5 * dt {
            let left = ((t_end - self.world.time_s()) / dt).round().max(1.0) as u64;
            self.world.run(n_chunk.min(left));
            if let Some(b) = bar {
                b.set_position(((self.world.time_s() - t_start_s) * 1000.0).max(0.0) as u64);
            }
            if !each(&mut self.world)? {
                break;
            }
        }
        Ok(())
    }

    /// Mass share of every sphere (a clump's mass split over its members) \[kg\].
    pub fn mass_shares(&self) -> Vec<f64> {
        sphere_mass_shares(&self.world)
    }
}

/// Zero-load overlap of two equal spheres R of `coal` (its G and ν) held by the linear
/// cohesion k alone \[m\]: Hertz 4/3·E*·√(R/2)·δ^{3/2} = π·k·a², a² ≈ R·δ, so
/// δ0 = (π k R / (4/3 E* √(R/2)))², E* = E / (2(1 − ν²)). It grows as (k/G)²: where it is a
/// sizeable part of R, the cohesion squeezes the particles into one another rather than
/// holding them at touching distance.
pub fn cohesive_overlap_m(coal: &dem::Material, r_m: f64, k_j_m3: f64) -> f64 {
    let nu = coal.poisson_ratio;
    let e_star = coal.youngs_modulus_pa() / (2.0 * (1.0 - nu * nu));
    let root = std::f64::consts::PI * k_j_m3 * r_m / (4.0 / 3.0 * e_star * (0.5 * r_m).sqrt());
    root * root
}

/// The unit tests' material: R 0.05 m spheres ± 10 %, G 1e7 Pa, base friction, one thread.
#[cfg(test)]
pub(crate) fn test_material() -> LabMaterial {
    LabMaterial {
        radius_m: 0.05,
        radius_spread: 0.1,
        shape: FineShape::Spheres,
        coal_shear_modulus_pa: 1e7,
        time_step_fraction: 0.15,
        friction: Friction::default(),
        threads: 1,
        seed: 1,
        particle_density_kg_m3: None,
        cohesion_energy_density_j_m3: 0.0,
    }
}

/// Uniformly random rotation (Shoemake's method).
fn random_rotation(rng: &mut ChaCha8Rng) -> nalgebra::UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    crate::model::shoemake_rotation(u1, u2, u3)
}

/// Mean speed of the spheres \[m/s\] (0 without spheres).
pub(crate) fn mean_speed_m_s(w: &World) -> f64 {
    let v = w.velocities();
    if v.is_empty() {
        return 0.0;
    }
    v.iter().map(|x| x.norm()).sum::<f64>() / v.len() as f64
}

/// Straight-line least-squares fit y = a + b·x: (a, b, standard error of b). `None` with
/// fewer than 3 points or no spread in x.
pub fn line_fit(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx.is_nan() || sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let b = sxy / sxx;
    let a = my - b * mx;
    let ss: f64 = pts.iter().map(|p| (p.1 - a - b * p.0).powi(2)).sum();
    let se = (ss / (nf - 2.0) / sxx).sqrt();
    Some((a, b, se))
}

/// A progress bar over `total_s` of simulated time with a test name (None if hidden).
pub(crate) fn bar(total_s: f64, show: bool, name: &str) -> Option<ProgressBar> {
    let b = super::run::progress_bar(total_s, show)?;
    b.set_message(name.to_string());
    Some(b)
}

/// One measured property of the DEM material beside the laboratory's value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabFigure {
    /// Test name, e.g. "angle of repose".
    pub test: String,
    /// Quantity, e.g. "φr".
    pub quantity: String,
    /// Unit as printed, e.g. "deg", "kg/m³".
    pub unit: String,
    /// DEM value.
    pub dem: f64,
    /// Standard error or spread of the DEM value (same unit), if measured.
    pub dem_se: Option<f64>,
    /// Laboratory / case-study value, if the case study gives one.
    pub lab: Option<f64>,
    /// Where the laboratory value comes from (seed section / reference-data §n).
    pub lab_source: String,
    /// How the DEM value was obtained (particles, stress level, window).
    pub detail: String,
}

impl LabFigure {
    /// DEM − lab, and the relative difference in percent (None without a lab value).
    pub fn difference(&self) -> Option<(f64, f64)> {
        self.lab.map(|l| {
            (
                self.dem - l,
                100.0 * (self.dem - l) / l.abs().max(f64::MIN_POSITIVE),
            )
        })
    }
}

/// The figures as a text table: test, quantity, DEM (± SE), lab, difference, source.
pub fn figure_table(figures: &[LabFigure]) -> String {
    let mut s = format!(
        "{:<34} {:<10} {:>16} {:>10} {:>18}  {}\n",
        "test", "quantity", "DEM", "lab", "DEM − lab", "lab source"
    );
    for f in figures {
        let dem = match f.dem_se {
            Some(se) => format!("{:.2} ± {:.2}", f.dem, se),
            None => format!("{:.2}", f.dem),
        };
        let lab = f.lab.map_or("—".to_string(), |l| format!("{l:.2}"));
        let diff = f
            .difference()
            .map_or("—".to_string(), |(d, p)| format!("{d:+.2} ({p:+.1} %)"));
        s += &format!(
            "{:<34} {:<10} {:>16} {:>10} {:>18}  {}\n",
            f.test,
            format!("{} [{}]", f.quantity, f.unit),
            dem,
            lab,
            diff,
            f.lab_source
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two touching coal spheres with cohesion and no gravity, released at rest, settle
    /// (restitution 0.25 damps the oscillation) at the overlap where the Hertz repulsion
    /// balances the cohesion: the closed form within 2 % (a² = Rδ − δ²/4 drops the second
    /// term, 0.5 % of a² at δ0 = 2 % of R).
    #[test]
    fn two_cohesive_spheres_settle_at_the_zero_load_overlap() {
        let (g, r, k) = (1e8, 0.05, 5e6);
        let (table, [coal, ..]) = materials(&Friction::default(), g, 1357.0, k).unwrap();
        let d0 = cohesive_overlap_m(table.material(coal).unwrap(), r, k);
        assert!(d0 > 0.01 * r && d0 < 0.03 * r, "{d0}");
        let dt = 0.05 * table.material(coal).unwrap().rayleigh_time_s(r);
        let mut cfg = WorldConfig::new(Vec3::repeat(-1.0), Vec3::repeat(1.0), dt);
        cfg.gravity_m_s2 = Vec3::zeros();
        let mut w = World::new(cfg, table).unwrap();
        for x in [-r, r] {
            // just touching (1 µm overlap) so the cohesion engages
            w.add_sphere(
                Vec3::new(x * (1.0 - 1e-5), 0.0, 0.0),
                Vec3::zeros(),
                Vec3::zeros(),
                r,
                coal,
            )
            .unwrap();
        }
        for _ in 0..40_000 {
            w.step();
        }
        let p = w.positions();
        let overlap = 2.0 * r - (p[1] - p[0]).norm();
        assert!(
            (overlap / d0 - 1.0).abs() < 0.02,
            "overlap {overlap:.3e} m vs closed form {d0:.3e} m"
        );
        assert!(w.velocities().iter().all(|v| v.norm() < 1e-4));
    }

    #[test]
    fn difference_and_table() {
        let f = LabFigure {
            test: "angle of repose".into(),
            quantity: "φr".into(),
            unit: "deg".into(),
            dem: 41.8,
            dem_se: Some(1.2),
            lab: Some(38.0),
            lab_source: "seed 8.2".into(),
            detail: String::new(),
        };
        let (d, p) = f.difference().unwrap();
        assert!((d - 3.8).abs() < 1e-12 && (p - 10.0).abs() < 1e-9);
        let t = figure_table(&[f]);
        assert!(t.contains("41.80 ± 1.20") && t.contains("+3.80 (+10.0 %)"));
    }
}
