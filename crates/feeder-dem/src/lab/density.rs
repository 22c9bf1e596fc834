//! Poured bulk density (seed 7.1.1): the container is filled freely without compaction,
//! the surplus struck off level with the rim, the contents weighed.
//!
//! DEM version: a square box of steel walls (`container_diameters` particle diameters wide
//! and high, ≥ 10 so the wall layer is a small part of the volume, as in the lab's cell) is
//! filled by particles released at rest from a loose random arrangement (solid fraction
//! 0.28, [`super::LabWorld::fill_random`]) reaching 2.6 × the rim height, which rain down
//! and settle under gravity until the mean speed is below 3 mm/s (the top ones fall
//! ≈ 1.3 m: a pour from a scoop, not a compaction). "Strike off" = the mass of the sphere volume below the rim
//! plane (each sphere cut by the rim contributes its spherical segment below it), so
//! ρ_bulk = m(z < H) / (L² H). The wall layer is included, as in the lab; the solid
//! fraction of the core (centres ≥ 2 diameters from every wall, the rim and the floor) is
//! reported too: that is the number to compare with random packings (loose ≈ 0.55, close
//! ≈ 0.64).

use dem::Vec3;

use super::{LabFigure, LabMaterial, LabWorld, bar, mean_speed_m_s};
use crate::FeederDemError;

/// Laboratory bulk density in the hopper ρe \[kg/m³\] (seed 8.2, reference-data §2).
pub const LAB_BULK_DENSITY_KG_M3: f64 = 900.0;
/// Site bulk density \[kg/m³\] (reference-data §2).
pub const SITE_BULK_DENSITY_KG_M3: f64 = 860.0;

/// Solid fraction of the random loose "gas" the particles rain down from.
pub const POUR_SOLID_FRACTION: f64 = 0.28;

/// Settings of the poured-density test.
#[derive(Debug, Clone, PartialEq)]
pub struct DensityOptions {
    /// Inner width (both ways) and rim height of the container in nominal particle
    /// diameters (default 10).
    pub container_diameters: f64,
    /// Height of the loose random fill (solid fraction 0.28) above the floor as a multiple
    /// of the rim height (default 2.6: the settled bed, ≈ 0.5–0.6 solids, stands
    /// ≈ 1.2–1.4 × the rim, so the whole container is filled).
    pub pour_height_factor: f64,
    /// Most simulated time for pouring and settling \[s\] (default 5).
    pub max_time_s: f64,
    /// Settled when the mean sphere speed is below this \[m/s\] (default 0.003) after at least 1.5 s.
    pub rest_speed_m_s: f64,
    /// Show a progress bar.
    pub progress: bool,
}

impl Default for DensityOptions {
    fn default() -> Self {
        Self {
            container_diameters: 10.0,
            pour_height_factor: 2.6,
            max_time_s: 5.0,
            rest_speed_m_s: 0.003,
            progress: false,
        }
    }
}

/// Result of the poured-density test.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DensityResult {
    /// Poured bulk density, struck off at the rim \[kg/m³\].
    pub bulk_density_kg_m3: f64,
    /// Solid fraction of the whole container (wall layer included).
    pub solid_fraction: f64,
    /// Solid fraction of the core (2 diameters from the walls, floor and rim).
    pub core_solid_fraction: f64,
    /// Solid density of the particles \[kg/m³\].
    pub particle_density_kg_m3: f64,
    /// Container width = rim height \[m\].
    pub container_m: f64,
    /// Particles poured.
    pub particles: usize,
    /// Height of the settled bed (highest sphere top) \[m\].
    pub bed_top_m: f64,
    /// Simulated time to rest \[s\].
    pub settle_time_s: f64,
    /// Mean speed at the end \[m/s\].
    pub final_speed_m_s: f64,
    /// Wall time \[s\].
    pub wall_s: f64,
}

