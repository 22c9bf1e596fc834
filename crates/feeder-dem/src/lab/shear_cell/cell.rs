//! The cell in DEM: meshes, materials, filling, consolidation, shearing stage by stage.

use super::*;

/// One force sample.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ForceSample {
    lid_fz: f64,
    lid_tz: f64,
    base_fz: f64,
    base_tz: f64,
    lid_z: f64,
}

/// The cell world.
pub(super) struct Cell {
    world: World,
    kind: CellKind,
    opts: ShearCellOptions,
    lid: WallId,
    base: WallId,
    lid_z: f64,
    rho_p: f64,
    mass: Vec<f64>,
    /// The lid has reached half its target once (before: approach speed).
    approached: bool,
    /// Time integral of the relative force error since then \[s\].
    integral_s: f64,
    /// Current gravity \[m/s²\] (downwards).
    g: f64,
    /// The frictionless contact laws of a dense preparation.
    prep_table: Option<MaterialTable>,
}

pub(super) fn annulus(r0: f64, r1: f64, z: f64, n: usize) -> Result<TriMesh, dem::Error> {
    let mut t = vec![];
    for k in 0..n {
        let (a, b) = (
            std::f64::consts::TAU * k as f64 / n as f64,
            std::f64::consts::TAU * (k + 1) as f64 / n as f64,
        );
        let p = |r: f64, th: f64| Vec3::new(r * th.cos(), r * th.sin(), z);
        let (p0, p1, p2, p3) = (p(r0, a), p(r1, a), p(r1, b), p(r0, b));
        t.push([p0, p1, p2]);
        t.push([p0, p2, p3]);
    }
    TriMesh::from_triangle_soup(&t)
}

pub(super) fn cylinder(r: f64, z0: f64, z1: f64, n: usize) -> Result<TriMesh, dem::Error> {
    let mut t = vec![];
    for k in 0..n {
        let (a, b) = (
            std::f64::consts::TAU * k as f64 / n as f64,
            std::f64::consts::TAU * (k + 1) as f64 / n as f64,
        );
        let p = |th: f64, z: f64| Vec3::new(r * th.cos(), r * th.sin(), z);
        t.push([p(a, z0), p(b, z0), p(b, z1)]);
        t.push([p(a, z0), p(b, z1), p(a, z1)]);
    }
    TriMesh::from_triangle_soup(&t)
}

pub(super) fn vanes(r0: f64, r1: f64, z0: f64, z1: f64, n: usize) -> Result<TriMesh, dem::Error> {
    let mut t = vec![];
    for k in 0..n {
        let a = std::f64::consts::TAU * (k as f64 + 0.5) / n as f64;
        let p = |r: f64, z: f64| Vec3::new(r * a.cos(), r * a.sin(), z);
        t.push([p(r0, z0), p(r1, z0), p(r1, z1)]);
        t.push([p(r0, z0), p(r1, z1), p(r0, z1)]);
    }
    TriMesh::from_triangle_soup(&t)
}

/// Distance from p to the nearest vane plane (radial half-planes at the vane angles) \[m\].
pub(super) fn vane_distance(p: Vec3, n: usize) -> f64 {
    let th = p.y.atan2(p.x);
    let rho = p.x.hypot(p.y);
    let step = std::f64::consts::TAU / n as f64;
    let k = ((th / step) - 0.5).round();
    let dth = th - (k + 0.5) * step;
    rho * dth.sin().abs()
}

