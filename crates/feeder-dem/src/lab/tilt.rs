//! Tilting plate (seed 10.2.2, Fig 24; the seed's proposed DEM test for μs and μr): a bed
//! of particles is fed onto a surface, the surface is tilted slowly from horizontal, and
//! the angle at which the material slides down it is read.
//!
//! DEM version: two beds side by side, one on a steel plate and one on a rubber plate
//! (rectangular meshes at z = 0, a gap between them), each `bed_length_d` × `bed_width_d`
//! particle diameters, rained from a loose random fill `bed_height_d` high, settled at rest. Instead of rotating
//! the plates, gravity is rotated about y at `rate_deg_s` (g = 9.81·(sin θ, 0, −cos θ);
//! the same loading of a rigid plate and cheaper: no moving mesh). The bed's core (the
//! particles that started ≥ 2 diameters inside its edges, which slump on their own) is
//! watched: its mean displacement and velocity along the plate. The sliding angle is the
//! tilt at which the core's mean down-slope speed first exceeds `slide_speed_m_s`
//! (default 0.03 m/s) in three consecutive 0.02 s samples (the angle of the first). Before
//! it fails, a bed creeps (its edges slump, contacts rearrange): a displacement that grows
//! with the angle, i.e. a speed ∝ the tilt rate (≈ 5–10 mm/s at 3 °/s), which the
//! threshold stays above. A block released at tan θs = μ accelerates at
//! g(sin θ − μ cos θ) ≈ g·ω·t / cos θs while the tilt grows at ω, so its speed reaches v
//! after t = √(2 v cos θs / (g ω)): 0.33 s at 3 °/s and μ 0.5, i.e. the criterion lags the
//! onset by ≈ 1°.
//!
//! What the angle means: a bed that cannot deform slides as a block at tan θ = μ of the
//! plate contact; a bed that can roll or shear internally moves earlier (its rolling
//! threshold or internal friction). The slip share over the 3° after it, the mean slip
//! speed at the plate of the core spheres touching it (vx − R·ωy) over the mean speed of
//! the whole core, tells which (≈ 1: the bed slides on the plate as a block; ≪ 1: it rolls
//! on its bottom layer or shears above it). The lab's φw 46° is a Jenike wall test (seed 7.1.2) under a normal
//! stress; the tilting plate is the seed's unloaded DEM proxy for it.

use std::collections::HashMap;
use std::path::Path;

use dem::{TriMesh, Vec3, World};

use super::{LabFigure, LabMaterial, LabWorld, bar};
use crate::{FeederDemError, io_err};

/// Laboratory wall friction angle on steel φw \[deg\] (seed 8.2, reference-data §2).
pub const LAB_WALL_FRICTION_DEG: f64 = 46.0;
/// Belt friction of seed 8.4.1 Method 1 ("use 0.4 for coal"), as an angle \[deg\].
pub fn method1_belt_friction_deg() -> f64 {
    0.4f64.atan().to_degrees()
}

/// Settings of the tilting-plate test.
#[derive(Debug, Clone, PartialEq)]
pub struct TiltOptions {
    /// Bed length along the slope in particle diameters (default 20).
    pub bed_length_d: f64,
    /// Bed width in particle diameters (default 12).
    pub bed_width_d: f64,
    /// Height of the loose random fill of the bed in particle diameters (default 6;
    /// ≈ 3 diameters once settled).
    pub bed_height_d: f64,
    /// Tilt rate \[deg/s\] (default 3).
    pub rate_deg_s: f64,
    /// Largest tilt \[deg\] (default 80).
    pub max_deg: f64,
    /// Settling time before the tilt \[s\] (default 0.8).
    pub settle_s: f64,
    /// Sliding criterion: mean down-slope speed of the core \[m/s\] (default 0.03).
    pub slide_speed_m_s: f64,
    /// Show a progress bar.
    pub progress: bool,
}

