//! Results of a shear test and their analysis: stages, the effective yield locus, Mohr's δ,
//! block statistics.

use super::*;

/// Which test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum CellKind {
    /// Coal on coal: vaned rotating base, vaned lid (δ).
    Internal,
    /// Coal on a steel plate: flat rotating steel plate, vaned lid (φw).
    Wall,
}

/// Averaged results of one stress level (steady window).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ShearStage {
    /// Target (applied) normal stress σ★ \[Pa\].
    pub target_pa: f64,
    /// Mean stress of the lid on the bed F_lid/A \[Pa\].
    pub lid_pa: f64,
    /// Normal stress on the measuring plane (shear plane, or the plate) \[Pa\].
    pub sigma_pa: f64,
    /// Shear stress on it \[Pa\].
    pub tau_pa: f64,
    /// τ/σ (ratio of the window means).
    pub ratio: f64,
    /// Standard error of τ/σ (block means of the window).
    pub ratio_se: f64,
    /// Relative drift of τ/σ: (second half − first half)/mean of the window.
    pub ratio_drift: f64,
    /// Steady-state angle atan(τ/σ) \[deg\].
    pub angle_deg: f64,
    /// Its standard error \[deg\].
    pub angle_se_deg: f64,
    /// Height of the shear-zone centre (internal) / of the plate (wall) \[m\].
    pub band_z_m: f64,
    /// Thickness of the shear zone (0.1 < u < 0.9, at least 2 bins) \[m\].
    pub band_thickness_m: f64,
    /// Bulk density in the shear zone \[kg/m³\].
    pub band_density_kg_m3: f64,
    /// Bulk density of the whole bed between the plates \[kg/m³\].
    pub bed_density_kg_m3: f64,
    /// Inertial number I = γ̇ d/√(σ/ρp) in the shear zone.
    pub inertial_number: f64,
    /// Base / plate normal force over (lid force + bed weight) (1 in equilibrium; internal).
    pub weight_balance: f64,
    /// −T_base / T_lid (1 in equilibrium).
    pub torque_balance: f64,
    /// Mean lid height (lid plate) \[m\].
    pub lid_z_m: f64,
    /// Normalised azimuthal velocity profile u(z) = v_θ/(Ω r): (z bin centre \[m\], u).
    pub profile: Vec<(f64, f64)>,
    /// Rolling of the layer on the base: mean azimuthal speed of the spheres' lowest
    /// points relative to their centres, over Ω·r (0: no spin, 1: rolling with the base).
    pub base_roll: f64,
    /// τ/σ over the whole level in 20 blocks: (time since the level started \[s\], τ/σ).
    pub history: Vec<(f64, f64)>,
}

/// One test (all levels).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShearTest {
    /// Which test.
    pub kind: CellKind,
    /// Spheres.
    pub spheres: usize,
    /// Time step \[s\].
    pub time_step_s: f64,
    /// Simulated time \[s\].
    pub simulated_s: f64,
    /// Wall time \[s\].
    pub wall_s: f64,
    /// The levels in the order run.
    pub stages: Vec<ShearStage>,
}

/// The yield locus through the steady-state points and Jenike's δ.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Locus {
    /// Slope tan φ of the fitted line τ = c + σ tan φ.
    pub slope: f64,
    /// Intercept c \[Pa\] (0 with one point: the line through the origin).
    pub intercept_pa: f64,
    /// φ = atan(slope) \[deg\].
    pub phi_deg: f64,
    /// δ of each level from the Mohr circle tangent to the line at its point \[deg\].
    pub delta_levels_deg: Vec<f64>,
    /// Mean δ \[deg\].
    pub delta_deg: f64,
    /// Spread of δ over the levels (standard deviation; 0 for one level) \[deg\].
    pub delta_spread_deg: f64,
    /// atan of the least-squares slope through the origin (c = 0) \[deg\].
    pub delta_origin_deg: f64,
}

/// Mohr circle through (σ, τ) tangent there to a line of slope `slope` = tan φ: centre
/// s = σ + τ·tanφ, radius R = τ/cos φ = τ·√(1 + tan²φ); returns (σ1, σ2, δ) with
/// sin δ = (σ1 − σ2)/(σ1 + σ2) = R/s \[Pa, Pa, deg\]. For the line through the origin
/// (τ = σ tan φ) δ = φ.
pub fn mohr_delta(sigma: f64, tau: f64, slope: f64) -> (f64, f64, f64) {
    let s = sigma + tau * slope;
    let r = tau * (1.0 + slope * slope).sqrt();
    let d = (r / s).clamp(-1.0, 1.0).asin().to_degrees();
    (s + r, s - r, d)
}

/// Fits the yield locus through steady-state points (σ, τ) \[Pa\] (least squares; one
/// point: the line through the origin) and applies Jenike's EYL construction per point.
pub fn effective_yield_locus(points: &[(f64, f64)]) -> Option<Locus> {
    if points.is_empty() {
        return None;
    }
    let n = points.len() as f64;
    let sxx: f64 = points.iter().map(|p| p.0 * p.0).sum();
    let sxy: f64 = points.iter().map(|p| p.0 * p.1).sum();
    let origin_slope = sxy / sxx;
    let (slope, c) = if points.len() == 1 {
        (origin_slope, 0.0)
    } else {
        let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
        let my = points.iter().map(|p| p.1).sum::<f64>() / n;
        let vxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
        if vxx <= 1e-12 * sxx {
            (origin_slope, 0.0)
        } else {
            let b = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / vxx;
            (b, my - b * mx)
        }
    };
    let deltas: Vec<f64> = points
        .iter()
        .map(|&(s, t)| mohr_delta(s, t, slope).2)
        .collect();
    let mean = deltas.iter().sum::<f64>() / n;
    let spread = if deltas.len() > 1 {
        (deltas.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    Some(Locus {
        slope,
        intercept_pa: c,
        phi_deg: slope.atan().to_degrees(),
        delta_levels_deg: deltas,
        delta_deg: mean,
        delta_spread_deg: spread,
        delta_origin_deg: origin_slope.atan().to_degrees(),
    })
}

/// Volume of a sphere (centre height zc, radius r) between the planes z0 < z1 \[m³\].
pub fn sphere_slab_volume_m3(zc: f64, r: f64, z0: f64, z1: f64) -> f64 {
    let a = (z0 - zc).clamp(-r, r);
    let b = (z1 - zc).clamp(-r, r);
    if b <= a {
        return 0.0;
    }
    // ∫ π (r² − u²) du
    std::f64::consts::PI * (r * r * (b - a) - (b * b * b - a * a * a) / 3.0)
}

/// Mean and standard error (of `BLOCKS` block means) of a series; drift = (mean of the
/// second half − first half)/|mean|.
pub(super) fn block_stats(x: &[f64]) -> (f64, f64, f64) {
    let n = x.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let nb = BLOCKS.min(n);
    let bl = n / nb;
    let bm: Vec<f64> = (0..nb)
        .map(|k| x[k * bl..(k + 1) * bl].iter().sum::<f64>() / bl as f64)
        .collect();
    let bmean = bm.iter().sum::<f64>() / nb as f64;
    let se = if nb > 1 {
        (bm.iter().map(|b| (b - bmean).powi(2)).sum::<f64>() / ((nb - 1) * nb) as f64).sqrt()
    } else {
        0.0
    };
    let h = n / 2;
    let m1 = x[..h.max(1)].iter().sum::<f64>() / h.max(1) as f64;
    let m2 = x[h..].iter().sum::<f64>() / (n - h) as f64;
    (mean, se, (m2 - m1) / mean.abs().max(f64::MIN_POSITIVE))
}
