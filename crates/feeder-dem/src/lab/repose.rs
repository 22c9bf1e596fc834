//! Angle of repose φr (lab 38°, seed 8.2 / reference-data §2): the lifted-cylinder heap.
//!
//! A steel cylinder (a 48-sided mesh, `cylinder_diameters` particle diameters across) on
//! the base is filled from a loose random arrangement; the particles settle, then the cylinder is
//! lifted at `lift_speed_m_s` until its lower edge clears the bed, and the material
//! slumps into a heap that settles until its mean speed is below 5 mm/s.
//!
//! Base: a plane of the coal material, i.e. coal-on-coal friction μs and rolling friction
//! μr at the base contacts. The engine has no fixed particles, so the "rough base" of a
//! lab test (a layer of glued particles) is stood in for by the coal-coal contact law; a
//! flat plane cannot interlock like a glued layer, so a low-friction heap spreads along it
//! more than on a rough plate.
//!
//! Slope: the free-surface height of each 1-diameter radial bin of each quadrant is the
//! highest sphere top in it; a straight line h = a + b·r is fitted over the flank
//! 0.2 R95 ≤ r ≤ 0.8 R95 (R95 = radius holding 95 % of the spheres; for a cone of foot
//! radius R that is ≈ 0.17–0.69 R: the rounded apex and the foot are left out). φr =
//! atan(−b) per quadrant; the figure is the mean of the four ± their standard deviation.
//! A 3-D heap rather than a 2-D slab: the slab needs two side walls whose friction
//! steepens the heap (Zhou et al. 2002), and the 3-D heap gives four independent slopes.

use std::path::Path;

use dem::{MeshMotion, TriMesh, Vec3};

use super::{LabFigure, LabMaterial, LabWorld, bar, line_fit, mean_speed_m_s};
use crate::{FeederDemError, io_err};

/// Laboratory angle of repose φr \[deg\] (seed 8.2, reference-data §2).
pub const LAB_REPOSE_DEG: f64 = 38.0;

/// Settings of the angle-of-repose test.
#[derive(Debug, Clone, PartialEq)]
pub struct ReposeOptions {
    /// Inner diameter of the cylinder in nominal particle diameters (default 12).
    pub cylinder_diameters: f64,
    /// Height of the loose random fill (solid fraction 0.28) in particle diameters
    /// (default 30; settles to ≈ 15–17).
    pub fill_diameters: f64,
    /// Lifting speed of the cylinder \[m/s\] (default 0.5, ≈ 5 particle diameters/s).
    pub lift_speed_m_s: f64,
    /// Settling time of the fill before the lift \[s\] (default 1.2).
    pub fill_settle_s: f64,
    /// Most settling time of the heap after the lift \[s\] (default 3).
    pub max_heap_settle_s: f64,
    /// Show a progress bar.
    pub progress: bool,
}

impl Default for ReposeOptions {
    fn default() -> Self {
        Self {
            cylinder_diameters: 12.0,
            fill_diameters: 30.0,
            lift_speed_m_s: 0.5,
            fill_settle_s: 1.2,
            max_heap_settle_s: 3.0,
            progress: false,
        }
    }
}

/// The surface profile of one quadrant.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Quadrant {
    /// (bin centre radius \[m\], free-surface height \[m\]) of every non-empty bin.
    pub profile: Vec<(f64, f64)>,
    /// Fitted intercept a \[m\] and slope b of h = a + b·r over the flank.
    pub fit: Option<(f64, f64)>,
    /// φr = atan(−b) \[deg\].
    pub angle_deg: Option<f64>,
}

