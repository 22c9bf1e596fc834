//! Both tests (δ and φw) at the options, their report against the lab's figures.

use super::*;

/// Both tests with their figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShearCellReport {
    /// Coal–coal test.
    pub internal: Option<ShearTest>,
    /// Its yield locus and δ.
    pub locus: Option<Locus>,
    /// Wall test.
    pub wall: Option<ShearTest>,
}

/// Runs the tests the options ask for.
pub fn run(m: &LabMaterial, opts: &ShearCellOptions) -> Result<ShearCellReport, FeederDemError> {
    opts.validate(m)?;
    let total = opts.test_time_s() * (opts.internal as u8 + opts.wall as u8) as f64;
    let bar = crate::run::progress_bar(total, opts.progress);
    let mut off = 0.0;
    let internal = if opts.internal {
        let t = run_test(m, opts, CellKind::Internal, bar.as_ref(), off)?;
        off += opts.test_time_s();
        Some(t)
    } else {
        None
    };
    let wall = if opts.wall {
        Some(run_test(m, opts, CellKind::Wall, bar.as_ref(), off)?)
    } else {
        None
    };
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let locus = internal.as_ref().and_then(|t| {
        effective_yield_locus(
            &t.stages
                .iter()
                .map(|s| (s.sigma_pa, s.tau_pa))
                .collect::<Vec<_>>(),
        )
    });
    Ok(ShearCellReport {
        internal,
        locus,
        wall,
    })
}

pub(super) fn rms(x: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = x.collect();
    if v.is_empty() {
        return 0.0;
    }
    (v.iter().map(|a| a * a).sum::<f64>() / v.len() as f64).sqrt()
}

impl ShearCellReport {
    /// The figures: δ beside 57°, φw beside 46°, and per level the steady-state angle, the
    /// shear-zone bulk density and the wall angle (no lab value).
    pub fn figures(&self) -> Vec<LabFigure> {
        let mut out = vec![];
        let fig = |test: &str, q: &str, unit: &str, dem, se, lab, detail: String| LabFigure {
            test: test.into(),
            quantity: q.into(),
            unit: unit.into(),
            dem,
            dem_se: se,
            lab,
            lab_source: if lab.is_some() {
                LAB_SOURCE.into()
            } else {
                "—".into()
            },
            detail,
        };
        if let (Some(t), Some(l)) = (&self.internal, &self.locus) {
            let se = rms(t.stages.iter().map(|s| s.angle_se_deg));
            let levels: Vec<String> = t
                .stages
                .iter()
                .zip(&l.delta_levels_deg)
                .map(|(s, d)| format!("{:.0} kPa: {d:.1}°", s.target_pa / 1e3))
                .collect();
            out.push(fig(
                "Jenike shear cell (coal–coal)",
                "δ",
                "deg",
                l.delta_deg,
                Some(l.delta_spread_deg.max(se)),
                Some(LAB_DELTA_DEG),
                format!(
                    "ring shear cell, {} spheres, steady-state points fitted τ = {:.0} Pa + σ·tan {:.1}°; \
                     δ per level (Mohr circle tangent at the point) {}; through the origin {:.1}°; \
                     ± = max(spread over levels, window SE)",
                    t.spheres,
                    l.intercept_pa,
                    l.phi_deg,
                    levels.join(", "),
                    l.delta_origin_deg
                ),
            ));
            let ratio = l.slope;
            out.push(fig(
                "shear cell, zero-extension reading",
                "asin τ/σ",
                "deg",
                ratio.clamp(-1.0, 1.0).asin().to_degrees(),
                None,
                None,
                "φ if the horizontal plane is a zero-extension plane (coaxial critical state, \
                 Davis 1968: τ/σ = sin φ); informative"
                    .into(),
            ));
            for s in &t.stages {
                let kpa = s.target_pa / 1e3;
                out.push(fig(
                    &format!("shear cell at {kpa:.0} kPa"),
                    "atan τ/σ",
                    "deg",
                    s.angle_deg,
                    Some(s.angle_se_deg),
                    None,
                    format!(
                        "σ {:.0} Pa (lid {:.0}), τ {:.0} Pa, band at z {:.2} m ({:.2} m thick), I {:.4}, \
                         drift {:+.1} %, base/(lid+W) {:.3}, −T_base/T_lid {:.3}",
                        s.sigma_pa,
                        s.lid_pa,
                        s.tau_pa,
                        s.band_z_m,
                        s.band_thickness_m,
                        s.inertial_number,
                        100.0 * s.ratio_drift,
                        s.weight_balance,
                        s.torque_balance
                    ),
                ));
                out.push(fig(
                    &format!("shear zone ρb at {kpa:.0} kPa"),
                    "ρb",
                    "kg/m³",
                    s.band_density_kg_m3,
                    None,
                    None,
                    format!(
                        "dilated shear zone z {:.2}–{:.2} m; whole bed {:.0} kg/m³",
                        s.band_z_m - 0.5 * s.band_thickness_m,
                        s.band_z_m + 0.5 * s.band_thickness_m,
                        s.bed_density_kg_m3
                    ),
                ));
            }
        }
        if let Some(t) = &self.wall {
            let angles: Vec<f64> = t.stages.iter().map(|s| s.angle_deg).collect();
            let n = angles.len() as f64;
            let mean = angles.iter().sum::<f64>() / n;
            let spread = if angles.len() > 1 {
                (angles.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
            } else {
                0.0
            };
            let se = rms(t.stages.iter().map(|s| s.angle_se_deg));
            out.push(fig(
                "Jenike wall test (coal–steel)",
                "φw",
                "deg",
                mean,
                Some(spread.max(se)),
                Some(LAB_WALL_DEG),
                format!(
                    "steel plate rotating under the bed ({} spheres), mean over {} levels of \
                     atan(τw/σw) on the plate; ± = max(spread, window SE)",
                    t.spheres,
                    angles.len()
                ),
            ));
            for s in &t.stages {
                out.push(fig(
                    &format!("wall test at {:.0} kPa", s.target_pa / 1e3),
                    "φw",
                    "deg",
                    s.angle_deg,
                    Some(s.angle_se_deg),
                    None,
                    format!(
                        "σw {:.0} Pa (lid {:.0}), τw {:.0} Pa, drift {:+.1} %, bed {:.0} kg/m³, \
                         layer on the plate at u₀ {:.2} of the plate speed",
                        s.sigma_pa,
                        s.lid_pa,
                        s.tau_pa,
                        100.0 * s.ratio_drift,
                        s.bed_density_kg_m3,
                        s.profile.first().map_or(f64::NAN, |p| p.1)
                    ),
                ));
            }
        }
        out
    }
}

/// Runs the shear-cell tests and returns δ and φw beside the laboratory's values.
pub fn figures(m: &LabMaterial, opts: &ShearCellOptions) -> Result<Vec<LabFigure>, FeederDemError> {
    Ok(run(m, opts)?.figures())
}
