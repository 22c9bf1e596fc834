//! Contact laws, assembled from sub-models in the manner of LAMMPS `GRANULAR`: a normal
//! model, a damping model, a tangential model, a rolling model and a cohesion model,
//! composed per material pair ([`ContactModel`]). The Hertz–Mindlin (no-slip) law of
//! reference-data §6 (the EDEM default) is `ContactModel::default()`.
//!
//! Sub-models are enums rather than trait objects so that the hot pair kernel is one
//! monomorphic function whose branches are predictable; the material algebra of each pair
//! (E*, G*, β, …) is precomputed once into [`PairConstants`].
//!
//! Sign conventions: for a pair (i, j) the unit normal `n` points from j to i (for a wall
//! from the wall to the particle), the overlap is δn = Ri + Rj − |xi − xj| > 0, and the
//! returned force acts on i (−F acts on j).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

type V3 = Vector3<f64>;

/// Normal elastic model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum NormalModel {
    /// Hertz: Fn = 4/3 · E* · √R* · δn^(3/2) (reference-data §6, the seed's typo corrected).
    #[default]
    Hertz,
}

/// Normal and tangential dissipation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum DampingModel {
    /// EDEM/LIGGGHTS viscous damping from the restitution e:
    /// Fn_d = −2√(5/6) β √(Sn m*) vn, Ft_d = −2√(5/6) β √(St m*) vt,
    /// β = ln e / √(ln² e + π²), Sn = 2E*√(R*δn), St = 8G*√(R*δn).
    #[default]
    ViscousRestitution,
    /// No damping (elastic contacts; e is ignored).
    None,
}

/// Tangential model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TangentialModel {
    /// Mindlin no-slip spring Ft = −St·δt with per-contact history δt, projected into the
    /// current tangent plane every step and truncated at the Coulomb limit μs·|Fn|
    /// (LIGGGHTS `tangential history`; no tangential damping while sliding).
    #[default]
    MindlinHistory,
    /// Frictionless contacts.
    None,
}

/// Which radius multiplies the rolling-friction torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RollingRadius {
    /// EDEM: τi = −μr·Fn·Ri·ω̂, each particle with its own radius (reference-data §6).
    #[default]
    Particle,
    /// LIGGGHTS `rolling_friction cdt`: both particles use R* = RiRj/(Ri+Rj) (walls: Ri),
    /// and, as LIGGGHTS 3.8 does, the unit vector is ω_rel/|ω_rel| with its twisting part
    /// removed afterwards, so |τ| = μr·Fn·R*·|ω⊥|/|ω_rel| (smaller than EDEM's when the
    /// pair also twists).
    Effective,
}

/// Rolling resistance model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RollingModel {
    /// Constant directional torque τ = −μr·Fn_el·R·ω̂rel (ω̂rel the unit relative angular
    /// velocity ωi − ωj with its twisting part about n removed). To keep a resting particle
    /// from jittering, the torque is limited so that it cannot reverse the relative angular
    /// velocity within one step: |τ| ≤ |ωrel| / (Δt·(Ri/Ii + Rj/Ij)).
    #[default]
    ConstantTorque,
    /// The same torque without the no-reversal limit (as LIGGGHTS 3.8 `rolling_friction
    /// cdt`): a resting particle's torque flips sign every step.
    ConstantTorqueUnlimited,
    /// No rolling resistance.
    None,
}

/// Cohesion model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CohesionModel {
    /// EDEM linear cohesion: attractive normal force F = k·A, A = π a² the area of the
    /// overlap circle of the two undeformed spheres; off when k = 0.
    #[default]
    Linear,
}

/// A contact law composed of sub-models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct ContactModel {
    /// Normal elastic model.
    pub normal: NormalModel,
    /// Damping model.
    pub damping: DampingModel,
    /// Tangential model.
    pub tangential: TangentialModel,
    /// Rolling model.
    pub rolling: RollingModel,
    /// Radius convention of the rolling model.
    pub rolling_radius: RollingRadius,
    /// Cohesion model.
    pub cohesion: CohesionModel,
}

