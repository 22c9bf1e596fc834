//! Insertion (single spheres, clumps, fills, pour sources) and deletion (discharge regions,
//! domain exit).

use std::collections::HashMap;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::{Body, NO_BODY, SourceId, SourceState, World};
use crate::Error;
use crate::clump::ClumpTemplate;
use crate::geometry::{sphere_mass_kg, sphere_volume_m3};
use crate::insert::{
    FillReport, FillSpec, PackReport, PackSpec, ParticleSpec, Region, Shape, Source,
};
use crate::material::MaterialId;
use crate::world::BodyId;

type V3 = Vector3<f64>;

fn random_rotation<R: Rng>(rng: &mut R) -> UnitQuaternion<f64> {
    // Shoemake: uniform on SO(3)
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let tau = std::f64::consts::TAU;
    let a = (1.0 - u1).sqrt();
    let b = u1.sqrt();
    UnitQuaternion::new_normalize(Quaternion::new(
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
        b * (tau * u3).cos(),
    ))
}

/// A hash grid of spheres for overlap tests during insertion.
struct InsertGrid {
    h: f64,
    cells: HashMap<[i64; 3], Vec<(V3, f64)>>,
}

impl InsertGrid {
    fn key(&self, x: &V3) -> [i64; 3] {
        [
            (x.x / self.h).floor() as i64,
            (x.y / self.h).floor() as i64,
            (x.z / self.h).floor() as i64,
        ]
    }
    fn add(&mut self, x: V3, r: f64) {
        let k = self.key(&x);
        self.cells.entry(k).or_default().push((x, r));
    }
    fn free(&self, x: &V3, r: f64) -> bool {
        let k = self.key(x);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(v) = self.cells.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                        for (y, ry) in v {
                            let s = r + ry;
                            if (x - y).norm_squared() < s * s {
                                return false;
                            }
                        }
                    }
                }
            }
        }
        true
    }
}

/// When [`World::insert_until`] stops (besides its count and mass limits).
#[derive(Debug, Clone, Copy)]
enum Stop {
    /// After this many failed placements in a row.
    Misses(usize),
    /// When the inserted volume is as close to `deficit_m3` as one more particle could bring
    /// it, or after `max_attempts` failed placements.
    Volume { deficit_m3: f64, max_attempts: u64 },
}

impl World {
    fn check_material(&self, m: MaterialId) -> Result<(), Error> {
        if (m.0 as usize) < self.nm {
            Ok(())
        } else {
            Err(Error::UnknownMaterial(m.0 as usize))
        }
    }

    fn density(&self, m: MaterialId) -> f64 {
        self.materials.materials()[m.0 as usize].density_kg_m3
    }