/// Result of the angle-of-repose test.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReposeResult {
    /// Mean of the quadrants' φr \[deg\].
    pub angle_deg: f64,
    /// Standard deviation of the quadrants' φr \[deg\].
    pub angle_sd_deg: f64,
    /// The four quadrants (+x+y, −x+y, −x−y, +x−y).
    pub quadrants: Vec<Quadrant>,
    /// Fit range \[m\].
    pub fit_range_m: (f64, f64),
    /// Radius holding 95 % of the spheres \[m\].
    pub r95_m: f64,
    /// Heap height (highest sphere top) \[m\].
    pub heap_height_m: f64,
    /// Particles.
    pub particles: usize,
    /// Particles lost (rolled out of the domain).
    pub lost: usize,
    /// Simulated time \[s\].
    pub sim_time_s: f64,
    /// Mean speed at the end \[m/s\].
    pub final_speed_m_s: f64,
    /// Wall time \[s\].
    pub wall_s: f64,
}

impl ReposeResult {
    /// The figure: φr ± quadrant spread beside the lab's 38°.
    pub fn figures(&self, m: &LabMaterial, o: &ReposeOptions) -> Vec<LabFigure> {
        let q: Vec<String> = self
            .quadrants
            .iter()
            .map(|q| q.angle_deg.map_or("—".into(), |a| format!("{a:.1}")))
            .collect();
        vec![LabFigure {
            test: "angle of repose (lifted cylinder)".into(),
            quantity: "φr".into(),
            unit: "deg".into(),
            dem: self.angle_deg,
            dem_se: Some(self.angle_sd_deg),
            lab: Some(LAB_REPOSE_DEG),
            lab_source: "seed 8.2 / reference-data §2".into(),
            detail: format!(
                "{} particles, steel cylinder {:.0} d lifted at {:.2} m/s, base = plane with \
                 coal–coal friction; heap height {:.2} m, line fit of the top surface over \
                 r {:.2}–{:.2} m; quadrants {} deg (± = SD of the 4); {} lost",
                self.particles,
                o.cylinder_diameters,
                o.lift_speed_m_s,
                self.heap_height_m,
                self.fit_range_m.0,
                self.fit_range_m.1,
                q.join(" / "),
                self.lost,
            ) + &m.shape_suffix("; "),
        }]
    }
}

/// A vertical open cylinder mesh of `n` sides, radius `r`, from z0 to z1, axis on (0, 0).
pub fn cylinder_mesh(r: f64, z0: f64, z1: f64, n: usize) -> Result<TriMesh, dem::Error> {
    let mut v = vec![];
    for k in 0..n {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        v.push(Vec3::new(r * a.cos(), r * a.sin(), z0));
        v.push(Vec3::new(r * a.cos(), r * a.sin(), z1));
    }
    let mut t = vec![];
    for k in 0..n as u32 {
        let k1 = (k + 1) % n as u32;
        t.push([2 * k, 2 * k1, 2 * k1 + 1]);
        t.push([2 * k, 2 * k1 + 1, 2 * k + 1]);
    }
    TriMesh::new(v, t)
}

/// The free-surface profiles of a heap centred on the z axis: sphere tops binned by radius
/// (bin width `bin_m`) in the four quadrants, the highest top of each bin; the line fit over
/// `range`.
pub fn profiles(positions: &[Vec3], radii: &[f64], bin_m: f64, range: (f64, f64)) -> Vec<Quadrant> {
    let mut bins: Vec<std::collections::BTreeMap<i64, f64>> = vec![Default::default(); 4];
    for (p, r) in positions.iter().zip(radii) {
        let rr = p.x.hypot(p.y);
        let q = match (p.x >= 0.0, p.y >= 0.0) {
            (true, true) => 0,
            (false, true) => 1,
            (false, false) => 2,
            (true, false) => 3,
        };
        let k = (rr / bin_m).floor() as i64;
        let e = bins[q].entry(k).or_insert(f64::NEG_INFINITY);
        *e = e.max(p.z + r);
    }
    bins.into_iter()
        .map(|b| {
            let profile: Vec<(f64, f64)> = b
                .into_iter()
                .map(|(k, h)| ((k as f64 + 0.5) * bin_m, h))
                .collect();
            let pts: Vec<(f64, f64)> = profile
                .iter()
                .copied()
                .filter(|(r, _)| *r >= range.0 && *r <= range.1)
                .collect();
            let fit = line_fit(&pts).map(|(a, b, _)| (a, b));
            Quadrant {
                angle_deg: fit.map(|(_, b)| (-b).atan().to_degrees()),
                profile,
                fit,
            }
        })
        .collect()
}

