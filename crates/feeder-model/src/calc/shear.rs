//! Horizontal shear resistance of the material under the hopper (seed 8.4).

use serde::Serialize;

use super::{CalcError, G_M_S2, Result, check_finite};
use crate::scenario::{Hopper, Material};

/// Bridgestone shear (seed 8.4.1).
#[derive(Debug, Clone, Serialize)]
pub struct Method1 {
    /// μ, belt friction (0.4 for coal).
    pub belt_friction_mu: f64,
    /// Hh as given, m.
    pub height_given_m: f64,
    /// 3·Bs, the cap on Hh, m.
    pub height_cap_m: f64,
    /// min(Hh, 3·Bs), m.
    pub height_used_m: f64,
    /// Whether the cap applied.
    pub capped: bool,
    /// T = μ·Bs·Lh·ρe·min(Hh, 3Bs)·g/3, N.
    pub shear_n: f64,
    /// The same with the uncapped Hh, N (for reference only).
    pub shear_uncapped_n: f64,
}

/// Method 1 (Bridgestone, seed 8.4.1):
/// `T = (1000/3)·μ·Bs·Lh·ρe[t/m³]·Hh·g` with `Hh ≤ 3·Bs`, i.e. `μ·Bs·Lh·ρe[kg/m³]·Hh·g/3` N.
pub fn method1(hopper: &Hopper, material: &Material) -> Method1 {
    let mu = material.belt_friction_mu;
    let cap = 3.0 * hopper.skirt_width_m;
    let used = hopper.height_m.min(cap);
    let t = |h: f64| {
        mu * hopper.skirt_width_m
            * hopper.length_m
            * material.hopper_bulk_density_kg_m3
            * h
            * G_M_S2
            / 3.0
    };
    Method1 {
        belt_friction_mu: mu,
        height_given_m: hopper.height_m,
        height_cap_m: cap,
        height_used_m: used,
        capped: hopper.height_m > cap,
        shear_n: t(used),
        shear_uncapped_n: t(hopper.height_m),
    }
}

/// Which surcharge pressure formula Method 2 uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// The seed's printed formula: the head hs (m) is added to a pressure (Pa). Reproduces
    /// the seed's 81.24 kN.
    SeedLiteral,
    /// Dimensionally correct: γ·hs (Pa). ≈ 86.8 kN for CV014.
    Corrected,
}

impl Variant {
    /// Label for tables.
    pub fn label(self) -> &'static str {
        match self {
            Variant::SeedLiteral => "seed-literal (hs added as metres)",
            Variant::Corrected => "corrected (γ·hs)",
        }
    }
}

/// Roberts / AS 3774 shear with every intermediate (seed 8.4.2). SI units, angles in rad.
#[derive(Debug, Clone, Serialize)]
pub struct Method2 {
    /// Which surcharge formula.
    pub variant: Variant,
    /// Hs = D·tan φr / 2, actual surcharge head, m.
    pub surcharge_head_m: f64,
    /// hs = Hs/(ms + 2), effective surcharge head, m.
    pub effective_head_m: f64,
    /// R = D/(2(1 + mc)), effective radius, m.
    pub effective_radius_m: f64,
    /// e^(−Kj·tan φw·H/R), Janssen decay over the vertical-wall height.
    pub janssen_decay: f64,
    /// ps, hopper surcharge pressure, Pa (for the seed-literal variant the hs term is
    /// numerically metres, see [`Variant::SeedLiteral`]).
    pub surcharge_pressure_pa: f64,
    /// η = ½[φw + asin(sin φw / sin δ)], rad.
    pub eta_rad: f64,
    /// khf = 2(1 + sin δ cos 2η)/(2 − sin δ (1 + cos 2(α + η))).
    pub khf: f64,
    /// j = (m + 1){khf (1 + tan φw/tan α) − 1}.
    pub j: f64,
    /// kFm = (1 + sin δ)/(1 − sin δ cos 2(α + η)).
    pub kfm: f64,
    /// pvod, vertical design pressure at the outlet, Pa.
    pub pvod_pa: f64,
    /// qf = (π/4)^m · pvod/(γ·BF) (the seed writes B; BF is used, reference-data §3).
    pub qf: f64,
    /// Vf = qf·γ·Lh^(1−m)·BF^(2+m), vertical load on the belt (flow), N.
    pub vertical_load_n: f64,
    /// μs = sin δ.
    pub mu_s: f64,
    /// μE = (μs cos ψ − sin ψ)/(cos(θ + ψ) + μs sin(θ + ψ)).
    pub mu_e: f64,
    /// Ff = μE·Vf, shear resistance, N.
    pub shear_n: f64,
}

