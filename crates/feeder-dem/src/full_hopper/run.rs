//! The full-hopper DEM itself: its layout and band forces, the run to rest, the result
//! cache and the outlet pressure it gives the feeder DEM's servo.

use super::*;

/// One wall band (its meshes and its height range).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Band {
    /// Lower cut level \[m\].
    pub z_lo_m: f64,
    /// Upper cut level \[m\].
    pub z_hi_m: f64,
    /// Both side walls in the band (none above the side-wall top).
    pub side: Option<WallId>,
    /// Both end walls in the band.
    pub end: WallId,
}

/// Wall ids of the world.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FullHopperLayout {
    /// Bands from the floor up.
    pub bands: Vec<Band>,
    /// Floor (belt at rest).
    pub floor: WallId,
    /// Coal material.
    pub coal: MaterialId,
}

/// Averaged vertical support of one band at rest.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BandForce {
    /// Lower cut level \[m\].
    pub z_lo_m: f64,
    /// Upper cut level \[m\].
    pub z_hi_m: f64,
    /// Upward force of the side walls on the material (−Fz of the walls) \[N\].
    pub side_n: f64,
    /// Upward force of the end walls on the material \[N\].
    pub end_n: f64,
}

/// One level of the measured profile.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ProfilePoint {
    /// Height above the outlet plane \[m\].
    pub z_m: f64,
    /// Interior width 2a(z) \[m\].
    pub width_m: f64,
    /// Weight of the particles whose centres lie above z \[N\].
    pub weight_above_n: f64,
    /// Vertical support of the walls above z \[N\].
    pub walls_above_n: f64,
    /// DEM mean vertical stress pv(z) = (W − walls)/A(z) \[Pa\].
    pub pv_dem_pa: f64,
    /// Hydrostatic γ_DEM·(z_eq − z) at the DEM's own bulk weight and equivalent level \[Pa\].
    pub pv_hydrostatic_pa: f64,
}

/// What the run measured (pure DEM; the analytic columns come from [`Comparison`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FullHopperResult {
    /// Spheres.
    pub particles: usize,
    /// Particle mass \[kg\].
    pub mass_kg: f64,
    /// Nominal radius \[m\].
    pub radius_m: f64,
    /// Time step \[s\].
    pub time_step_s: f64,
    /// Δt / T_R.
    pub time_step_fraction: f64,
    /// Simulated time \[s\].
    pub simulated_s: f64,
    /// Wall time of the fill and settle \[s\] (of the run that made the checkpoint).
    pub wall_time_s: f64,
    /// Kinetic energy at the end / (N·m̄·g·r̄).
    pub ke_ratio: f64,
    /// Total weight W \[N\].
    pub weight_n: f64,
    /// Floor force (the outlet load Vf at rest) \[N\].
    pub floor_n: f64,
    /// Vertical support of all walls \[N\].
    pub walls_n: f64,
    /// … of the side walls \[N\].
    pub side_walls_n: f64,
    /// … of the end walls \[N\].
    pub end_walls_n: f64,
    /// W − walls − floor \[N\] (0 in static equilibrium).
    pub residual_n: f64,
    /// Outlet area wo·Lh \[m²\].
    pub outlet_area_m2: f64,
    /// pvod = floor force / outlet area \[Pa\].
    pub pvod_pa: f64,
    /// DEM bulk weight γ_DEM (weight / volume of the wedge, or the lower half of a bin)
    /// \[N/m³\].
    pub bulk_weight_n_m3: f64,
    /// Equivalent level: the material above the wedge spread level over its top \[m\].
    pub equivalent_level_m: f64,
    /// Profile from the floor up.
    pub profile: Vec<ProfilePoint>,
    /// Band forces from the floor up.
    pub bands: Vec<BandForce>,
    /// Particles lost from the domain \[kg\].
    pub lost_kg: f64,
}

impl FullHopperResult {
    /// The profile point at level z (nearest) \[m\].
    pub fn at(&self, z: f64) -> Option<&ProfilePoint> {
        self.profile
            .iter()
            .min_by(|a, b| (a.z_m - z).abs().total_cmp(&(b.z_m - z).abs()))
    }
}

