//! The fill of the hopper slice: the jittered lattice of fine and coarse particles, the
//! top-up of `[dem] fill_top_up` and the resupply from above during the belt run.

use super::*;

/// The top-up of `[dem] fill_top_up` in the first half of the fill: a round refills the
/// space the settling left above the bed once the bed has come to rest after the last one
/// ([`ke_ratio`] below `KE`, at least `MIN_S` after it; at the latest `MAX_S` after it),
/// until a round adds less than `DONE` of the mass in the slice or `MAX_ROUNDS` were made.
/// A lattice of the largest diameter holds ≈ 52 % × E[s³] solids (28 % for radii 0.6–1.0 R)
/// and settles to ≈ 58 %, so each round's layer sinks to about half its height.
pub mod top_up {
    /// Kinetic energy ratio below which the bed counts as at rest.
    pub const KE: f64 = 0.05;
    /// Least time between rounds \[s\] (the new layer must have started to fall).
    pub const MIN_S: f64 = 0.2;
    /// Most time between rounds \[s\].
    pub const MAX_S: f64 = 1.0;
    /// A round adding less than this share of the mass in the slice ends the top-up.
    pub const DONE: f64 = 0.005;
    /// Most rounds.
    pub const MAX_ROUNDS: usize = 20;
}

/// Progress of the fill's top-up (`[dem] fill_top_up`).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub(super) struct TopUp {
    pub(super) rounds: usize,
    pub(super) last_t_s: f64,
    pub(super) steps: u64,
    pub(super) done: bool,
}