/// Mean and standard deviation of the available values (NaN when empty; SD 0 for one).
pub(crate) fn mean_sd(x: &[f64]) -> (f64, f64) {
    if x.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    if x.len() < 2 {
        return (m, 0.0);
    }
    let v = x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

/// Runs the angle-of-repose test.
pub fn run(m: &LabMaterial, o: &ReposeOptions) -> Result<ReposeResult, FeederDemError> {
    let inv =
        |f: &str, v: f64, r: &str| Err(FeederDemError::Invalid(format!("repose: {f} = {v}: {r}")));
    if !(o.cylinder_diameters.is_finite() && o.cylinder_diameters >= 4.0) {
        return inv("cylinder_diameters", o.cylinder_diameters, "must be ≥ 4");
    }
    if !(o.fill_diameters.is_finite() && o.fill_diameters >= 4.0) {
        return inv("fill_diameters", o.fill_diameters, "must be ≥ 4");
    }
    if !(o.lift_speed_m_s.is_finite() && o.lift_speed_m_s > 0.0) {
        return inv("lift_speed_m_s", o.lift_speed_m_s, "must be > 0");
    }
    for (f, v) in [
        ("fill_settle_s", o.fill_settle_s),
        ("max_heap_settle_s", o.max_heap_settle_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return inv(f, v, "must be > 0");
        }
    }
    let t0 = std::time::Instant::now();
    let d = 2.0 * m.radius_m;
    let rc = 0.5 * o.cylinder_diameters * d;
    let h_lat = o.fill_diameters * d;
    let h_cyl = h_lat + 2.0 * d;
    // room for a heap of any angle ≥ ≈ 15°, and a lid on the lost ones
    let reach = rc + 3.0 * h_lat;
    let lo = Vec3::new(-reach, -reach, -d);
    let hi = Vec3::new(reach, reach, h_cyl + h_lat + 4.0 * d);
    let mut lw = LabWorld::new(m, lo, hi)?;
    let (coal, steel) = (lw.coal, lw.steel);
    lw.world.add_plane(Vec3::zeros(), Vec3::z(), coal)?;
    let cyl = lw
        .world
        .add_mesh(cylinder_mesh(rc, 0.0, h_cyl, 48)?, steel)?;
    let rb = lw.bounding_radius_m();
    let inner = rc - rb - 0.002;
    let n = lw.fill_random(
        Vec3::new(-rc, -rc, 0.0),
        Vec3::new(rc, rc, h_lat),
        &|p: Vec3| p.x.hypot(p.y) < inner,
        super::density::POUR_SOLID_FRACTION,
    )?;
    let lift_t = (h_lat + d) / o.lift_speed_m_s;
    let total = o.fill_settle_s + lift_t + o.max_heap_settle_s;
    let bar = bar(total, o.progress, "angle of repose");
    let t_start = lw.world.time_s();
    lw.run_for(o.fill_settle_s, 0.05, bar.as_ref(), t_start, &mut |w| {
        if let Some(b) = &bar {
            b.set_message(format!(
                "repose: settling the fill · {n} particles · mean speed {:.3} m/s",
                mean_speed_m_s(w)
            ));
        }
        Ok(true)
    })?;
    let bed_top = lw
        .world
        .positions()
        .iter()
        .zip(lw.world.radii())
        .map(|(p, r)| p.z + r)
        .fold(0.0, f64::max);
    lw.world.set_wall_motion(
        cyl,
        MeshMotion {
            velocity_m_s: Vec3::new(0.0, 0.0, o.lift_speed_m_s),
            ..Default::default()
        },
    )?;
    // lift until the lower edge clears the settled fill by one diameter
    let lift = (bed_top + d) / o.lift_speed_m_s;
    lw.run_for(lift, 0.05, bar.as_ref(), t_start, &mut |w| {
        if let Some(b) = &bar {
            b.set_message(format!(
                "repose: lifting the cylinder · mean speed {:.3} m/s",
                mean_speed_m_s(w)
            ));
        }
        Ok(true)
    })?;
    lw.world.set_wall_enabled(cyl, false)?;
    let t_heap = lw.world.time_s();
    lw.run_for(o.max_heap_settle_s, 0.05, bar.as_ref(), t_start, &mut |w| {
        let v = mean_speed_m_s(w);
        if let Some(b) = &bar {
            b.set_message(format!("repose: heap settling · mean speed {v:.3} m/s"));
        }
        Ok(!(w.time_s() - t_heap > 0.5 && v < 0.005))
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let w = &lw.world;
    let mut rr: Vec<f64> = w.positions().iter().map(|p| p.x.hypot(p.y)).collect();
    rr.sort_by(|a, b| a.total_cmp(b));
    let r95 = rr
        .get(((rr.len().max(1) - 1) as f64 * 0.95) as usize)
        .copied()
        .unwrap_or(0.0);
    let heap_h = w
        .positions()
        .iter()
        .zip(w.radii())
        .map(|(p, r)| p.z + r)
        .fold(0.0, f64::max);
    if r95 < rc + d {
        // a cohesive bed keeps the cylinder's shape: there is no flank to fit
        return Err(FeederDemError::Invalid(format!(
            "angle of repose: no heap formed — the material stood as a column after the lift \
             (95 % of the particles within r {r95:.2} m of the axis, the cylinder's radius \
             {rc:.2} m; top {heap_h:.2} m, the settled fill's {bed_top:.2} m): the bed holds a free \
             face (cohesion), so φr is not measured"
        )));
    }
    let range = (0.2 * r95, 0.8 * r95);
    let quadrants = profiles(w.positions(), w.radii(), d, range);
    let angles: Vec<f64> = quadrants.iter().filter_map(|q| q.angle_deg).collect();
    let (angle, sd) = mean_sd(&angles);
    let spheres_per_particle = m.shape.spheres();
    Ok(ReposeResult {
        angle_deg: angle,
        angle_sd_deg: sd,
        quadrants,
        fit_range_m: range,
        r95_m: r95,
        heap_height_m: heap_h,
        particles: n,
        lost: n.saturating_sub(w.sphere_count() / spheres_per_particle),
        sim_time_s: w.time_s() - t_start,
        final_speed_m_s: mean_speed_m_s(w),
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// PNG of the heap profile: the four quadrants' surface heights against radius, the fitted
/// lines, and a 38° line (the lab's φr) through the middle of the fit range.
pub fn plot(path: &Path, r: &ReposeResult, title: &str) -> Result<(), FeederDemError> {
    use plotters::prelude::*;
    feeder_model::atomic::write_with(path, |tmp| -> std::io::Result<()> {
        // inside the write the messages alone; the error names the final path
        let e = |m: String| std::io::Error::other(m);
        let root = BitMapBackend::new(tmp, (1000, 650)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
        let pts = || r.quadrants.iter().flat_map(|q| q.profile.iter().copied());
        let rmax = pts()
            .map(|p| p.0)
            .fold(0.5, f64::max)
            .min(2.0 * r.r95_m.max(0.25));
        let hmax = pts().map(|p| p.1).fold(0.2, f64::max) * 1.15;
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..rmax, 0.0..hmax)
            .map_err(|x| e(x.to_string()))?;
        c.configure_mesh()
            .x_desc("radius from the heap axis [m]")
            .y_desc("free-surface height (highest sphere top per bin) [m]")
            .draw()
            .map_err(|x| e(x.to_string()))?;
        let colours = [BLUE, GREEN, MAGENTA, CYAN];
        for (k, q) in r.quadrants.iter().enumerate() {
            let col = colours[k % 4];
            let label = q.angle_deg.map_or(format!("quadrant {}", k + 1), |a| {
                format!("quadrant {}: fit {a:.1}°", k + 1)
            });
            c.draw_series(
                q.profile
                    .iter()
                    .filter(|p| p.0 <= rmax)
                    .map(|p| Circle::new(*p, 3, col.filled())),
            )
            .map_err(|x| e(x.to_string()))?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, col.filled()));
            if let Some((a, b)) = q.fit {
                let (r0, r1) = r.fit_range_m;
                c.draw_series(LineSeries::new(
                    [(r0, a + b * r0), (r1, a + b * r1)],
                    col.stroke_width(2),
                ))
                .map_err(|x| e(x.to_string()))?;
            }
        }
        // the lab's 38° through the mean fitted height at the middle of the range
        let (r0, r1) = r.fit_range_m;
        let rm = 0.5 * (r0 + r1);
        let hm: Vec<f64> = r
            .quadrants
            .iter()
            .filter_map(|q| q.fit.map(|(a, b)| a + b * rm))
            .collect();
        if !hm.is_empty() {
            let hm = hm.iter().sum::<f64>() / hm.len() as f64;
            let s = LAB_REPOSE_DEG.to_radians().tan();
            let (xa, xb) = ((rm - hm / s).max(0.0), (rm + hm / s).min(rmax));
            c.draw_series(LineSeries::new(
                [(xa, hm - s * (xa - rm)), (xb, hm - s * (xb - rm))],
                RED.stroke_width(2),
            ))
            .map_err(|x| e(x.to_string()))?
            .label(format!("lab φr {LAB_REPOSE_DEG}° (seed 8.2)"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(x.to_string()))?;
        root.present().map_err(|x| e(x.to_string()))?;
        Ok(())
    })
    .map_err(|x| io_err(path, x))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic cone of spheres with a 38° flank: the profile fit returns 38° in every
    /// quadrant (the bin's highest top is offset by a constant, the slope is unchanged).
    #[test]
    fn cone_profile_gives_its_angle() {
        let (r, foot) = (0.05, 1.2);
        let s = 38f64.to_radians().tan();
        let mut p = vec![];
        let mut rad = vec![];
        let mut k = 0u64;
        for i in 0..120 {
            for j in 0..120 {
                let (x, y) = (-1.19 + 0.02 * i as f64, -1.19 + 0.02 * j as f64);
                let rr = x.hypot(y);
                if rr < foot {
                    // a sphere sitting on the cone surface, its top on the surface
                    let h = s * (foot - rr);
                    k += 1;
                    p.push(Vec3::new(x, y, h - r));
                    rad.push(r);
                }
            }
        }
        assert!(k > 1000);
        let q = profiles(&p, &rad, 0.1, (0.2, 0.9));
        for qq in &q {
            let a = qq.angle_deg.unwrap();
            assert!((a - 38.0).abs() < 1.0, "{a}");
        }
        let (m, sd) = mean_sd(&q.iter().filter_map(|q| q.angle_deg).collect::<Vec<_>>());
        assert!((m - 38.0).abs() < 1.0 && sd < 1.0);
    }

    #[test]
    fn mesh_and_options() {
        let m = cylinder_mesh(0.5, 0.0, 1.0, 12).unwrap();
        assert_eq!(m.triangles.len(), 24);
        let mat = super::super::test_material();
        let e = run(
            &mat,
            &ReposeOptions {
                lift_speed_m_s: 0.0,
                ..Default::default()
            },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("lift_speed_m_s"), "{e}");
    }
}