/// The full-hopper DEM.
#[derive(Debug)]
pub struct FullHopper {
    /// The world.
    pub world: World,
    /// Its spec.
    pub spec: FullHopperSpec,
    /// Wall ids.
    pub layout: FullHopperLayout,
}

pub(super) fn quad(tris: &mut Vec<[Vec3; 3]>, a: Vec3, b: Vec3, c: Vec3, d: Vec3) {
    tris.push([a, b, c]);
    tris.push([a, c, d]);
}

impl FullHopper {
    /// Builds the walls (banded), the floor and the first lattice fill.
    pub fn new(spec: &FullHopperSpec) -> Result<Self, FeederDemError> {
        spec.validate()?;
        let (mut table, [coal, steel, rubber]) = materials(
            &spec.friction,
            spec.coal_shear_modulus_pa,
            spec.coal_density_kg_m3(),
            spec.cohesion_energy_density_j_m3,
        )?;
        let st = table.material(steel)?.clone();
        let smooth = table.add_material(Material::new(
            "steel (frictionless)",
            st.poisson_ratio,
            st.shear_modulus_pa,
            st.density_kg_m3,
        ))?;
        let fr = &spec.friction;
        table.set_interaction(smooth, coal, Interaction::new(0.22, 0.0, 0.0))?;
        for m in [steel, rubber, smooth] {
            table.set_interaction(smooth, m, Interaction::new(0.5, fr.mu_s_coal_coal, fr.mu_r))?;
        }
        let r_min = spec.radius_m * (1.0 - spec.radius_spread);
        let dt = spec.time_step_fraction * table.material(coal)?.rayleigh_time_s(r_min);
        let d2 = 0.5 * spec.top_width_m() + 1.0;
        let mut cfg = WorldConfig::new(
            Vec3::new(-1.0, -d2, -1.0),
            Vec3::new(spec.length_m + 1.0, d2, spec.apex_m() + 2.0),
            dt,
        );
        cfg.skin_m = 0.25 * spec.radius_m;
        let mut world = World::new(cfg, table)?;
        world.set_num_threads(spec.threads)?;
        let mat = |w: WallFriction| match w {
            WallFriction::Steel => steel,
            WallFriction::Frictionless => smooth,
        };
        let levels = spec.levels_m();
        let (l, ta) = (spec.length_m, spec.half_angle_rad.tan());
        let r_mean = spec.radius_m * (1.0 - 0.5 * spec.radius_spread);
        let alpha = spec.half_angle_rad;
        // a sphere touches an inclined wall r·sin α below its centre: shift the side seams
        let seam = |z: f64| {
            if z > 1e-9 && z < spec.wedge_height_m - 1e-9 {
                (z - r_mean * alpha.sin()).max(0.5 * z)
            } else {
                z
            }
        };
        let v = Vec3::new;
        let mut bands = vec![];
        for w in levels.windows(2) {
            let (za, zb) = (w[0], w[1]);
            let side = if zb <= spec.side_top_m() + 1e-9 {
                let (sa, sb) = (seam(za), seam(zb));
                let (aa, ab) = (spec.half_width_m(sa), spec.half_width_m(sb));
                let mut t = vec![];
                for s in [-1.0, 1.0] {
                    quad(
                        &mut t,
                        v(0.0, s * aa, sa),
                        v(l, s * aa, sa),
                        v(l, s * ab, sb),
                        v(0.0, s * ab, sb),
                    );
                }
                Some(world.add_mesh(TriMesh::from_triangle_soup(&t)?, mat(spec.side_walls))?)
            } else {
                None
            };
            let (aa, ab) = (spec.half_width_m(za), spec.half_width_m(zb));
            let mut t = vec![];
            for x in [0.0, l] {
                quad(
                    &mut t,
                    v(x, -aa, za),
                    v(x, aa, za),
                    v(x, ab, zb),
                    v(x, -ab, zb),
                );
            }
            let end = world.add_mesh(TriMesh::from_triangle_soup(&t)?, mat(spec.end_walls))?;
            bands.push(Band {
                z_lo_m: za,
                z_hi_m: zb,
                side,
                end,
            });
        }
        let _ = ta;
        let m = 0.05;
        let a0 = spec.half_width_m(0.0) + m;
        let floor = world.add_mesh(TriMesh::rectangle_z(-m, l + m, -a0, a0, 0.0)?, rubber)?;
        let mut h = Self {
            world,
            spec: spec.clone(),
            layout: FullHopperLayout { bands, floor, coal },
        };
        h.top_up(0)?;
        Ok(h)
    }