impl DensityResult {
    /// The figures: ρ_bulk beside ρe 900 (site 860 in the detail) and the solid fractions.
    pub fn figures(&self, m: &LabMaterial) -> Vec<LabFigure> {
        let detail = format!(
            "{} particles (R {:.3} m{}) rained from a loose random fill into a {:.2} m box \
             ({:.0} d), struck off at the rim; at rest after {:.2} s (mean speed {:.1} mm/s); \
             site bulk density {:.0} kg/m³ (DEM {:+.1} %); particle density {:.0} kg/m³",
            self.particles,
            m.radius_m,
            m.shape_suffix(", "),
            self.container_m,
            self.container_m / (2.0 * m.radius_m),
            self.settle_time_s,
            1e3 * self.final_speed_m_s,
            SITE_BULK_DENSITY_KG_M3,
            100.0 * (self.bulk_density_kg_m3 / SITE_BULK_DENSITY_KG_M3 - 1.0),
            self.particle_density_kg_m3,
        );
        vec![
            LabFigure {
                test: "poured bulk density".into(),
                quantity: "ρ_bulk".into(),
                unit: "kg/m³".into(),
                dem: self.bulk_density_kg_m3,
                dem_se: None,
                lab: Some(LAB_BULK_DENSITY_KG_M3),
                lab_source: "seed 7.1.1 / 8.2 ρe (site 860)".into(),
                detail: detail.clone(),
            },
            LabFigure {
                test: "poured bulk density".into(),
                quantity: "φ_solid".into(),
                unit: "-".into(),
                dem: self.solid_fraction,
                dem_se: None,
                // the coal's solid fraction: ρe over the data sheet's particle density (a
                // stated bulk-matched ρp changes the spheres' mass, not the coal's packing)
                lab: Some(LAB_BULK_DENSITY_KG_M3 / crate::COAL_PARTICLE_DENSITY_KG_M3),
                lab_source: "ρe / ρ_particle (data sheet 1357)".into(),
                detail: "solid fraction of the struck-off container (wall layer included)".into(),
            },
            LabFigure {
                test: "poured bulk density".into(),
                quantity: "φ_core".into(),
                unit: "-".into(),
                dem: self.core_solid_fraction,
                dem_se: None,
                lab: None,
                lab_source: "random loose ≈ 0.55, close ≈ 0.64".into(),
                detail: "solid fraction ≥ 2 diameters from the walls, floor and rim".into(),
            },
        ]
    }
}

/// Volume fraction of a sphere of radius `r` centred at height `z` that lies below the
/// plane at height `h` (the spherical segment `π a²(3r − a)/3` with a = h − (z − r)).
pub fn fraction_below(z: f64, r: f64, h: f64) -> f64 {
    let a = h - (z - r);
    if a <= 0.0 {
        0.0
    } else if a >= 2.0 * r {
        1.0
    } else {
        a * a * (3.0 * r - a) / (4.0 * r.powi(3))
    }
}