impl Default for TiltOptions {
    fn default() -> Self {
        Self {
            bed_length_d: 20.0,
            bed_width_d: 12.0,
            bed_height_d: 6.0,
            rate_deg_s: 3.0,
            max_deg: 80.0,
            settle_s: 0.8,
            slide_speed_m_s: 0.03,
            progress: false,
        }
    }
}

/// One plate's bed.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Bed {
    /// Plate material ("steel" or "rubber").
    pub plate: String,
    /// μs of the coal–plate contact.
    pub mu_plate: f64,
    /// Sliding angle \[deg\] (`None`: did not slide up to the largest tilt).
    pub slide_deg: Option<f64>,
    /// Slip share over the 3° after the sliding angle (mean of the samples): mean slip speed at the plate of the core spheres
    /// touching it (centre below 1.2 R; slip = vx − R·ωy, the down-slope speed of the
    /// contact point) / mean speed of the whole core. ≈ 1: the bed slides on the plate as
    /// a block; ≪ 1: it rolls on its bottom layer or shears above it.
    pub slip_share: Option<f64>,
    /// (tilt \[deg\], mean down-slope displacement of the core \[m\], its mean speed \[m/s\]).
    pub series: Vec<(f64, f64, f64)>,
    /// Particles in the bed, in its core.
    pub particles: (usize, usize),
}

/// Result of the tilting-plate test.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TiltResult {
    /// Steel and rubber beds.
    pub beds: Vec<Bed>,
    /// Simulated time \[s\].
    pub sim_time_s: f64,
    /// Wall time \[s\].
    pub wall_s: f64,
}

impl TiltResult {
    /// Figures: sliding angle on steel beside φw 46°, on rubber beside atan 0.4.
    pub fn figures(&self, m: &LabMaterial, o: &TiltOptions) -> Vec<LabFigure> {
        self.beds
            .iter()
            .map(|b| {
                let (lab, src) = if b.plate == "steel" {
                    (
                        Some(LAB_WALL_FRICTION_DEG),
                        "φw (Jenike wall test, seed 7.1.2 / 8.2)".to_string(),
                    )
                } else {
                    (
                        Some(method1_belt_friction_deg()),
                        "no lab value; seed 8.4.1 belt μ 0.4".to_string(),
                    )
                };
                let how = match b.slip_share {
                    Some(r) if r > 0.5 => format!(
                        "slid on the plate (slip at the plate / bed speed {r:.2})"
                    ),
                    Some(r) => format!(
                        "rolled on its bottom layer or sheared above it (slip at the plate / bed speed {r:.2})"
                    ),
                    None => String::new(),
                };
                LabFigure {
                    test: format!("tilting plate, {}", b.plate),
                    quantity: "θ_slide".into(),
                    unit: "deg".into(),
                    dem: b.slide_deg.unwrap_or(f64::NAN),
                    dem_se: None,
                    lab,
                    lab_source: src,
                    detail: format!(
                        "{} particles ({} in the core{}), gravity tilted at {:.1} °/s; {}; \
                         coal–{} μs {:.3} (atan μ = {:.1}°), μr {:.3}{}",
                        b.particles.0,
                        b.particles.1,
                        m.shape_suffix(", "),
                        o.rate_deg_s,
                        match b.slide_deg {
                            Some(_) =>
                                format!("slide = core speed > {:.3} m/s; {how}", o.slide_speed_m_s),
                            None => format!("did not slide up to {:.0}°", o.max_deg),
                        },
                        b.plate,
                        b.mu_plate,
                        b.mu_plate.atan().to_degrees(),
                        m.friction.mu_r,
                        ""
                    ),
                }
            })
            .collect()
    }
}

struct Tracker {
    /// id → initial x of the core particles
    core: HashMap<u64, f64>,
    z_bottom: f64,
    slide_deg: Option<f64>,
    ratios: Vec<f64>,
    above: usize,
    first_above: Option<(f64, f64)>,
    series: Vec<(f64, f64, f64)>,
}