    /// Whether a sphere centre p (with clearance `inset`) lies in the nominal material space.
    fn inside(&self, p: Vec3, inset: f64) -> bool {
        let s = &self.spec;
        let cos_a = s.half_angle_rad.cos();
        p.x >= inset
            && p.x <= s.length_m - inset
            && p.z >= inset
            && p.y.abs() <= s.half_width_m(p.z) - inset / cos_a
            && p.z <= s.surface_m(p.y) - 0.5 * s.radius_m
    }

    /// Lattice fill (spacing 2.06 R, odd layers offset by half a spacing, jitter 1 % of R as
    /// the slice, random velocities ±√(g·R)) of the nominal material
    /// space above the current material in each lattice column (3 × 3 neighbourhood):
    /// round 0 fills the empty hopper, later rounds top up what the settling left. Returns
    /// the spheres added.
    pub fn top_up(&mut self, round: usize) -> Result<usize, FeederDemError> {
        let s = self.spec.clone();
        let r = s.radius_m;
        let d = 2.0 * r * 1.03;
        let nx = (s.length_m / d).floor() as usize;
        let ny = (s.top_width_m() / d).floor() as usize + 1;
        let nz = ((s.apex_m() + r) / d).ceil() as usize;
        let y0 = -0.5 * (ny - 1) as f64 * d;
        // highest sphere top per column
        let mut top = vec![f64::NEG_INFINITY; nx * ny];
        for (p, ri) in self.world.positions().iter().zip(self.world.radii()) {
            let i = ((p.x / d).floor().max(0.0) as usize).min(nx.saturating_sub(1));
            let j = (((p.y - y0) / d).round().max(0.0) as usize).min(ny - 1);
            let t = &mut top[j * nx + i];
            *t = t.max(p.z + ri);
        }
        let mut rng = crate::model::Lcg(
            0x9e37_79b9_7f4a_7c15
                ^ (round as u64).wrapping_mul(0x2545_f491)
                ^ s.seed.wrapping_mul(0x9e37_79b9),
        );
        let mut added = 0;
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    // odd layers shifted by half a spacing in x and y: each sphere falls into
                    // a hollow of the layer below (diagonal contacts, a denser random packing
                    // than the cubic stack)
                    let off = if k % 2 == 1 { 0.5 * d } else { 0.0 };
                    let p = Vec3::new(
                        (i as f64 + 0.5) * d + off + 0.01 * r * (2.0 * rng.unit() - 1.0),
                        y0 + j as f64 * d + off + 0.01 * r * (2.0 * rng.unit() - 1.0),
                        (k as f64 + 0.5) * d,
                    );
                    let scale = 1.0 - s.radius_spread * rng.unit();
                    if !self.inside(p, r + 0.005) {
                        continue;
                    }
                    let mut below = f64::NEG_INFINITY;
                    for jj in j.saturating_sub(1)..=(j + 1).min(ny - 1) {
                        for ii in i.saturating_sub(1)..=(i + 1).min(nx - 1) {
                            below = below.max(top[jj * nx + ii]);
                        }
                    }
                    if p.z - r < below + 0.03 * r {
                        continue;
                    }
                    // random velocity (±√(g·R) per component): the collisions break the
                    // lattice into a random packing (a cubic stack in a prismatic bin
                    // would settle as vertical columns with no lateral stress, K ≈ 0)
                    let vj = (G * r).sqrt();
                    let vel = Vec3::new(
                        vj * (2.0 * rng.unit() - 1.0),
                        vj * (2.0 * rng.unit() - 1.0),
                        vj * (2.0 * rng.unit() - 1.0),
                    );
                    self.world
                        .add_sphere(p, vel, Vec3::zeros(), r * scale, self.layout.coal)?;
                    added += 1;
                }
            }
        }
        Ok(added)
    }

    /// Σ½mv² / (N·m̄·g·r̄) (translational; [`crate::model::ke_ratio`]).
    pub fn ke_ratio(&self) -> f64 {
        crate::model::ke_ratio(&self.world)
    }

    /// Runs whole steps covering `dt_s`.
    fn run_for(&mut self, dt_s: f64) {
        let n = ((dt_s / self.world.time_step_s()).round() as u64).max(1);
        self.world.run(n);
    }

    /// Fill rounds, settling until at rest (or `settle_max_s`), then the measurement
    /// averaged over `average_s`. `bar` shows the simulated time in ms.
    pub fn settle_and_measure(
        &mut self,
        bar: Option<&ProgressBar>,
    ) -> Result<FullHopperResult, FeederDemError> {
        let t0 = Instant::now();
        let s = self.spec.clone();
        let chunk = 0.05;
        let show = |h: &Self, stage: &str| {
            if let Some(b) = bar {
                b.set_position((h.world.time_s() * 1e3) as u64);
                b.set_message(format!(
                    "{stage} · {} particles · KE/(N·m·g·r) {:.1e}",
                    h.world.sphere_count(),
                    h.ke_ratio()
                ));
            }
        };
        for round in 0..=s.top_up_rounds {
            if round > 0 {
                self.top_up(round)?;
            }
            let t_end = self.world.time_s() + s.round_time_s;
            while self.world.time_s() < t_end - 1e-9 {
                self.run_for(chunk);
                show(
                    self,
                    &format!("fill round {}/{}", round + 1, s.top_up_rounds + 1),
                );
            }
        }
        let t_settle = self.world.time_s();
        loop {
            self.run_for(chunk);
            show(self, "settle");
            let t = self.world.time_s() - t_settle;
            if (t >= s.settle_min_s && self.ke_ratio() < s.ke_tolerance) || t >= s.settle_max_s {
                break;
            }
        }
        let res = self.measure(bar)?;
        Ok(FullHopperResult {
            wall_time_s: t0.elapsed().as_secs_f64(),
            ..res
        })
    }

    /// Averages the wall forces over `average_s` and evaluates the static balance.
    pub fn measure(
        &mut self,
        bar: Option<&ProgressBar>,
    ) -> Result<FullHopperResult, FeederDemError> {
        let s = self.spec.clone();
        let nb = self.layout.bands.len();
        let mut side = vec![0.0; nb];
        let mut end = vec![0.0; nb];
        let mut floor = 0.0;
        let steps = ((s.average_s / self.world.time_step_s()).round() as u64).max(1);
        for k in 0..steps {
            self.world.step();
            for (b, band) in self.layout.bands.iter().enumerate() {
                if let Some(w) = band.side {
                    side[b] -= self.world.wall_force(w)?.z;
                }
                end[b] -= self.world.wall_force(band.end)?.z;
            }
            floor -= self.world.wall_force(self.layout.floor)?.z;
            if k % 200 == 0
                && let Some(b) = bar
            {
                b.set_position((self.world.time_s() * 1e3) as u64);
                b.set_message("measuring the forces at rest");
            }
        }
        let n = steps as f64;
        side.iter_mut().for_each(|f| *f /= n);
        end.iter_mut().for_each(|f| *f /= n);
        floor /= n;
        let w = &self.world;
        let masses: Vec<f64> = (0..w.sphere_count()).map(|i| w.mass_of(i)).collect();
        let weight_above = |z: f64| -> f64 {
            w.positions()
                .iter()
                .zip(&masses)
                .filter(|(p, _)| p.z > z)
                .map(|(_, m)| m * G)
                .sum()
        };
        let weight: f64 = masses.iter().sum::<f64>() * G;
        let bands: Vec<BandForce> = self
            .layout
            .bands
            .iter()
            .enumerate()
            .map(|(b, band)| BandForce {
                z_lo_m: band.z_lo_m,
                z_hi_m: band.z_hi_m,
                side_n: side[b],
                end_n: end[b],
            })
            .collect();
        let side_walls: f64 = side.iter().sum();
        let end_walls: f64 = end.iter().sum();
        // bulk weight: the wedge (or, for a bin, its lower half), always full
        let z_ref = if s.wedge_height_m > 2.0 * s.radius_m {
            s.wedge_height_m
        } else {
            0.5 * s.vertical_top_m()
        };
        let w_ref_above = weight_above(z_ref);
        let gamma = (weight - w_ref_above) / s.volume_below_m3(z_ref);
        let z_eq = z_ref + w_ref_above / (gamma * s.area_m2(z_ref));
        let mut profile = vec![];
        for band_lo in bands.iter().map(|b| b.z_lo_m) {
            let z = band_lo;
            let walls_above: f64 = bands
                .iter()
                .filter(|b| b.z_lo_m >= z - 1e-9)
                .map(|b| b.side_n + b.end_n)
                .sum();
            let wa = weight_above(z);
            let area = s.area_m2(z);
            profile.push(ProfilePoint {
                z_m: z,
                width_m: 2.0 * s.half_width_m(z),
                weight_above_n: wa,
                walls_above_n: walls_above,
                pv_dem_pa: (wa - walls_above) / area,
                pv_hydrostatic_pa: (gamma * (z_eq - z)).max(0.0),
            });
            if z >= s.vertical_top_m() - 1e-9 {
                break;
            }
        }
        let area0 = s.area_m2(0.0);
        let tr = w.rayleigh_time_s().unwrap_or(f64::NAN);
        Ok(FullHopperResult {
            particles: w.sphere_count(),
            mass_kg: weight / G,
            radius_m: s.radius_m,
            time_step_s: w.time_step_s(),
            time_step_fraction: w.time_step_s() / tr,
            simulated_s: w.time_s(),
            wall_time_s: 0.0,
            ke_ratio: self.ke_ratio(),
            weight_n: weight,
            floor_n: floor,
            walls_n: side_walls + end_walls,
            side_walls_n: side_walls,
            end_walls_n: end_walls,
            residual_n: weight - side_walls - end_walls - floor,
            outlet_area_m2: area0,
            pvod_pa: floor / area0,
            bulk_weight_n_m3: gamma,
            equivalent_level_m: z_eq,
            profile,
            bands,
            lost_kg: w.contact_stats().lost_mass_kg,
        })
    }

    /// Checkpoint: meta (spec, layout, result) + world.
    pub fn save(&self, result: &FullHopperResult) -> Result<Vec<u8>, FeederDemError> {
        let meta = serde_json::to_vec(&(&self.spec, &self.layout, result))
            .map_err(|e| FeederDemError::Checkpoint(e.to_string()))?;
        let mut out = (meta.len() as u64).to_le_bytes().to_vec();
        out.extend_from_slice(&meta);
        out.extend_from_slice(&self.world.save_checkpoint()?);
        Ok(out)
    }

    /// Restores a checkpoint written by [`FullHopper::save`].
    pub fn load(bytes: &[u8], threads: usize) -> Result<(Self, FullHopperResult), FeederDemError> {
        let bad = |m: &str| FeederDemError::Checkpoint(m.to_string());
        if bytes.len() < 8 {
            return Err(bad("truncated full-hopper checkpoint"));
        }
        let n = u64::from_le_bytes(bytes[..8].try_into().map_err(|_| bad("truncated"))?) as usize;
        if bytes.len() < 8 + n {
            return Err(bad("truncated full-hopper checkpoint"));
        }
        let (spec, layout, result): (FullHopperSpec, FullHopperLayout, FullHopperResult) =
            serde_json::from_slice(&bytes[8..8 + n]).map_err(|e| bad(&e.to_string()))?;
        let mut world = World::load_checkpoint(&bytes[8 + n..])?;
        world.set_num_threads(threads)?;
        Ok((
            Self {
                world,
                spec,
                layout,
            },
            result,
        ))
    }

    /// All wall meshes merged (VTK of the geometry).
    pub fn walls_mesh(&self) -> Result<TriMesh, FeederDemError> {
        let mut out: Option<TriMesh> = None;
        for b in &self.layout.bands {
            for w in b.side.iter().chain(std::iter::once(&b.end)) {
                if let dem::WallShape::Mesh(m) = self.world.wall_shape(*w)? {
                    match &mut out {
                        Some(o) => o.append(m),
                        None => out = Some(m.clone()),
                    }
                }
            }
        }
        out.ok_or_else(|| FeederDemError::Invalid("full hopper without walls".into()))
    }
}