impl ContactModel {
    /// The LIGGGHTS 3.8 composition of the shared deck: `hertz tangential history
    /// rolling_friction cdt` (rolling torque with R*).
    pub fn liggghts_cdt() -> Self {
        Self {
            rolling_radius: RollingRadius::Effective,
            ..Self::default()
        }
    }
}

/// Precomputed constants of one material pair: the inner loop does no material algebra.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairConstants {
    /// 4/3 E* \[Pa\].
    pub c_fn: f64,
    /// 2 E* \[Pa\] (Sn = c_sn √(R*δ)).
    pub c_sn: f64,
    /// 8 G* \[Pa\] (St = c_st √(R*δ)).
    pub c_st: f64,
    /// 2√(5/6)·|β| (0 without damping).
    pub damp: f64,
    /// √(St/Sn) = √(4G*/E*): γt = γn·tn_ratio.
    pub tn_ratio: f64,
    /// μs.
    pub mu_s: f64,
    /// μr (0 when the rolling model is off).
    pub mu_r: f64,
    /// π·k \[N/m²\] of the linear cohesion.
    pub coh_pi_k: f64,
    /// Tangential spring on.
    pub tangential: bool,
    /// Rolling torque uses R* instead of the particle radius.
    pub rolling_effective: bool,
    /// Rolling torque limited so it cannot reverse the relative rotation in one step.
    pub rolling_limited: bool,
    /// E* \[Pa\] (for time-step checks).
    pub e_star: f64,
}

impl PairConstants {
    /// 2√(5/6)|β|·√(2E*·m*): the normal damping coefficient is γn = gamma_coef·(R*δn)^¼.
    #[inline]
    pub fn gamma_coef(&self, m_eff_kg: f64) -> f64 {
        self.damp * (self.c_sn * m_eff_kg).sqrt()
    }
}

/// Result of the normal/tangential core of a contact.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CoreOut {
    /// Total force on i \[N\].
    pub force: V3,
    /// Tangential force on i \[N\] (torque arm part).
    pub ft: V3,
    /// Elastic normal force magnitude 4/3E*√R*δ^(3/2) \[N\] (rolling friction uses it).
    pub fn_el: f64,
}

/// Normal + damping + tangential + cohesion for one touching contact.
///
/// `vrel` = vi − vj (translational), `wsum` = Ri ωi + Rj ωj (walls: Ri ωi), so the contact
/// point slip velocity is vt = vrel − (vrel·n)n − wsum × n. `gamma_coef` =
/// [`PairConstants::gamma_coef`] of the pair's m*. `coh_a2` is a² of the overlap
/// circle (m²). `hist` is the tangential spring δt, updated in place.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn contact_core(
    c: &PairConstants,
    n: V3,
    delta: f64,
    r_eff: f64,
    gamma_coef: f64,
    vrel: V3,
    wsum: V3,
    coh_a2: f64,
    hist: &mut V3,
    dt: f64,
) -> CoreOut {
    let sq = (r_eff * delta).sqrt();
    let fn_el = c.c_fn * sq * delta;
    let vn = vrel.dot(&n);
    // γn = 2√(5/6)|β|√(Sn m*) = gamma_coef·(R*δ)^¼ with gamma_coef = 2√(5/6)|β|√(2E* m*)
    // precomputed per pair; vn < 0 on approach, so −γn vn pushes the pair apart.
    let gamma_n = gamma_coef * sq.sqrt();
    let fn_contact = fn_el - gamma_n * vn;
    let fn_total = fn_contact - c.coh_pi_k * coh_a2;
    let mut force = n * fn_total;
    let mut ft = V3::zeros();
    if c.tangential {
        let vt = vrel - n * vn - wsum.cross(&n);
        // project the old spring into the current tangent plane, then stretch it
        let h = *hist - n * hist.dot(&n) + vt * dt;
        let st = c.c_st * sq;
        let mut f = -h * st;
        let fmax = c.mu_s * fn_contact.abs();
        let f2 = f.norm_squared();
        if f2 > fmax * fmax {
            // sliding: spring truncated at the Coulomb limit, no tangential damping
            if f2 > 0.0 {
                f *= fmax / f2.sqrt();
                *hist = -f / st;
            } else {
                *hist = h;
            }
        } else {
            *hist = h;
            f -= vt * (gamma_n * c.tn_ratio);
            let g2 = f.norm_squared();
            if g2 > fmax * fmax && g2 > 0.0 {
                f *= fmax / g2.sqrt();
            }
        }
        ft = f;
        force += f;
    }
    CoreOut { force, ft, fn_el }
}