impl Tracker {
    /// Mean displacement and speed along +x of the core, and the slip share.
    fn measure(&self, w: &World) -> (f64, f64, f64) {
        let (mut dx, mut vx, mut n) = (0.0, 0.0, 0usize);
        let (mut vb, mut nb) = (0.0, 0usize);
        for ((((id, p), v), om), r) in w
            .ids()
            .iter()
            .zip(w.positions())
            .zip(w.velocities())
            .zip(w.angular_velocities())
            .zip(w.radii())
        {
            if let Some(x0) = self.core.get(id) {
                dx += p.x - x0;
                vx += v.x;
                n += 1;
                if p.z < self.z_bottom {
                    // the contact point's velocity: v + ω × (−R ẑ), x component vx − R ωy
                    vb += v.x - r * om.y;
                    nb += 1;
                }
            }
        }
        if n == 0 {
            return (f64::NAN, f64::NAN, f64::NAN);
        }
        let ratio = if nb > 0 && vx.abs() > 1e-12 {
            (vb / nb as f64) / (vx / n as f64)
        } else {
            f64::NAN
        };
        (dx / n as f64, vx / n as f64, ratio)
    }
}

/// Runs the tilting-plate test (steel and rubber beds in one world).
pub fn run(m: &LabMaterial, o: &TiltOptions) -> Result<TiltResult, FeederDemError> {
    let inv =
        |f: &str, v: f64, r: &str| Err(FeederDemError::Invalid(format!("tilt: {f} = {v}: {r}")));
    for (f, v, lo) in [
        ("bed_length_d", o.bed_length_d, 6.0),
        ("bed_width_d", o.bed_width_d, 6.0),
    ] {
        if !(v.is_finite() && v >= lo) {
            return inv(
                f,
                v,
                "must be ≥ 6 diameters (the core is 2 d inside the edges)",
            );
        }
    }
    if !(o.bed_height_d.is_finite() && o.bed_height_d >= 1.5) {
        return inv("bed_height_d", o.bed_height_d, "must be ≥ 1.5 diameters");
    }
    if !(o.rate_deg_s.is_finite() && o.rate_deg_s > 0.0 && o.rate_deg_s <= 90.0) {
        return inv("rate_deg_s", o.rate_deg_s, "must be in (0, 90]");
    }
    if !(o.max_deg.is_finite() && o.max_deg > 0.0 && o.max_deg <= 89.0) {
        return inv("max_deg", o.max_deg, "must be in (0, 89]");
    }
    if !(o.settle_s.is_finite() && o.settle_s > 0.0) {
        return inv("settle_s", o.settle_s, "must be > 0");
    }
    if !(o.slide_speed_m_s.is_finite() && o.slide_speed_m_s > 0.0) {
        return inv("slide_speed_m_s", o.slide_speed_m_s, "must be > 0");
    }
    let t0 = std::time::Instant::now();
    let d = 2.0 * m.radius_m;
    let (lb, wb) = (o.bed_length_d * d, o.bed_width_d * d);
    let gap = 4.0 * d;
    let run_out = 8.0 * d;
    let mut lw = LabWorld::new(
        m,
        Vec3::new(-2.0 * d, -wb - gap, -4.0 * d),
        Vec3::new(lb + run_out + 2.0 * d, wb + gap, (o.bed_height_d + 4.0) * d),
    )?;
    let h = o.bed_height_d * d;
    let plates = [
        ("steel", lw.steel, m.friction.mu_s_coal_steel, -1.0),
        ("rubber", lw.rubber, m.friction.mu_s_coal_rubber, 1.0),
    ];
    let mut trackers = vec![];
    let mut counts = vec![];
    for (_, mat, _, side) in plates {
        // plate: the bed's footprint plus one diameter each side and the run-out downslope
        let (y0, y1) = if side < 0.0 {
            (-0.5 * gap - wb - 2.0 * d, -0.5 * gap)
        } else {
            (0.5 * gap, 0.5 * gap + wb + 2.0 * d)
        };
        lw.world
            .add_mesh(TriMesh::rectangle_z(-d, lb + run_out, y0, y1, 0.0)?, mat)?;
        let (ya, yb) = (y0 + d, y1 - d);
        let before = lw.world.sphere_count();
        let n = lw.fill_random(
            Vec3::new(0.0, ya, 0.0),
            Vec3::new(lb, yb, h),
            &|_| true,
            super::density::POUR_SOLID_FRACTION,
        )?;
        counts.push((n, before, lw.world.sphere_count(), (ya, yb)));
    }
    let total_tilt_s = o.max_deg / o.rate_deg_s;
    let bar = bar(o.settle_s + total_tilt_s, o.progress, "tilting plate");
    let t_start = lw.world.time_s();
    lw.run_for(o.settle_s, 0.05, bar.as_ref(), t_start, &mut |_| Ok(true))?;
    // the core of each bed, from the settled positions
    for (n, _, _, (ya, yb)) in &counts {
        let mut core = HashMap::new();
        for (id, p) in lw.world.ids().iter().zip(lw.world.positions()) {
            if p.x > 2.0 * d && p.x < lb - 2.0 * d && p.y > ya + 2.0 * d && p.y < yb - 2.0 * d {
                core.insert(*id, p.x);
            }
        }
        let _ = n;
        trackers.push(Tracker {
            core,
            z_bottom: 1.2 * m.radius_m,
            slide_deg: None,
            ratios: vec![],
            above: 0,
            first_above: None,
            series: vec![],
        });
    }
    let rate = o.rate_deg_s;
    let t_tilt = lw.world.time_s();
    let (v_th, max_deg) = (o.slide_speed_m_s, o.max_deg);
    lw.run_for(total_tilt_s, 0.02, bar.as_ref(), t_start, &mut |w| {
        let theta = (rate * (w.time_s() - t_tilt)).min(max_deg);
        let th = theta.to_radians();
        w.set_gravity(Vec3::new(9.81 * th.sin(), 0.0, -9.81 * th.cos()));
        let mut done = true;
        for t in trackers.iter_mut() {
            let (dx, vx, ratio) = t.measure(w);
            t.series.push((theta, dx, vx));
            if t.slide_deg.is_none() {
                if vx > v_th {
                    if t.above == 0 {
                        t.first_above = Some((theta, ratio));
                        t.ratios.clear();
                    }
                    t.ratios.push(ratio);
                    t.above += 1;
                    if t.above >= 3 {
                        if let Some((a, _)) = t.first_above {
                            t.slide_deg = Some(a);
                        }
                    }
                } else {
                    t.above = 0;
                }
            } else if t.slide_deg.is_some_and(|a| theta <= a + 3.0) {
                t.ratios.push(ratio);
            }
            // watch 3° past the slide for the plot
            done &= t.slide_deg.is_some_and(|a| theta > a + 3.0);
        }
        if let Some(b) = &bar {
            let s: Vec<String> = trackers
                .iter()
                .zip(["steel", "rubber"])
                .map(|(t, n)| match t.slide_deg {
                    Some(a) => format!("{n} slid at {a:.1}°"),
                    None => format!("{n} {:.3} m", t.series.last().map_or(0.0, |s| s.1)),
                })
                .collect();
            b.set_message(format!("tilt {theta:.1}° · {}", s.join(" · ")));
        }
        Ok(!done)
    })?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let beds = plates
        .iter()
        .zip(trackers)
        .zip(&counts)
        .map(|(((name, _, mu, _), t), c)| Bed {
            plate: name.to_string(),
            mu_plate: *mu,
            slide_deg: t.slide_deg,
            slip_share: {
                let r: Vec<f64> = t.ratios.iter().copied().filter(|x| x.is_finite()).collect();
                (t.slide_deg.is_some() && !r.is_empty())
                    .then(|| r.iter().sum::<f64>() / r.len() as f64)
            },
            series: t.series,
            particles: (c.0, t.core.len()),
        })
        .collect();
    Ok(TiltResult {
        beds,
        sim_time_s: lw.world.time_s() - t_start,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// PNG: mean down-slope displacement of each bed's core against the tilt angle, with the
/// sliding angles, φw 46° and atan 0.4 marked.
pub fn plot(path: &Path, r: &TiltResult, title: &str) -> Result<(), FeederDemError> {
    use plotters::prelude::*;
    feeder_model::atomic::write_with(path, |tmp| -> std::io::Result<()> {
        // inside the write the messages alone; the error names the final path
        let e = |m: String| std::io::Error::other(m);
        let root = BitMapBackend::new(tmp, (1000, 650)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
        let amax = r
            .beds
            .iter()
            .flat_map(|b| b.series.iter().map(|s| s.0))
            .fold(LAB_WALL_FRICTION_DEG + 4.0, f64::max);
        let dmax = r
            .beds
            .iter()
            .flat_map(|b| b.series.iter().map(|s| s.1))
            .filter(|x| x.is_finite())
            .fold(0.05, f64::max)
            .min(0.5);
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..amax, -0.01..dmax * 1.1)
            .map_err(|x| e(x.to_string()))?;
        c.configure_mesh()
            .x_desc("plate tilt [deg]")
            .y_desc("mean down-slope displacement of the bed core [m]")
            .draw()
            .map_err(|x| e(x.to_string()))?;
        for (b, col) in r.beds.iter().zip([BLUE, GREEN]) {
            let label = match b.slide_deg {
                Some(a) => format!(
                    "{} plate (μs {:.2}): slides at {a:.1}°",
                    b.plate, b.mu_plate
                ),
                None => format!("{} plate (μs {:.2}): no slide", b.plate, b.mu_plate),
            };
            c.draw_series(LineSeries::new(
                b.series
                    .iter()
                    .filter(|s| s.1.is_finite())
                    .map(|s| (s.0, s.1.min(dmax * 1.1))),
                col.stroke_width(2),
            ))
            .map_err(|x| e(x.to_string()))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
            if let Some(a) = b.slide_deg {
                c.draw_series(LineSeries::new([(a, 0.0), (a, dmax)], col.stroke_width(1)))
                    .map_err(|x| e(x.to_string()))?;
            }
        }
        for (a, col, label) in [
            (
                LAB_WALL_FRICTION_DEG,
                RED,
                "lab φw 46° (steel liner, wall shear test)".to_string(),
            ),
            (
                method1_belt_friction_deg(),
                BLACK,
                "atan 0.4 = 21.8° (seed 8.4.1 belt μ)".to_string(),
            ),
        ] {
            c.draw_series(LineSeries::new(
                [(a, -0.01), (a, dmax * 1.1)],
                col.stroke_width(1),
            ))
            .map_err(|x| e(x.to_string()))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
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

    #[test]
    fn reference_angles_and_bad_options() {
        assert!((method1_belt_friction_deg() - 21.801).abs() < 0.01);
        let m = super::super::test_material();
        for (o, f) in [
            (
                TiltOptions {
                    rate_deg_s: -1.0,
                    ..Default::default()
                },
                "rate_deg_s",
            ),
            (
                TiltOptions {
                    bed_width_d: 3.0,
                    ..Default::default()
                },
                "bed_width_d",
            ),
            (
                TiltOptions {
                    max_deg: 95.0,
                    ..Default::default()
                },
                "max_deg",
            ),
        ] {
            let e = run(&m, &o).unwrap_err().to_string();
            assert!(e.contains(f), "{e}");
        }
    }
}