impl FeederDem {
    /// Fills the hopper slice on a jittered cubic lattice (≈ 52 % solids, settles to ≈ 58 %):
    /// fine particles up to `fine_layer_m` above the highest side edge, coarse above. With
    /// a clump `fine_shape` the fine layer is made of rigid clumps ([`FineShape`]) in
    /// random orientations on a lattice of their bounding diameter. `round` 0 fills the empty
    /// slice; a later round (`[dem] fill_top_up`) tops up: the same lattice, each point only
    /// if its particle clears the highest particle top of its lattice column and the eight
    /// around it by 3 % of R (so the new particles go into the space the settling left above
    /// the bed), with its own jitter and radii. Returns the mass added \[kg\].
    pub(super) fn lattice_fill(&mut self, round: u64) -> Result<f64, FeederDemError> {
        let g = self.geometry.clone();
        let s = self.settings.clone();
        let z_fine = g.h0_m.max(g.h1_m) + s.fine_layer_m;
        let kg0 = self.inserted_kg;
        let mut rng = Lcg(s.fill_seed ^ round.wrapping_mul(0x2545_f491_4f6c_dd1d));
        let template = if s.fine_shape.is_clump() {
            let t = s.fine_shape.template(1.0)?;
            Some((self.world.add_clump_template(t.clone()), t))
        } else {
            None
        };
        let layers = [
            (s.fine_radius_m, 0.0, z_fine, true),
            (s.coarse_radius_m, z_fine, g.z_wall_top_m, false),
        ];
        for (r_nom, z_lo, z_hi, fine) in layers {
            let clump = if fine { template.as_ref() } else { None };
            // bounding radius of one particle at the nominal size
            let rb = clump
                .map(|(_, t)| t.bounding_radius_m() * r_nom)
                .unwrap_or(r_nom);
            let d = 2.0 * rb * 1.03;
            let nx = ((g.hopper_length_m()) / d).floor() as i64;
            let ny = ((2.0
                * g.hopper_half_width_m(g.z_wall_top_m)
                    .max(g.skirt_half_width_m))
                / d)
                .floor() as i64;
            let nz = ((z_hi - z_lo) / d).floor() as i64;
            let y0 = -0.5 * ny as f64 * d;
            // highest particle top per lattice column (round 0: an empty slice)
            let (cols_x, cols_y) = (nx.max(1) as usize, (ny + 1).max(1) as usize);
            let mut top = vec![f64::NEG_INFINITY; cols_x * cols_y];
            if round > 0 {
                for (p, ri) in self.world.positions().iter().zip(self.world.radii()) {
                    let i = ((p.x - g.x_back_m) / d)
                        .floor()
                        .clamp(0.0, (cols_x - 1) as f64);
                    let j = ((p.y - y0) / d).round().clamp(0.0, (cols_y - 1) as f64);
                    let t = &mut top[j as usize * cols_x + i as usize];
                    *t = t.max(p.z + ri);
                }
            }
            let below = |i: usize, j: usize| {
                let mut b = f64::NEG_INFINITY;
                for jj in j.saturating_sub(1)..=(j + 1).min(cols_y - 1) {
                    for ii in i.saturating_sub(1)..=(i + 1).min(cols_x - 1) {
                        b = b.max(top[jj * cols_x + ii]);
                    }
                }
                b
            };
            for k in 0..nz.max(0) {
                for j in 0..=ny {
                    for i in 0..nx.max(0) {
                        let p = Vec3::new(
                            g.x_back_m + (i as f64 + 0.5) * d + rng.jitter(0.01 * r_nom),
                            y0 + j as f64 * d + rng.jitter(0.01 * r_nom),
                            z_lo + (k as f64 + 0.5) * d,
                        );
                        if !g.inside_hopper(p, rb + 0.005)
                            || p.z - rb < below(i as usize, j as usize) + 0.03 * r_nom
                        {
                            continue;
                        }
                        let scale = 1.0 - s.radius_spread * rng.unit();
                        let r = r_nom * scale;
                        if let Some((ti, t)) = clump {
                            let q = rng.rotation();
                            self.world.add_clump(
                                *ti,
                                r,
                                p,
                                q,
                                Vec3::zeros(),
                                Vec3::zeros(),
                                self.layout.coal,
                            )?;
                            let rho = self
                                .world
                                .materials()
                                .material(self.layout.coal)?
                                .density_kg_m3;
                            self.inserted_kg += t.mass_kg(rho) * r.powi(3);
                            self.inserted_count += t.radii_m.len();
                        } else {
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
        }
        Ok(self.inserted_kg - kg0)
    }

    /// The fill's top-up, called every step while it is not done (see [`top_up`]): checks
    /// every [`GAIN_UPDATE_S`] whether a round is due and makes it; ends the top-up after half
    /// the fill, once the belt has moved, or when a round adds little.
    pub(super) fn top_up_step(&mut self) -> Result<(), FeederDemError> {
        let t = self.world.time_s();
        if self.lid_home_z.is_some() || t >= 0.5 * self.settings.fill_time_s {
            self.top_up.done = true;
            return Ok(());
        }
        if !update_due(&mut self.top_up.steps, self.world.time_step_s()) {
            return Ok(());
        }
        let since = t - self.top_up.last_t_s;
        let due = since >= top_up::MAX_S
            || (since >= top_up::MIN_S && ke_ratio(&self.world) < top_up::KE);
        if !due {
            return Ok(());
        }
        self.top_up.rounds += 1;
        self.top_up.last_t_s = t;
        let before = self.world.total_mass_kg();
        let added = self.lattice_fill(self.top_up.rounds as u64)?;
        self.topped_up_kg += added;
        if added < top_up::DONE * before || self.top_up.rounds >= top_up::MAX_ROUNDS {
            self.top_up.done = true;
        }
        Ok(())
    }

    /// Resupply from above (`[dem] resupply`): every lid segment that has descended one
    /// lattice layer d = 2.06·R below its height at belt start gets a layer of spheres of the
    /// fill's size there (coarse above the fine layer, fine within it; radii as in the fill)
    /// on a jittered square lattice of pitch d between
    /// its height and one layer higher (lattice points outside the hopper, or closer to an
    /// existing sphere than the sum of the radii, are skipped; if the material has run away
    /// from under the lid the layer falls onto it); the segment is replaced by one a layer
    /// higher, so the servo carries on pressing the new layer. Checked every
    /// [`GAIN_UPDATE_S`], so a lid that has drained several layers catches up in a few checks. Mass inserted
    /// counts in `inserted_kg` (mass conservation) and `resupplied_kg`.
    pub(super) fn resupply(&mut self) -> Result<(), FeederDemError> {
        let Some(home) = self.lid_home_z.clone() else {
            return Ok(());
        };
        let z = self.lid_heights_m();
        let g = self.geometry.clone();
        // the fill's particle size at the top of the slice: coarse above the fine layer
        let z_fine = g.h0_m.max(g.h1_m) + self.settings.fine_layer_m;
        let mut rng = Lcg(self.settings.fill_seed ^ self.world.steps().wrapping_mul(0x9e37_79b9));
        for k in 0..self.layout.lids.len() {
            let (wall, xa, xb) = self.layout.lids[k];
            let rc = if home[k] > z_fine {
                self.settings.coarse_radius_m
            } else {
                self.settings.fine_radius_m
            };
            let d = 2.0 * rc * 1.03;
            if z[k] > home[k] - d {
                continue;
            }
            let zc = z[k] + 0.5 * d;
            let near: Vec<(Vec3, f64)> = self
                .world
                .positions()
                .iter()
                .zip(self.world.radii())
                .filter(|(p, _)| {
                    p.x > xa - 2.0 * rc && p.x < xb + 2.0 * rc && p.z > z[k] - 3.0 * rc
                })
                .map(|(p, r)| (*p, *r))
                .collect();
            let nx = ((xb - xa) / d).floor().max(1.0) as i64;
            let half = g.hopper_half_width_m(zc);
            let ny = (2.0 * half / d).floor() as i64;
            let x0 = 0.5 * (xa + xb) - 0.5 * (nx - 1) as f64 * d;
            let y0 = -0.5 * ny as f64 * d;
            for j in 0..=ny {
                for i in 0..nx {
                    let p = Vec3::new(
                        x0 + i as f64 * d + rng.jitter(0.01 * rc),
                        y0 + j as f64 * d + rng.jitter(0.01 * rc),
                        zc,
                    );
                    let r = rc * (1.0 - self.settings.radius_spread * rng.unit());
                    if !g.inside_hopper(p, r + 0.005)
                        || near.iter().any(|(q, rq)| (p - q).norm() < r + rq)
                    {
                        continue;
                    }
                    let id = self.world.add_sphere(
                        p,
                        Vec3::zeros(),
                        Vec3::zeros(),
                        r,
                        self.layout.coal,
                    )?;
                    let m = self.world.mass_of(self.world.index_of(id)?);
                    self.inserted_kg += m;
                    self.resupplied_kg += m;
                    self.inserted_count += 1;
                }
            }
            let mesh = lid_mesh(&g, xa + 0.005, xb - 0.005, z[k] + d + 0.005)?;
            let new = self.world.add_mesh(mesh, self.layout.steel)?;
            self.world.set_wall_enabled(wall, false)?;
            self.layout.lids[k].0 = new;
        }
        Ok(())
    }
}

/// Small deterministic generator for the lattice jitter (no dependency on rand's API).
pub(crate) struct Lcg(pub(crate) u64);

impl Lcg {
    /// Uniform in [0, 1).
    pub(crate) fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    pub(super) fn jitter(&mut self, a: f64) -> f64 {
        a * (2.0 * self.unit() - 1.0)
    }
    /// Uniformly random rotation (Shoemake's method).
    pub(crate) fn rotation(&mut self) -> nalgebra::UnitQuaternion<f64> {
        shoemake_rotation(self.unit(), self.unit(), self.unit())
    }
}

/// The rotation of Shoemake's method for three uniform numbers in [0, 1): uniformly random
/// over SO(3) when they are.
pub(crate) fn shoemake_rotation(u1: f64, u2: f64, u3: f64) -> nalgebra::UnitQuaternion<f64> {
    let tau = std::f64::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        b * (tau * u3).cos(),
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
    ))
}