/// Rolling-friction torque magnitude factor: returns the vector u such that the torque on i
/// is −ρi·u and on j is +ρj·u, where ρ is the rolling radius of each side. `wrel` = ωi − ωj.
/// `inv_lever` = ρi/Ii + ρj/Ij (1/(kg m)), used for the no-reversal limit.
/// `liggghts`: LIGGGHTS `rolling_friction cdt` normalises ω_rel before removing its twisting
/// part, so |u| = μr Fn |ω⊥|/|ω_rel| instead of μr Fn (EDEM).
#[inline(always)]
pub(crate) fn rolling_torque(
    mu_r: f64,
    fn_el: f64,
    n: V3,
    wrel: V3,
    inv_lever: f64,
    dt: f64,
    liggghts: bool,
) -> V3 {
    let w = wrel - n * wrel.dot(&n);
    let w2 = w.norm_squared();
    if w2 <= 0.0 || mu_r <= 0.0 {
        return V3::zeros();
    }
    let wm = w2.sqrt();
    let c = if liggghts {
        mu_r * fn_el * wm / wrel.norm()
    } else {
        mu_r * fn_el
    };
    // limit: c·Δt·inv_lever ≤ |ω| (cannot reverse the relative rotation within a step);
    // inv_lever = 0 switches the limit off
    if c * dt * inv_lever > wm {
        w * (1.0 / (dt * inv_lever))
    } else {
        w * (c / wm)
    }
}

/// Hertz normal elastic energy 8/15·E*√R*·δ^(5/2) = 0.4·Fn_el·δ \[J\].
pub(crate) fn hertz_energy(c: &PairConstants, r_eff: f64, delta: f64) -> f64 {
    0.4 * c.c_fn * (r_eff * delta).sqrt() * delta * delta
}

/// Hertz contact duration of a head-on elastic impact at approach speed v:
/// t = 2.868 (m*² / (R* E*² v))^(1/5) \[s\] (Johnson 1985). Used in tests and the time-step
/// check.
pub fn hertz_contact_time_s(m_eff_kg: f64, r_eff_m: f64, e_star_pa: f64, speed_m_s: f64) -> f64 {
    2.868 * (m_eff_kg * m_eff_kg / (r_eff_m * e_star_pa * e_star_pa * speed_m_s)).powf(0.2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{Interaction, Material};

    #[test]
    fn mixing_identical_materials() {
        let m = Material::coal_optimised();
        let c = PairConstants::mix(&m, &m, &Interaction::new(0.25, 0.5, 0.3));
        let e = m.youngs_modulus_pa();
        let nu = m.poisson_ratio;
        assert!((c.e_star - e / (2.0 * (1.0 - nu * nu))).abs() < 1e-6 * e);
        let g_star = m.shear_modulus_pa / (2.0 * (2.0 - nu));
        assert!((c.c_st - 8.0 * g_star).abs() < 1e-9 * g_star);
        // beta for e = 0.25
        let l = 0.25f64.ln();
        let beta = l / (l * l + std::f64::consts::PI.powi(2)).sqrt();
        assert!((c.damp - 2.0 * (5.0f64 / 6.0).sqrt() * beta.abs()).abs() < 1e-12);
    }

    #[test]
    fn coulomb_limit_truncates_spring() {
        let m = Material::coal_optimised();
        let c = PairConstants::mix(&m, &m, &Interaction::new(1.0, 0.5, 0.0));
        let n = V3::z();
        let mut h = V3::new(0.01, 0.0, 0.0); // large stretch
        let out = contact_core(
            &c,
            n,
            1e-3,
            0.02,
            0.1,
            V3::zeros(),
            V3::zeros(),
            0.0,
            &mut h,
            1e-4,
        );
        let ft = out.ft.norm();
        assert!((ft - 0.5 * out.fn_el).abs() < 1e-12 * out.fn_el.max(1.0));
        assert!(out.ft.x < 0.0);
    }
}