/// Cache key of a settled full hopper (threads excluded).
pub fn cache_key(spec: &FullHopperSpec) -> u64 {
    let mut s = spec.clone();
    s.threads = 0;
    fnv1a(
        format!(
            "{}|fh{FULL_HOPPER_REVISION}|{s:?}",
            env!("CARGO_PKG_VERSION")
        )
        .replace(", particle_density_kg_m3: None", "")
        .replace(", cohesion_energy_density_j_m3: 0.0", "")
        .as_bytes(),
    )
}

/// Runs (or loads from the checkpoint in `dir`) the settled full hopper. Returns the model
/// (`None` when only the cached result was read and `need_world` is false), the result and
/// whether it came from the cache.
pub fn run_or_load(
    spec: &FullHopperSpec,
    dir: &Path,
    use_cache: bool,
    need_world: bool,
    bar: Option<&ProgressBar>,
) -> Result<(Option<FullHopper>, FullHopperResult, bool), FeederDemError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let key = cache_key(spec);
    let ckpt = dir.join(format!("full-hopper-{key:016x}.ckpt"));
    let json = dir.join(format!("full-hopper-{key:016x}.json"));
    if use_cache {
        if !need_world
            && let Ok(text) = std::fs::read_to_string(&json)
            && let Ok(r) = serde_json::from_str::<FullHopperResult>(&text)
        {
            return Ok((None, r, true));
        }
        if let Ok(bytes) = std::fs::read(&ckpt)
            && let Ok((m, r)) = FullHopper::load(&bytes, spec.threads)
            && cache_key(&m.spec) == key
        {
            return Ok((Some(m), r, true));
        }
    }
    let mut m = FullHopper::new(spec)?;
    let r = m.settle_and_measure(bar)?;
    feeder_model::atomic::write(&ckpt, m.save(&r)?).map_err(|e| io_err(&ckpt, e))?;
    let text =
        serde_json::to_string_pretty(&r).map_err(|e| FeederDemError::Checkpoint(e.to_string()))?;
    feeder_model::atomic::write(&json, text).map_err(|e| io_err(&json, e))?;
    Ok((Some(m), r, false))
}