/// Runs the poured-density test.
pub fn run(m: &LabMaterial, o: &DensityOptions) -> Result<DensityResult, FeederDemError> {
    if !(o.container_diameters.is_finite() && o.container_diameters >= 4.0) {
        return Err(FeederDemError::Invalid(format!(
            "density: container_diameters = {}: must be ≥ 4",
            o.container_diameters
        )));
    }
    if !(o.pour_height_factor.is_finite() && o.pour_height_factor >= 1.2) {
        return Err(FeederDemError::Invalid(format!(
            "density: pour_height_factor = {}: must be ≥ 1.2 (the settled bed must overfill the rim)",
            o.pour_height_factor
        )));
    }
    if !(o.max_time_s.is_finite() && o.max_time_s > 0.0) {
        return Err(FeederDemError::Invalid(format!(
            "density: max_time_s = {}: must be > 0",
            o.max_time_s
        )));
    }
    let t0 = std::time::Instant::now();
    let d = 2.0 * m.radius_m;
    let l = o.container_diameters * d;
    let h_fill = o.pour_height_factor * l;
    let lo = Vec3::new(-0.5 * l - d, -0.5 * l - d, -d);
    let hi = Vec3::new(0.5 * l + d, 0.5 * l + d, h_fill + 2.0 * d);
    let mut lw = LabWorld::new(m, lo, hi)?;
    let (a, b) = (
        Vec3::new(-0.5 * l, -0.5 * l, 0.0),
        Vec3::new(0.5 * l, 0.5 * l, h_fill),
    );
    let steel = lw.steel;
    // the box: floor and four walls, open top, steel (a shear-cell ring is steel)
    lw.world.add_box_planes(a, b, steel, false)?;
    let n = lw.fill_random(a, b, &|_| true, POUR_SOLID_FRACTION)?;
    let rho_p = lw.particle_density_kg_m3()?;
    let bar = bar(o.max_time_s, o.progress, "poured density");
    let t_start = lw.world.time_s();
    let mut at_rest = false;
    let v_rest = o.rest_speed_m_s;
    let min_t = 1.5;
    lw.run_for(o.max_time_s, 0.05, bar.as_ref(), t_start, &mut |w| {
        let v = mean_speed_m_s(w);
        if let Some(b) = &bar {
            b.set_message(format!(
                "poured density · {n} particles · mean speed {v:.3} m/s"
            ));
        }
        at_rest = w.time_s() - t_start > min_t && v < v_rest;
        Ok(!at_rest)
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let w = &lw.world;
    let shares = lw.mass_shares();
    let vol = l * l * l;
    let mut mass = 0.0;
    let mut top: f64 = 0.0;
    // core box: 2 d from the walls, the floor and the rim
    let (c0, c1) = (-0.5 * l + 2.0 * d, 0.5 * l - 2.0 * d);
    let (z0, z1) = (2.0 * d, l - 2.0 * d);
    let mut core_mass = 0.0;
    for ((p, r), mi) in w.positions().iter().zip(w.radii()).zip(&shares) {
        top = top.max(p.z + r);
        if p.x.abs() <= 0.5 * l && p.y.abs() <= 0.5 * l {
            mass += mi * fraction_below(p.z, *r, l);
        }
        if (c0..c1).contains(&p.x) && (c0..c1).contains(&p.y) && (z0..z1).contains(&p.z) {
            core_mass += mi;
        }
    }
    let core_vol = (c1 - c0).max(0.0).powi(2) * (z1 - z0).max(0.0);
    let rho = mass / vol;
    Ok(DensityResult {
        bulk_density_kg_m3: rho,
        solid_fraction: rho / rho_p,
        core_solid_fraction: if core_vol > 0.0 {
            core_mass / core_vol / rho_p
        } else {
            f64::NAN
        },
        particle_density_kg_m3: rho_p,
        container_m: l,
        particles: n,
        bed_top_m: top,
        settle_time_s: w.time_s() - t_start,
        final_speed_m_s: mean_speed_m_s(w),
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spherical-segment fraction: 0 above, 1 below, ½ at the centre, and it
    /// integrates a uniform column of spheres to the right volume.
    #[test]
    fn segment_fraction() {
        let r = 0.05;
        assert_eq!(fraction_below(1.0, r, 0.9), 0.0);
        assert_eq!(fraction_below(1.0, r, 1.1), 1.0);
        assert!((fraction_below(1.0, r, 1.0) - 0.5).abs() < 1e-12);
        // segment of height r/2: π a²(3r − a)/3 / (4/3 π r³) = (1/4)(5/2)/4 = 5/32
        assert!((fraction_below(1.0, r, 1.0 - 0.5 * r) - 5.0 / 32.0).abs() < 1e-12);
        // complementary halves add to one
        let a = fraction_below(1.0, r, 1.0 + 0.3 * r) + fraction_below(1.0, r, 1.0 - 0.3 * r);
        assert!((a - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_options_are_named() {
        let m = super::super::test_material();
        let o = DensityOptions {
            container_diameters: 2.0,
            ..Default::default()
        };
        let e = run(&m, &o).unwrap_err().to_string();
        assert!(e.contains("container_diameters"), "{e}");
        let bad = LabMaterial {
            radius_m: -1.0,
            ..m
        };
        let e = run(&bad, &DensityOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("radius_m"), "{e}");
    }
}