/// The cell's contact laws at friction `fr`: the feeder's coal, steel and rubber, a
/// frictionless wall for the rings and the gripping vanes (the coal–coal law on a steel
/// body); ids in the order coal, steel, rubber, smooth, grip.
pub(super) fn cell_materials(
    m: &LabMaterial,
    fr: &Friction,
) -> Result<(MaterialTable, [MaterialId; 5]), FeederDemError> {
    let (mut table, [coal, steel, rubber]) = materials(
        fr,
        m.coal_shear_modulus_pa,
        m.coal_density_kg_m3(),
        m.cohesion_energy_density_j_m3,
    )?;
    let st = table.material(steel)?.clone();
    let smooth = table.add_material(Material::new(
        "frictionless wall",
        st.poisson_ratio,
        st.shear_modulus_pa,
        st.density_kg_m3,
    ))?;
    // the gripping plates and vanes: the coal–coal contact law on a steel body
    let grip = table.add_material(Material::new(
        "shear-cell vanes",
        st.poisson_ratio,
        st.shear_modulus_pa,
        st.density_kg_m3,
    ))?;
    // wall–wall pairs never touch; every pair must be defined
    let ids: [MaterialId; 5] = [coal, steel, rubber, smooth, grip];
    for &a in &ids[1..] {
        for &b in &ids[1..] {
            table.set_interaction(a, b, Interaction::new(0.5, 0.5, 0.0))?;
        }
    }
    table.set_interaction(smooth, coal, Interaction::new(0.6, 0.0, 0.0))?;
    table.set_interaction(
        grip,
        coal,
        Interaction::new(0.6, fr.mu_s_coal_coal, fr.mu_r),
    )?;
    Ok((table, ids))
}

impl Cell {
    fn new(
        m: &LabMaterial,
        opts: &ShearCellOptions,
        kind: CellKind,
    ) -> Result<Self, FeederDemError> {
        let (table, [coal, steel, _, smooth, grip]) = cell_materials(m, &m.friction)?;
        let prep_table = if opts.dense_prep_time_s > 0.0 {
            let zero = Friction {
                mu_s_coal_coal: 0.0,
                mu_s_coal_steel: 0.0,
                mu_s_coal_rubber: 0.0,
                mu_r: 0.0,
            };
            Some(cell_materials(m, &zero)?.0)
        } else {
            None
        };
        let rho_p = table.material(coal)?.density_kg_m3;
        let dt = m.time_step_s(&table, coal)?;
        let (ri, ro, hv, nv, ns) = (
            opts.inner_radius_m,
            opts.outer_radius_m,
            opts.vane_height_m,
            opts.vane_count,
            opts.segments,
        );
        let bed = match kind {
            CellKind::Internal => opts.bed_height_m,
            CellKind::Wall => opts.wall_bed_height_m,
        };
        // a cubic lattice fill settles from ≈ 41 % to ≈ 60 % solids; with a dense preparation
        // a clump lattice (fewer solids: the clumps are spaced by their bounding diameter)
        // starts taller by the ratio of the sphere lattice's solid fraction to its own
        let loose = if prep_table.is_some() {
            let t = m.shape.template(1.0)?;
            let cell = (LATTICE_SPACING * m.shape.bounding_factor()).powi(3);
            (4.0 / 3.0 * std::f64::consts::PI / LATTICE_SPACING.powi(3)) / (t.volume_m3 / cell)
        } else {
            1.0
        };
        let h0 = loose * bed / 0.7 + 0.5 * m.radius_m;
        let ext = ro + 0.3;
        let mut cfg = WorldConfig::new(
            Vec3::new(-ext, -ext, -0.3),
            Vec3::new(ext, ext, h0 + hv + 0.5),
            dt,
        );
        cfg.skin_m = 0.25 * m.radius_m;
        let mut world = World::new(cfg, table)?;
        world.set_num_threads(m.threads)?;
        let lip = 0.02;
        world.add_mesh(cylinder(ri, -0.05, h0 + 0.3, ns)?, smooth)?;
        world.add_mesh(cylinder(ro, -0.05, h0 + 0.3, ns)?, smooth)?;
        let base = match kind {
            CellKind::Internal => {
                let mut b = annulus(ri - lip, ro + lip, 0.0, ns)?;
                b.append(&vanes(ri, ro, 0.0, hv, nv)?);
                world.add_mesh(b, grip)?
            }
            CellKind::Wall => world.add_mesh(annulus(ri - lip, ro + lip, 0.0, ns)?, steel)?,
        };
        let mut l = annulus(ri - lip, ro + lip, h0, ns)?;
        l.append(&vanes(ri, ro, h0 - hv, h0, nv)?);
        let lid = world.add_mesh(l, grip)?;
        for w in [lid, base] {
            world.set_torque_reference(w, Vec3::zeros())?;
        }
        let mut c = Self {
            world,
            kind,
            opts: opts.clone(),
            lid,
            base,
            lid_z: h0,
            rho_p,
            mass: vec![],
            approached: false,
            integral_s: 0.0,
            g: G,
            prep_table,
        };
        c.fill(m, coal, h0)?;
        c.mass = sphere_mass_shares(&c.world);
        Ok(c)
    }