/// Default folder of the full-hopper run of a scenario: `out/dem-<stem>/full-hopper`.
pub fn default_dir(s: &Scenario) -> PathBuf {
    let stem = match &s.origin {
        feeder_model::scenario::Origin::File(p) => {
            p.file_stem().map(|x| x.to_string_lossy().to_string())
        }
        feeder_model::scenario::Origin::Builtin(b) => Path::new(b)
            .file_stem()
            .map(|x| x.to_string_lossy().to_string()),
    }
    .unwrap_or_else(|| "cv014".into());
    PathBuf::from(format!("out/dem-{stem}/full-hopper"))
}

/// The measured outlet pressure for `overburden = "full-hopper"`: the default full hopper
/// of the scenario (R [`DEFAULT_RADIUS_M`], steel walls) from its cache in
/// [`default_dir`], run first when there is none (a few minutes on 2 cores) \[Pa\].
pub fn outlet_pressure_for(s: &Scenario, settings: &DemSettings) -> Result<f64, FeederDemError> {
    let spec = FullHopperSpec::from_scenario(s, settings, DEFAULT_RADIUS_M)?;
    let dir = default_dir(s);
    let cached = dir
        .join(format!("full-hopper-{:016x}.json", cache_key(&spec)))
        .exists();
    if !cached {
        eprintln!(
            "overburden = \"full-hopper\": running the coarse full-hopper DEM first (cached in {})",
            dir.display()
        );
    }
    let (_, r, _) = run_or_load(&spec, &dir, true, false, None)?;
    Ok(r.pvod_pa)
}