    fn push_sphere(
        &mut self,
        x: V3,
        v: V3,
        w: V3,
        r: f64,
        m: f64,
        inv_m: f64,
        inv_i: f64,
        mat: u16,
        body: u32,
    ) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        let p = &mut self.p;
        p.x.push(x);
        p.v.push(v);
        p.w.push(w);
        p.f.push(V3::zeros());
        p.t.push(V3::zeros());
        p.r.push(r);
        p.m.push(m);
        p.inv_m.push(inv_m);
        p.inv_i.push(inv_i);
        p.mat.push(mat);
        p.id.push(id);
        p.body.push(body);
        self.remove.push(false);
        self.ref_x.push(x);
        self.need_rebuild = true;
        id
    }

    /// Adds a sphere; returns its persistent id.
    pub fn add_sphere(
        &mut self,
        position_m: V3,
        velocity_m_s: V3,
        angular_velocity_rad_s: V3,
        radius_m: f64,
        material: MaterialId,
    ) -> Result<u64, Error> {
        self.check_material(material)?;
        if !(radius_m.is_finite() && radius_m > 0.0) {
            return Err(Error::InvalidParameter {
                field: "sphere.radius_m".into(),
                value: radius_m,
                reason: "must be > 0".into(),
            });
        }
        if !position_m
            .iter()
            .chain(velocity_m_s.iter())
            .chain(angular_velocity_rad_s.iter())
            .all(|x| x.is_finite())
        {
            return Err(Error::InvalidParameter {
                field: "sphere.position/velocity".into(),
                value: f64::NAN,
                reason: "must be finite".into(),
            });
        }
        let rho = self.density(material);
        let m = sphere_mass_kg(rho, radius_m);
        let inertia = 0.4 * m * radius_m * radius_m;
        Ok(self.push_sphere(
            position_m,
            velocity_m_s,
            angular_velocity_rad_s,
            radius_m,
            m,
            1.0 / m,
            1.0 / inertia,
            material.0,
            NO_BODY,
        ))
    }

    /// Registers a clump shape; returns its template index.
    pub fn add_clump_template(&mut self, t: ClumpTemplate) -> usize {
        self.templates.push(t);
        self.templates.len() - 1
    }

    /// The registered clump templates.
    pub fn clump_templates(&self) -> &[ClumpTemplate] {
        &self.templates
    }

    /// Adds a rigid clump of template `template` scaled by `scale` with its centre of mass
    /// at `position_m` and orientation `orientation` (body → world).
    pub fn add_clump(
        &mut self,
        template: usize,
        scale: f64,
        position_m: V3,
        orientation: UnitQuaternion<f64>,
        velocity_m_s: V3,
        angular_velocity_rad_s: V3,
        material: MaterialId,
    ) -> Result<BodyId, Error> {
        self.check_material(material)?;
        let t = self
            .templates
            .get(template)
            .ok_or(Error::UnknownTemplate(template))?
            .clone();
        if !(scale.is_finite() && scale > 0.0) {
            return Err(Error::InvalidParameter {
                field: "clump.scale".into(),
                value: scale,
                reason: "must be > 0".into(),
            });
        }
        let rho = self.density(material);
        let mass = t.mass_kg(rho) * scale.powi(3);
        let inertia = t.inertia_kg_m2(rho) * scale.powi(5);
        let bi = self.bodies.len() as u32;
        let id = self.next_id;
        let mut members = vec![];
        for (o, r) in t.offsets_m.iter().zip(&t.radii_m) {
            let off = orientation * (o * scale);
            let x = position_m + off;
            let v = velocity_m_s + angular_velocity_rad_s.cross(&off);
            let k = self.p.len() as u32;
            self.push_sphere(
                x,
                v,
                angular_velocity_rad_s,
                r * scale,
                mass,
                0.0,
                1.0 / inertia.min(),
                material.0,
                bi,
            );
            members.push(k);
        }
        let lb = orientation.inverse() * angular_velocity_rad_s;
        self.bodies.push(Body {
            id,
            template: template as u32,
            scale,
            x: position_m,
            v: velocity_m_s,
            q: orientation,
            l: orientation * lb.component_mul(&inertia),
            w: angular_velocity_rad_s,
            mass,
            inertia,
            members,
            f: V3::zeros(),
            t: V3::zeros(),
        });
        Ok(BodyId(id))
    }

    fn validate_spec(&self, s: &ParticleSpec) -> Result<(), Error> {
        self.check_material(s.material)?;
        match &s.shape {
            Shape::Sphere(d) => d.validate("particle.shape.sphere"),
            Shape::Clump { template, scale } => {
                if *template >= self.templates.len() {
                    return Err(Error::UnknownTemplate(*template));
                }
                scale.validate("particle.shape.clump.scale")
            }
        }
    }

    fn spec_max_radius(&self, s: &ParticleSpec) -> f64 {
        match &s.shape {
            Shape::Sphere(d) => d.max(),
            Shape::Clump { template, scale } => {
                self.templates[*template].bounding_radius_m() * scale.max()
            }
        }
    }

    /// Inserts up to `count` particles (and at most `mass_limit` kg) into `region` without
    /// overlaps, until `attempts_per_particle` placements in a row fail; returns (inserted,
    /// mass, failed attempts).
    #[allow(clippy::too_many_arguments)]
    fn insert_batch(
        &mut self,
        region: &Region,
        spec: &ParticleSpec,
        count: usize,
        mass_limit: f64,
        velocity: V3,
        rng: &mut ChaCha8Rng,
        attempts_per_particle: usize,
    ) -> (usize, f64, u64) {
        let stop = Stop::Misses(attempts_per_particle.max(1));
        let (n, m, failed, _) =
            self.insert_until(region, spec, count, mass_limit, velocity, rng, stop);
        (n, m, failed)
    }

    /// [`World::insert_batch`] with its stop rule; the last value: whether a
    /// [`Stop::Volume`] target was reached.
    #[allow(clippy::too_many_arguments)]
    fn insert_until(
        &mut self,
        region: &Region,
        spec: &ParticleSpec,
        count: usize,
        mass_limit: f64,
        velocity: V3,
        rng: &mut ChaCha8Rng,
        stop: Stop,
    ) -> (usize, f64, u64, bool) {
        let (lo, hi) = region.bounds();
        let rb = self.spec_max_radius(spec);
        let r_exist = self.p.r.iter().copied().fold(0.0, f64::max);
        let sphere_rmax = match &spec.shape {
            Shape::Sphere(d) => d.max(),
            Shape::Clump { template, scale } => {
                self.templates[*template]
                    .radii_m
                    .iter()
                    .copied()
                    .fold(0.0, f64::max)
                    * scale.max()
            }
        };
        let h = (sphere_rmax + r_exist.max(sphere_rmax)).max(1e-9);
        let mut grid = InsertGrid {
            h,
            cells: HashMap::new(),
        };
        let margin = V3::repeat(2.0 * rb + h);
        for i in 0..self.p.len() {
            let x = self.p.x[i];
            if (0..3).all(|k| x[k] > lo[k] - margin[k] && x[k] < hi[k] + margin[k]) {
                grid.add(x, self.p.r[i]);
            }
        }
        let rho = self.density(spec.material);
        let (mut n, mut mass, mut failed) = (0usize, 0.0f64, 0u64);
        let mut misses = 0usize;
        let mut reached = false;
        while n < count && mass < mass_limit {
            match stop {
                Stop::Misses(k) if misses >= k => break,
                Stop::Volume { max_attempts, .. } if failed >= max_attempts => break,
                _ => {}
            }
            // sample size / orientation first, then position
            let (spheres, m_new, kind): (
                Vec<(V3, f64)>,
                f64,
                Option<(usize, f64, UnitQuaternion<f64>)>,
            ) = match &spec.shape {
                Shape::Sphere(d) => {
                    let r = d.sample(rng);
                    (vec![(V3::zeros(), r)], sphere_mass_kg(rho, r), None)
                }
                Shape::Clump { template, scale } => {
                    let s = scale.sample(rng);
                    let q = random_rotation(rng);
                    let t = &self.templates[*template];
                    let sp = t
                        .offsets_m
                        .iter()
                        .zip(&t.radii_m)
                        .map(|(o, r)| (q * (o * s), r * s))
                        .collect();
                    (sp, t.mass_kg(rho) * s.powi(3), Some((*template, s, q)))
                }
            };
            if let Stop::Volume { deficit_m3, .. } = stop {
                // stop when this particle would overshoot the target by more than it would
                // leave missing: |φ − target| ends below half a particle volume / region volume
                if mass / rho + 0.5 * m_new / rho >= deficit_m3 {
                    reached = true;
                    break;
                }
            }
            let ext: f64 = spheres
                .iter()
                .map(|(o, r)| o.norm() + r)
                .fold(0.0, f64::max);
            let mut c = V3::zeros();
            let mut ok = true;
            for k in 0..3 {
                let (a, b) = (lo[k] + ext, hi[k] - ext);
                if b < a {
                    ok = false;
                    break;
                }
                c[k] = if b > a { rng.random_range(a..b) } else { a };
            }
            if ok {
                if let Region::Mesh(mesh) = region {
                    ok = spheres.iter().all(|(o, _)| mesh.contains(c + o));
                }
            }
            if ok {
                ok = spheres.iter().all(|(o, r)| grid.free(&(c + o), *r));
            }
            if !ok {
                misses += 1;
                failed += 1;
                continue;
            }
            misses = 0;
            match kind {
                None => {
                    let _ = self.add_sphere(c, velocity, V3::zeros(), spheres[0].1, spec.material);
                }
                Some((t, s, q)) => {
                    let _ = self.add_clump(t, s, c, q, velocity, V3::zeros(), spec.material);
                }
            }
            for (o, r) in &spheres {
                grid.add(c + o, *r);
            }
            n += 1;
            mass += m_new;
        }
        (n, mass, failed, reached)
    }

    /// Solid volume of the particles whose centre (clumps: centre of mass) is in a region \[m³\].
    fn solid_volume_in(&self, region: &Region) -> f64 {
        let ms = self.materials.materials();
        let rho = |mat: u16| ms[mat as usize].density_kg_m3;
        let free: f64 = (0..self.p.len())
            .filter(|&i| self.p.body[i] == NO_BODY && region.contains(self.p.x[i]))
            .map(|i| self.p.m[i] / rho(self.p.mat[i]))
            .sum();
        let bodies: f64 = self
            .bodies
            .iter()
            .filter(|b| region.contains(b.x))
            .map(|b| b.mass / rho(self.p.mat[b.members[0] as usize]))
            .sum();
        free + bodies
    }

    /// Fills a region to a target solid volume fraction (seeded; the same spec gives the
    /// same particles): inserts until one more particle would overshoot the target by more
    /// than it would leave missing, so the fraction ends within half the largest particle's
    /// volume over the region volume of the target, or stops after `max_attempts` failed
    /// placements (then `target_reached` is false).
    pub fn fill_pack(&mut self, spec: &PackSpec) -> Result<PackReport, Error> {
        spec.region.validate()?;
        self.validate_spec(&spec.particle)?;
        let phi = spec.volume_fraction;
        if !(phi > 0.0 && phi < 1.0) {
            return Err(Error::InvalidParameter {
                field: "pack.volume_fraction".into(),
                value: phi,
                reason: "must be in (0, 1)".into(),
            });
        }
        let vol = spec.region.volume_m3();
        if !(vol.is_finite() && vol > 0.0) {
            return Err(Error::InvalidParameter {
                field: "pack.region".into(),
                value: vol,
                reason: "needs a positive volume (a closed, outward-oriented mesh)".into(),
            });
        }
        let existing = self.solid_volume_in(&spec.region);
        let deficit_m3 = phi * vol - existing;
        let max_attempts = if spec.max_attempts > 0 {
            spec.max_attempts
        } else {
            let v_min = match &spec.particle.shape {
                Shape::Sphere(d) => sphere_volume_m3(d.min()),
                Shape::Clump { template, scale } => {
                    self.templates[*template].volume_m3 * scale.min().powi(3)
                }
            };
            let needed = (deficit_m3.max(0.0) / v_min).ceil();
            (1000.0 * needed).min(1e15) as u64 + 100_000
        };
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        let (n, m, _, reached) = self.insert_until(
            &spec.region,
            &spec.particle,
            usize::MAX,
            f64::INFINITY,
            spec.velocity_m_s,
            &mut rng,
            Stop::Volume {
                deficit_m3,
                max_attempts,
            },
        );
        Ok(PackReport {
            inserted: n,
            mass_kg: m,
            volume_fraction: self.solid_volume_in(&spec.region) / vol,
            target_reached: reached,
        })
    }

    /// Fills a region with up to `spec.count` non-overlapping particles (seeded; the same
    /// spec gives the same particles). Stops early when `attempts_per_particle` random
    /// placements in a row fail. To fill to a solid volume fraction: [`World::fill_pack`].
    pub fn fill(&mut self, spec: &FillSpec) -> Result<FillReport, Error> {
        spec.region.validate()?;
        self.validate_spec(&spec.particle)?;
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        let attempts = if spec.attempts_per_particle == 0 {
            100
        } else {
            spec.attempts_per_particle
        };
        let (n, m, _) = self.insert_batch(
            &spec.region,
            &spec.particle,
            spec.count,
            f64::INFINITY,
            spec.velocity_m_s,
            &mut rng,
            attempts,
        );
        Ok(FillReport {
            inserted: n,
            mass_kg: m,
        })
    }

    /// Adds a pour source that inserts particles every `interval_steps` at `mass_rate_kg_s`
    /// until `total_mass_kg`.
    pub fn add_source(&mut self, src: Source) -> Result<SourceId, Error> {
        src.region.validate()?;
        self.validate_spec(&src.particle)?;
        if !(src.mass_rate_kg_s.is_finite() && src.mass_rate_kg_s > 0.0) {
            return Err(Error::InvalidParameter {
                field: "source.mass_rate_kg_s".into(),
                value: src.mass_rate_kg_s,
                reason: "must be > 0".into(),
            });
        }
        if !(src.total_mass_kg >= 0.0) {
            return Err(Error::InvalidParameter {
                field: "source.total_mass_kg".into(),
                value: src.total_mass_kg,
                reason: "must be >= 0".into(),
            });
        }
        let mut spec = src;
        if spec.interval_steps == 0 {
            spec.interval_steps = 100;
        }
        self.sources.push(SourceState {
            rng: ChaCha8Rng::seed_from_u64(spec.seed),
            spec,
            start_time_s: self.time_s,
            inserted_kg: 0.0,
            failed_attempts: 0,
        });
        Ok(SourceId(self.sources.len() - 1))
    }

    /// Mass inserted by a source so far \[kg\].
    pub fn source_inserted_kg(&self, id: SourceId) -> Result<f64, Error> {
        self.sources
            .get(id.0)
            .map(|s| s.inserted_kg)
            .ok_or(Error::InvalidParameter {
                field: "source id".into(),
                value: id.0 as f64,
                reason: "unknown".into(),
            })
    }

    /// Deletes particles in discharge regions or outside the domain (after the drift), and
    /// runs due sources.
    pub(crate) fn apply_removals_and_sources(&mut self, after_drift: bool) {
        if after_drift {
            self.count_flows();
            self.check_exits();
        }
        if self.sources.is_empty() {
            return;
        }
        let mut sources = std::mem::take(&mut self.sources);
        for s in sources.iter_mut() {
            if self.steps % s.spec.interval_steps != 0 {
                continue;
            }
            let target = (s.spec.mass_rate_kg_s
                * (self.time_s - s.start_time_s + self.cfg.time_step_s))
                .min(s.spec.total_mass_kg)
                - s.inserted_kg;
            if target <= 0.0 {
                continue;
            }
            let (region, particle, vel) = (
                s.spec.region.clone(),
                s.spec.particle.clone(),
                s.spec.velocity_m_s,
            );
            let (_, m, failed) =
                self.insert_batch(&region, &particle, usize::MAX, target, vel, &mut s.rng, 50);
            s.inserted_kg += m;
            s.failed_attempts += failed;
        }
        self.sources = sources;
    }

    fn check_exits(&mut self) {
        let (lo, hi) = (self.cfg.domain_min_m, self.cfg.domain_max_m);
        let discharges = &self.discharges;
        let inside = |x: &V3, a: &V3, b: &V3| (0..3).all(|k| x[k] >= a[k] && x[k] <= b[k]);
        let p = &self.p;
        // the drift already scanned the free spheres (same tests, see `World::kick`)
        let free_out = match self.exit_scan.take() {
            Some(v) => v,
            None => (0..p.len()).into_par_iter().with_min_len(4096).any(|i| {
                p.body[i] == NO_BODY
                    && (!inside(&p.x[i], &lo, &hi)
                        || discharges.iter().any(|d| inside(&p.x[i], &d.min, &d.max)))
            }),
        };
        let any = free_out
            || self.bodies.iter().any(|b| {
                !inside(&b.x, &lo, &hi) || discharges.iter().any(|d| inside(&b.x, &d.min, &d.max))
            });
        if !any {
            return;
        }
        for i in 0..self.p.len() {
            if self.p.body[i] != NO_BODY || self.remove.get(i).copied().unwrap_or(false) {
                continue;
            }
            let x = self.p.x[i];
            let m = self.p.m[i];
            if !inside(&x, &lo, &hi) {
                self.stats.lost_mass_kg += m;
                self.stats.lost_count += 1;
                self.mark_remove(i);
                self.need_rebuild = true;
            } else if let Some(d) = self
                .discharges
                .iter_mut()
                .find(|d| inside(&x, &d.min, &d.max))
            {
                d.count += 1;
                d.mass_kg += m;
                self.mark_remove(i);
                self.need_rebuild = true;
            }
        }
        for bi in 0..self.bodies.len() {
            let (x, m, first) = (
                self.bodies[bi].x,
                self.bodies[bi].mass,
                self.bodies[bi].members[0] as usize,
            );
            if self.remove.get(first).copied().unwrap_or(false) {
                continue;
            }
            if !inside(&x, &lo, &hi) {
                self.stats.lost_mass_kg += m;
                self.stats.lost_count += 1;
                self.mark_remove(first);
                self.need_rebuild = true;
            } else if let Some(d) = self
                .discharges
                .iter_mut()
                .find(|d| inside(&x, &d.min, &d.max))
            {
                d.count += 1;
                d.mass_kg += m;
                self.mark_remove(first);
                self.need_rebuild = true;
            }
        }
    }
}