/// Method 2 (A.W. Roberts / AS 3774, seed 8.4.2) on a feeder of inclination `theta_rad`
/// (θ = 0 for CV013/CV014; pass `feeder.inclination_rad`).
///
/// Errors if the inputs together make an intermediate non-physical (j ≤ 1, φw ≥ δ).
pub fn method2(
    hopper: &Hopper,
    material: &Material,
    theta_rad: f64,
    variant: Variant,
) -> Result<Method2> {
    let gamma = material.specific_weight_n_m3;
    let (d, bf, lh) = (hopper.diameter_m, hopper.front_width_m, hopper.length_m);
    let (m, mc, ms) = (
        hopper.hopper_factor_m,
        hopper.bin_factor_mc,
        hopper.surcharge_factor_ms,
    );
    let alpha = hopper.half_angle_rad;
    let phi_w = material.wall_friction_angle_rad;
    let delta = material.effective_friction_angle_rad;
    let psi = material.release_angle_rad;

    let surcharge_head_m = d * material.repose_angle_rad.tan() / 2.0;
    let effective_head_m = surcharge_head_m / (ms + 2.0);
    let r = d / (2.0 * (1.0 + mc));
    let k = hopper.pressure_ratio_kj * phi_w.tan();
    let decay = (-k * hopper.wall_contact_height_m / r).exp();
    let head_term = match variant {
        Variant::SeedLiteral => effective_head_m,
        Variant::Corrected => gamma * effective_head_m,
    };
    let ps = gamma * r / k * (1.0 - decay) + head_term * decay;

    let ratio = phi_w.sin() / delta.sin();
    if ratio.is_nan() || ratio >= 1.0 {
        return Err(CalcError::NonPhysical {
            quantity: "sin φw / sin δ",
            value: ratio,
            reason: "must be < 1 (wall friction angle below the effective friction angle)"
                .to_string(),
        });
    }
    let eta = 0.5 * (phi_w + ratio.asin());
    let sd = delta.sin();
    let khf =
        2.0 * (1.0 + sd * (2.0 * eta).cos()) / (2.0 - sd * (1.0 + (2.0 * (alpha + eta)).cos()));
    let j = (m + 1.0) * (khf * (1.0 + phi_w.tan() / alpha.tan()) - 1.0);
    if j.is_nan() || j <= 1.0 + 1e-9 {
        return Err(CalcError::NonPhysical {
            quantity: "j",
            value: j,
            reason: "Roberts' pvod needs j > 1 (steeper hopper or higher wall friction)"
                .to_string(),
        });
    }
    let kfm = (1.0 + sd) / (1.0 - sd * (2.0 * (alpha + eta)).cos());
    let denom = 2.0 * (j - 1.0) * alpha.tan();
    let pvod = kfm * (gamma * bf / denom + (ps - gamma * d / denom) * (bf / d).powf(j));
    let pvod = check_finite("pvod", pvod)?;
    if pvod <= 0.0 {
        return Err(CalcError::NonPhysical {
            quantity: "pvod",
            value: pvod,
            reason: "vertical design pressure must be positive".to_string(),
        });
    }
    let qf = (std::f64::consts::PI / 4.0).powf(m) * pvod / (gamma * bf);
    let vf = qf * gamma * lh.powf(1.0 - m) * bf.powf(2.0 + m);
    let mu_s = sd;
    let mu_e =
        (mu_s * psi.cos() - psi.sin()) / ((theta_rad + psi).cos() + mu_s * (theta_rad + psi).sin());
    let ff = check_finite("Ff", mu_e * vf)?;
    Ok(Method2 {
        variant,
        surcharge_head_m,
        effective_head_m,
        effective_radius_m: r,
        janssen_decay: decay,
        surcharge_pressure_pa: ps,
        eta_rad: eta,
        khf,
        j,
        kfm,
        pvod_pa: pvod,
        qf,
        vertical_load_n: vf,
        mu_s,
        mu_e,
        shear_n: ff,
    })
}