    /// Cubic lattice (spacing [`LATTICE_SPACING`] × bounding radius, odd layers offset by half a spacing,
    /// jitter 1 % of R) in the annulus between the base (its vanes) and the lid (its vanes),
    /// radii uniform in [(1 − spread) R, R] as the feeder's fill.
    fn fill(&mut self, m: &LabMaterial, coal: MaterialId, h0: f64) -> Result<(), FeederDemError> {
        let o = &self.opts;
        let mut rng = Lcg(m.seed ^ 0x5eed_ce11_0000_0001 ^ (self.kind as u64).wrapping_mul(0x9e37));
        let template = if m.shape.is_clump() {
            Some(self.world.add_clump_template(m.shape.template(1.0)?))
        } else {
            None
        };
        let rb = m.bounding_radius_m();
        let d = LATTICE_SPACING * rb;
        let clear = rb + 0.005;
        let n = ((o.outer_radius_m + d) / d).ceil() as i64;
        let nz = ((h0 - 2.0 * clear) / d).floor().max(0.0) as i64 + 1;
        let hv = o.vane_height_m;
        for k in 0..nz {
            let z = clear + k as f64 * d;
            if z > h0 - clear {
                break;
            }
            let off = if k % 2 == 1 { 0.5 * d } else { 0.0 };
            for i in -n..=n {
                for j in -n..=n {
                    let p = Vec3::new(
                        i as f64 * d + off + 0.01 * m.radius_m * (2.0 * rng.unit() - 1.0),
                        j as f64 * d + off + 0.01 * m.radius_m * (2.0 * rng.unit() - 1.0),
                        z,
                    );
                    let rho = p.x.hypot(p.y);
                    if rho < o.inner_radius_m + clear || rho > o.outer_radius_m - clear {
                        continue;
                    }
                    let near_base_vane = self.kind == CellKind::Internal && z < hv + clear;
                    let near_lid_vane = z > h0 - hv - clear;
                    if (near_base_vane || near_lid_vane) && vane_distance(p, o.vane_count) < clear {
                        continue;
                    }
                    let r = m.radius_m * (1.0 - m.radius_spread * rng.unit());
                    match template {
                        Some(t) => {
                            let q = rng.rotation();
                            self.world
                                .add_clump(t, r, p, q, Vec3::zeros(), Vec3::zeros(), coal)?;
                        }
                        None => {
                            self.world
                                .add_sphere(p, Vec3::zeros(), Vec3::zeros(), r, coal)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn sample(&self) -> Result<ForceSample, FeederDemError> {
        let lf = self.world.wall_force(self.lid)?;
        let lt = self.world.wall_torque(self.lid)?;
        let bf = self.world.wall_force(self.base)?;
        let bt = self.world.wall_torque(self.base)?;
        Ok(ForceSample {
            lid_fz: lf.z,
            lid_tz: lt.z,
            base_fz: -bf.z,
            base_tz: bt.z,
            lid_z: self.lid_z,
        })
    }

    /// Sets the lid's vertical speed from the servo law and the base's rotation.
    fn servo(&mut self, target_n: f64, omega: f64) -> Result<(), FeederDemError> {
        let f = self.world.wall_force(self.lid)?.z;
        let e = ((target_n - f) / target_n).clamp(-1.0, 1.0);
        if f >= 0.5 * target_n {
            self.approached = true;
        }
        let h = self.world.time_step_s() * SAMPLE_STEPS as f64;
        let vz = if !self.approached {
            -APPROACH_SPEED_M_S
        } else {
            // proportional-integral: the integral removes the offset a steadily compacting
            // or dilating bed would leave with a proportional servo alone
            self.integral_s = (self.integral_s + e * h).clamp(-SERVO_TI_S, SERVO_TI_S);
            -self.opts.servo_gain_m_s * (e + self.integral_s / SERVO_TI_S)
        };
        self.world.set_wall_motion(
            self.lid,
            MeshMotion {
                velocity_m_s: Vec3::new(0.0, 0.0, vz),
                ..Default::default()
            },
        )?;
        self.world.set_wall_motion(
            self.base,
            MeshMotion {
                angular_velocity_rad_s: Vec3::new(0.0, 0.0, omega),
                ..Default::default()
            },
        )?;
        self.lid_z += vz * h;
        Ok(())
    }

    /// Bin edges of the profiles: bins of R/2 from the base to the lid plate.
    fn bins(&self, r: f64) -> (f64, usize) {
        let w = 0.5 * r;
        (w, ((self.lid_z / w).ceil() as usize).max(1))
    }

    /// Adds the current mass per z bin \[kg\] and the azimuthal velocity (sum of u, count).
    fn profile_add(
        &self,
        w: f64,
        mass: &mut [f64],
        u: &mut [(f64, f64)],
        roll: &mut (f64, f64),
        omega: f64,
    ) {
        let x = self.world.positions();
        let v = self.world.velocities();
        let om = self.world.angular_velocities();
        let r = self.world.radii();
        let nb = mass.len();
        for i in 0..x.len() {
            let vol = dem::sphere_volume_m3(r[i]);
            let lo = (((x[i].z - r[i]) / w).floor().max(0.0) as usize).min(nb - 1);
            let hi = (((x[i].z + r[i]) / w).floor().max(0.0) as usize).min(nb - 1);
            for (k, mk) in mass.iter_mut().enumerate().take(hi + 1).skip(lo) {
                let f = sphere_slab_volume_m3(x[i].z, r[i], k as f64 * w, (k + 1) as f64 * w) / vol;
                *mk += f * self.mass[i];
            }
            let rho = x[i].x.hypot(x[i].y);
            if rho > 0.0 && omega != 0.0 {
                let vt = (-x[i].y * v[i].x + x[i].x * v[i].y) / rho;
                let b = ((x[i].z / w).floor().max(0.0) as usize).min(nb - 1);
                u[b].0 += vt / (omega * rho);
                u[b].1 += 1.0;
                if x[i].z < 1.5 * r[i] {
                    let vs = om[i].cross(&Vec3::new(0.0, 0.0, -r[i]));
                    roll.0 += (-x[i].y * vs.x + x[i].x * vs.y) / rho / (omega * rho);
                    roll.1 += 1.0;
                }
            }
        }
    }

    fn run_steps(
        &mut self,
        n_samples: u64,
        target_pa: f64,
        omega: f64,
        bar: Option<&ProgressBar>,
        t0_bar: f64,
        mut each: impl FnMut(&Self, u64) -> Result<(), FeederDemError>,
    ) -> Result<Vec<ForceSample>, FeederDemError> {
        let target_n = target_pa * self.opts.area_m2();
        let mut out = Vec::with_capacity(n_samples as usize);
        for k in 0..n_samples {
            self.servo(target_n, omega)?;
            self.world.run(SAMPLE_STEPS);
            out.push(self.sample()?);
            each(self, k)?;
            if let Some(b) = bar {
                if k % 50 == 0 {
                    let t =
                        t0_bar + (k + 1) as f64 * SAMPLE_STEPS as f64 * self.world.time_step_s();
                    b.set_position((t * 1000.0) as u64);
                    b.set_message(format!(
                        "{:?} σ★ {:.0} kPa, {} spheres",
                        self.kind,
                        target_pa / 1e3,
                        self.world.sphere_count()
                    ));
                }
            }
        }
        Ok(out)
    }
}

/// Runs one test (all levels on one bed).
pub fn run_test(
    m: &LabMaterial,
    opts: &ShearCellOptions,
    kind: CellKind,
    bar: Option<&ProgressBar>,
    bar_offset_s: f64,
) -> Result<ShearTest, FeederDemError> {
    opts.validate(m)?;
    let wall0 = Instant::now();
    let mut c = Cell::new(m, opts, kind)?;
    let dt = c.world.time_step_s();
    let per = |t: f64| ((t / (dt * SAMPLE_STEPS as f64)).round() as u64).max(1);
    let omega = opts.omega_rad_s();
    let area = opts.area_m2();
    let j = opts.polar_moment_m3();
    let r_nom = m.radius_m;
    let d_mean = 2.0 * r_nom * (1.0 - 0.5 * m.radius_spread);
    let mut t_bar = bar_offset_s;
    // the dense preparation (frictionless; only if asked), then the consolidation at the
    // test's friction; base at rest, lid servoed to the first level
    for (prep, time) in [
        (true, opts.dense_prep_time_s),
        (false, opts.consolidation_time_s),
    ] {
        // the test's contact laws, put back after the preparation
        let test_table = if prep {
            let Some(t) = c.prep_table.clone() else {
                continue;
            };
            let test = c.world.materials().clone();
            c.world.set_materials(t)?;
            Some(test)
        } else {
            None
        };
        c.run_steps(
            per(time),
            opts.normal_stresses_pa[0],
            0.0,
            bar,
            t_bar,
            |_, _| Ok(()),
        )?;
        if let Some(t) = test_table {
            c.world.set_materials(t)?;
        }
        t_bar += time;
    }
    if !opts.shear_gravity {
        c.world.set_gravity(Vec3::zeros());
        c.g = 0.0;
    }
    let mut stages = vec![];
    for (k, &target) in opts.normal_stresses_pa.iter().enumerate() {
        let t_stage = if k == 0 {
            opts.first_stage_time_s
        } else {
            opts.stage_time_s
        };
        let n = per(t_stage);
        let n_win = ((n as f64 * opts.steady_fraction).round() as u64).clamp(1, n);
        let win0 = n - n_win;
        let every = ((PROFILE_INTERVAL_S / (dt * SAMPLE_STEPS as f64)).round() as u64).max(1);
        let (w, nb) = c.bins(r_nom);
        let nb = nb + 4;
        let mut mass = vec![0.0; nb];
        let mut u = vec![(0.0, 0.0); nb];
        let mut roll = (0.0, 0.0);
        let mut n_prof = 0usize;
        let samples = c.run_steps(n, target, omega, bar, t_bar, |cell, s| {
            if s >= win0 && (s - win0) % every == 0 {
                cell.profile_add(w, &mut mass, &mut u, &mut roll, omega);
                n_prof += 1;
            }
            Ok(())
        })?;
        t_bar += t_stage;
        let win = &samples[win0 as usize..];
        let np = n_prof.max(1) as f64;
        for x in mass.iter_mut() {
            *x /= np;
        }
        let weight_total: f64 = mass.iter().sum::<f64>() * c.g;
        let lid_fz: Vec<f64> = win.iter().map(|s| s.lid_fz).collect();
        let lid_z = win.iter().map(|s| s.lid_z).sum::<f64>() / win.len() as f64;
        let (lid_f, _, _) = block_stats(&lid_fz);
        let profile: Vec<(f64, f64)> = u
            .iter()
            .enumerate()
            .filter(|(_, (_, c))| *c > 0.0)
            .map(|(k, (s, c))| ((k as f64 + 0.5) * w, s / c))
            .collect();
        let bed_top = lid_z;
        let bed_bottom = 0.0;
        let bed_density = mass.iter().sum::<f64>() / (area * (bed_top - bed_bottom));
        let hv = opts.vane_height_m;
        // the shear zone (internal) and the measuring plane
        let (band_z, band_lo, band_hi) = match kind {
            CellKind::Internal => {
                let inner: Vec<(f64, f64)> = profile
                    .iter()
                    .copied()
                    .filter(|(z, _)| *z > hv && *z < lid_z - hv)
                    .collect();
                // from the top down: first crossing of u = 1/2
                let mut zb = None;
                for p in inner.windows(2).rev() {
                    let ((z0, u0), (z1, u1)) = (p[0], p[1]);
                    if (u0 - 0.5) * (u1 - 0.5) <= 0.0 && u0 != u1 {
                        zb = Some(z0 + (0.5 - u0) * (z1 - z0) / (u1 - u0));
                        break;
                    }
                }
                let zb = zb.unwrap_or_else(|| {
                    if inner.iter().all(|p| p.1 > 0.5) {
                        lid_z - hv
                    } else {
                        hv
                    }
                });
                let mut lo = zb;
                let mut hi = zb;
                for &(z, uu) in &profile {
                    if uu > 0.1 && uu < 0.9 && z > hv && z < lid_z - hv {
                        lo = lo.min(z - 0.5 * w);
                        hi = hi.max(z + 0.5 * w);
                    }
                }
                if hi - lo < 4.0 * w {
                    lo = zb - 2.0 * w;
                    hi = zb + 2.0 * w;
                }
                (zb, lo.max(0.0), hi.min(lid_z))
            }
            CellKind::Wall => (0.0, 0.0, 4.0 * w),
        };
        let mass_between = |a: f64, b: f64| -> f64 {
            mass.iter()
                .enumerate()
                .map(|(k, mk)| {
                    let (z0, z1) = (k as f64 * w, (k + 1) as f64 * w);
                    let o = (z1.min(b) - z0.max(a)).max(0.0);
                    mk * o / w
                })
                .sum()
        };
        let band_density = mass_between(band_lo, band_hi) / (area * (band_hi - band_lo));
        let weight_above = mass_between(band_z, f64::INFINITY) * c.g;
        let (sig, tau): (Vec<f64>, Vec<f64>) = match kind {
            CellKind::Internal => win
                .iter()
                .map(|s| ((s.lid_fz + weight_above) / area, s.lid_tz / j))
                .unzip(),
            CellKind::Wall => win
                .iter()
                .map(|s| (s.base_fz / area, -s.base_tz / j))
                .unzip(),
        };
        let history: Vec<(f64, f64)> = {
            let nb = 20.min(samples.len());
            let bl = samples.len() / nb;
            let ts = dt * SAMPLE_STEPS as f64;
            (0..nb)
                .map(|k| {
                    let part = &samples[k * bl..(k + 1) * bl];
                    let (ss, tt) = part.iter().fold((0.0, 0.0), |(a, b), s| match kind {
                        CellKind::Internal => {
                            (a + s.lid_fz + weight_above, b + s.lid_tz / j * area)
                        }
                        CellKind::Wall => (a + s.base_fz, b - s.base_tz / j * area),
                    });
                    (((k as f64 + 0.5) * bl as f64) * ts, tt / ss)
                })
                .collect()
        };
        let ratio_series: Vec<f64> = sig
            .iter()
            .zip(&tau)
            .map(|(s, t)| t / s.max(f64::MIN_POSITIVE))
            .collect();
        let (s_mean, _, _) = block_stats(&sig);
        let (t_mean, _, _) = block_stats(&tau);
        let (_, r_se, r_drift) = block_stats(&ratio_series);
        let ratio = t_mean / s_mean;
        let angle = ratio.atan().to_degrees();
        let angle_se = (r_se / (1.0 + ratio * ratio)).to_degrees();
        let base_f = win.iter().map(|s| s.base_fz).sum::<f64>() / win.len() as f64;
        let lid_t = win.iter().map(|s| s.lid_tz).sum::<f64>() / win.len() as f64;
        let base_t = win.iter().map(|s| s.base_tz).sum::<f64>() / win.len() as f64;
        let thickness = match kind {
            CellKind::Internal => band_hi - band_lo,
            CellKind::Wall => d_mean,
        };
        let gamma_dot = opts.shear_speed_m_s / thickness.max(d_mean);
        stages.push(ShearStage {
            target_pa: target,
            lid_pa: lid_f / area,
            sigma_pa: s_mean,
            tau_pa: t_mean,
            ratio,
            ratio_se: r_se,
            ratio_drift: r_drift,
            angle_deg: angle,
            angle_se_deg: angle_se,
            band_z_m: band_z,
            band_thickness_m: thickness,
            band_density_kg_m3: band_density,
            bed_density_kg_m3: bed_density,
            inertial_number: gamma_dot * d_mean / (s_mean / c.rho_p).sqrt(),
            weight_balance: base_f / (lid_f + weight_total),
            torque_balance: -base_t / lid_t,
            lid_z_m: lid_z,
            profile,
            base_roll: roll.0 / roll.1.max(1.0),
            history,
        });
    }
    Ok(ShearTest {
        kind,
        spheres: c.world.sphere_count(),
        time_step_s: dt,
        simulated_s: c.world.time_s(),
        wall_s: wall0.elapsed().as_secs_f64(),
        stages,
    })
}
