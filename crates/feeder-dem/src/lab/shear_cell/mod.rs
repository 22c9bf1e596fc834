//! Jenike shear cell of the DEM particles (seed 7.1.2, reference-data §2): coal on coal → the
//! effective angle of internal friction δ (lab 57°), coal on a steel liner plate → the wall
//! friction angle φw (lab 46°).
//!
//! # The cell: an annular (ring) shear cell scaled to the particles
//!
//! The laboratory's Jenike cell is 95 mm across and holds mm-sized coal; the feeder's fine
//! spheres are 0.1 m across, so the cell is scaled to them: an annulus of inner radius Ri
//! 0.5 m and outer radius Ro 1.5 m (10 particle diameters across, [`ShearCellOptions`]).
//! A translating split box of that size could only shear by ≈ 10 % of its length before
//! material spills over its ends, too little for a 0.1 m sphere bed to reach steady state;
//! the annulus (Walker's / Schulze's ring shear cell, ASTM D6773, whose steady-state flow
//! points define δ in the same way as Jenike's pre-shear) has no ends, a constant shear
//! area and unlimited shear displacement.
//!
//! ```text
//!          servo lid (stationary in rotation, moves in z), radial vanes hanging down
//!   ║ ▔▔▔▔▔▔▔▔▔▔▔▔▔▔▔▔▔▔▔▔▔▔▔ ║      hv = vane height, nv vanes over the circumference
//!   ║  |    |    |    |    |   ║     ← shear zone forms just below the lid vanes
//!   ║  o o o o o o o o o o o   ║      (τ is the same on every horizontal plane, σ grows
//!   ║  o o o o o o o o o o o   ║       downwards with the weight: τ/σ is largest on top)
//!   ║  |    |    |    |    |   ║
//!   ║ ▁▁▁▁▁▁▁▁▁▁▁▁▁▁▁▁▁▁▁▁▁▁▁ ║      rotating base with radial vanes, Ω = v/r̄
//!   Ri                        Ro     inner and outer walls: frictionless, stationary
//! ```
//!
//! - **Shearing plates**: the base (rotating at Ω = v_s/r̄, r̄ = (Ri + Ro)/2) and the lid
//!   (held against rotation) carry radial vanes (Schulze's lid "bars") so the material is
//!   gripped by normal forces, not by a friction coefficient; vanes and plates have the
//!   coal–coal contact law.
//! - **Side walls frictionless** (μs = μr = 0): they carry no shear and no vertical load, so
//!   the torque balance of the material above any horizontal plane gives the shear stress on
//!   it exactly, and its vertical balance the normal stress (the laboratory's ring has wall
//!   friction, which Schulze's tester corrects for; here there is none to correct).
//! - **Normal stress** by a servo lid: its vertical speed is −g·(e + ∫e dt / Ti), e =
//!   (F★ − F)/F★ (g = servo gain, F★ = σ★·A, Ti = 0.25 s); until it first reaches F★/2
//!   it approaches at 0.5 m/s.
//! - **Gravity** settles the fill and is switched off when the shearing starts
//!   (`shear_gravity = false`): the stress is then the lid's on every plane, as in the
//!   laboratory's cell (its sample weighs < 0.4 kPa; a 0.5 m bed of the 0.1 m spheres would
//!   add ≈ 3 kPa from top to bottom, 60 % of the lowest level).
//!
//! # What is measured (every `SAMPLE_STEPS` steps, averaged over the steady window)
//!
//! On the plane z through the centre of the shear zone (where the mean azimuthal velocity
//! of the particles, normalised by the base's Ω·r, crosses 1/2):
//!
//! - `τ = T_lid / J`, `J = ∫ r dA = 2π (Ro³ − Ri³)/3` (uniform τ over the annulus), T_lid the
//!   torque of the particles on the lid about the axis;
//! - `σ = (F_lid + W_above(z)) / A`, `A = π (Ro² − Ri²)`, W_above the weight of the material
//!   above z (the spheres' volumes cut exactly at the plane);
//! - checks: the base carries the lid force plus the whole bed weight (`F_base = F_lid + W`)
//!   and the opposite torque (`T_base = −T_lid`) — both exact in equilibrium with
//!   frictionless side walls.
//!
//! Stress levels are run one after the other on the same bed, lowest first (a multi-stage
//! test: the steady state is independent of the history once reached, and one fill serves
//! every level); each level's steady window is its last `steady_fraction` of the shear time.
//!
//! # δ: Jenike's effective yield locus
//!
//! Jenike defines δ as the angle of the effective yield locus (EYL): the line through the
//! origin tangent to the Mohr circle of steady-state flow, `sin δ = (σ1 − σ2)/(σ1 + σ2)`.
//! The steady-state Mohr circle runs through the steady-state point (σ, τ) of the shear plane
//! and is tangent to the yield locus there. The yield locus is taken as the straight line
//! fitted through the steady-state points of all levels, `τ = c + σ tan φ` (cohesionless
//! spheres: c ≈ 0; with one level it is the line through the origin). For each level the
//! circle tangent to that line at (σ, τ) has centre `s = σ + τ tan φ` and radius
//! `R = τ / cos φ`, so `sin δ = R / s` (σ1, σ2 = s ± R); δ is the mean over the levels,
//! ± the larger of their spread (standard deviation) and the mean steady-window standard
//! error. For c = 0 this is exactly `δ = φ = atan(τ/σ)` — the relation used for a
//! cohesionless material, checked by the Mohr construction ([`mohr_delta`], unit-tested).
//!
//! This follows Jenike's convention that the shear plane of the cell is the plane of
//! maximum stress obliquity. In steady simple shear of a coaxial, non-dilating material
//! the horizontal plane is instead a plane of zero extension, where `τ/σ = sin φ` (Davis
//! 1968): the same measured τ/σ then means φ = asin(τ/σ). That reading is given as an
//! informative figure (it is how a DEM bed with a given τ/σ compares with a continuum φ).
//!
//! # φw: the wall test
//!
//! The same annulus with the vaned base replaced by a flat steel plate (coal–steel contact
//! law) that rotates under the bed, the bed held by the vaned lid (the laboratory moves the
//! ring with its material over the liner; only the relative motion matters). On the plate:
//! `tan φw = τ_w/σ_w = −T_plate / (r_eff · F_plate)`, `r_eff = J/A` (uniform σ over the
//! annulus). If the material is weaker than the wall it shears internally instead (the
//! velocity profile shows it: the detail gives the speed of the layer on the plate, u₀, as a
//! fraction of the plate's; 1 − u₀ is the share of the motion that slides at the wall).
//!
//! A bed on the plate mobilises less than the particle–plate μ: the exact bound is
//! τw/σw ≤ μ (every contact |Ft| ≤ μ·Fn), and one caged sphere on the rotating plate gives
//! μ to 4 digits, but a bed of spheres that cannot roll (μr 1) or of 3-sphere clumps gives
//! ≈ 0.55–0.65 μ at μ 0.3 (the bottom particles stick and slip). The DEM's bulk wall
//! friction is therefore a property of the bed, which is why this test is worth a target.
//!
//! # Measured
//!
//! 2026-12-14, this 2-core machine under load 4–7 (other builds and runs), with
//! `cargo test --release -p feeder --test feeder_dem_shear_cell measure -- --ignored
//! --nocapture`. Default options, G 1e8 Pa, 3207 spheres (coal–coal) / 2383 (wall), Δt 8.6e-5 s,
//! 10.8 s simulated per test:
//!
//! | friction                                   | δ (lab 57°)  | φw (lab 46°) | wall time |
//! |--------------------------------------------|--------------|--------------|-----------|
//! | calibrated μs 1.43/1.17/1.56, μr 0.39      | 27.5 ± 2.0°  | 23.6 ± 0.9°  | 227 s     |
//! | base μs 0.55/0.45/0.60, μr 0.15            | 25.9 ± 0.5°  | 18.1 ± 0.7°  | 133 s     |
//!
//! Scaling every friction coefficient by 2.6 raises δ by only 1.6°: above μs ≈ 0.5 the
//! spheres roll instead of sliding, and the bulk friction is set by μr and the shape.

use crate::lab::{LabFigure, LabMaterial};
use crate::model::{Lcg, materials, sphere_mass_shares};
use crate::{FeederDemError, Friction};
use dem::{
    Interaction, Material, MaterialId, MaterialTable, MeshMotion, TriMesh, Vec3, WallId, World,
    WorldConfig,
};
use indicatif::ProgressBar;
use serde::Serialize;
use std::time::Instant;

mod cell;
mod locus;
mod report;
#[cfg(test)]
mod tests;

pub use cell::*;
pub use locus::*;
pub use report::*;

/// g \[m/s²\].
pub(super) const G: f64 = 9.81;

/// Spacing of the fill lattice over the particles' bounding radius.
pub(super) const LATTICE_SPACING: f64 = 2.06;
/// Steps between two servo updates and force samples.
pub const SAMPLE_STEPS: u64 = 10;
/// Simulated time between two velocity/density profile samples \[s\].
pub(super) const PROFILE_INTERVAL_S: f64 = 0.05;
/// Lid speed until it first reaches half its target force \[m/s\].
pub(super) const APPROACH_SPEED_M_S: f64 = 0.5;
/// Integral time of the lid servo \[s\] (several times its proportional time constant,
/// 10–40 ms at the default gain).
pub(super) const SERVO_TI_S: f64 = 0.25;
/// Number of blocks for the standard error of a steady-window mean.
pub(super) const BLOCKS: usize = 10;
/// Source of the laboratory's values.
pub const LAB_SOURCE: &str = "seed 8.2 / lab report [15], Jenike shear test 7.1.2";
/// Laboratory effective angle of internal friction δ \[deg\] (seed 8.2, reference-data §2).
pub const LAB_DELTA_DEG: f64 = 57.0;
/// Laboratory wall friction angle on the hopper liner φw \[deg\] (seed 8.2, reference-data §2).
pub const LAB_WALL_DEG: f64 = 46.0;

/// Settings of the shear-cell tests (SI units).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShearCellOptions {
    /// Normal stresses of the levels, run in this order on one bed \[Pa\] (default 5, 15,
    /// 30 kPa: the feeder's outlet pvod ≈ 14 kPa, its lid level ≈ 27 kPa).
    pub normal_stresses_pa: Vec<f64>,
    /// Inner radius of the annulus Ri \[m\] (default 0.5).
    pub inner_radius_m: f64,
    /// Outer radius Ro \[m\] (default 1.5: Ro − Ri = 10 diameters of the 0.05 m spheres).
    pub outer_radius_m: f64,
    /// Coal–coal test: nominal settled height of the bed, base plate to lid plate \[m\]
    /// (default 0.5: vanes 0.1 at both ends, 3 diameters of free material between).
    pub bed_height_m: f64,
    /// Wall test: nominal settled height, plate to lid plate \[m\] (default 0.35).
    pub wall_bed_height_m: f64,
    /// Height of the radial vanes on the base and the lid \[m\] (default 0.1).
    pub vane_height_m: f64,
    /// Number of vanes on each of base and lid (default 24: 0.26 m apart at r̄).
    pub vane_count: usize,
    /// Shear speed of the base at the mean radius r̄ \[m/s\] (default 0.1: inertial number
    /// I = γ̇·d/√(σ/ρp) ≈ 0.01 at 5 kPa, quasi-static).
    pub shear_speed_m_s: f64,
    /// Fill settling and consolidation at the first level, base at rest \[s\] (default 0.8).
    pub consolidation_time_s: f64,
    /// Dense preparation before the consolidation \[s\] (default 0: none): the fill settles
    /// under gravity and the lid's first-level stress with every coal contact frictionless
    /// (μs = μr = 0), the usual DEM way to a dense packing (a loose lattice of clumps at full
    /// friction locks into a skeleton of 20–35 % solids); the friction is then switched on
    /// for the consolidation and the shear. The fill starts taller by the ratio of the sphere
    /// lattice's solid fraction to the shape's, so the settled bed keeps its nominal height.
    pub dense_prep_time_s: f64,
    /// Shear time of the first level (from the consolidated fill: a dense packing peaks
    /// and softens over ≈ 2 s, 0.2 m of shear) \[s\] (default 5).
    pub first_stage_time_s: f64,
    /// Shear time of each later level \[s\] (default 2.5).
    pub stage_time_s: f64,
    /// Steady window: the last this fraction of each level's shear time (default 0.5).
    pub steady_fraction: f64,
    /// Servo gain: lid speed per unit relative force error \[m/s\] (default 0.1).
    pub servo_gain_m_s: f64,
    /// Keep gravity during the shear (default false: gravity settles the fill and is
    /// switched off when the shearing starts, so σ is the lid's on every plane, as in the
    /// laboratory's cell, where the sample's own weight is < 0.4 kPa; with 0.1 m spheres a
    /// 0.5 m bed would add ≈ 3 kPa from top to bottom).
    pub shear_gravity: bool,
    /// Segments of the polygonal walls, plates and lid (default 96).
    pub segments: usize,
    /// Run the coal–coal test (δ).
    pub internal: bool,
    /// Run the wall test (φw).
    pub wall: bool,
    /// Show a progress bar (simulated time, ETA) on stderr.
    pub progress: bool,
}

impl Default for ShearCellOptions {
    fn default() -> Self {
        Self {
            normal_stresses_pa: vec![5e3, 15e3, 30e3],
            inner_radius_m: 0.5,
            outer_radius_m: 1.5,
            bed_height_m: 0.5,
            wall_bed_height_m: 0.35,
            vane_height_m: 0.1,
            vane_count: 24,
            shear_speed_m_s: 0.1,
            consolidation_time_s: 0.8,
            dense_prep_time_s: 0.0,
            first_stage_time_s: 5.0,
            stage_time_s: 2.5,
            steady_fraction: 0.5,
            servo_gain_m_s: 0.1,
            shear_gravity: false,
            segments: 96,
            internal: true,
            wall: true,
            progress: true,
        }
    }
}

pub(super) fn invalid(field: &str, v: f64, why: &str) -> FeederDemError {
    FeederDemError::Invalid(format!("shear cell: {field} = {v} {why}"))
}

impl ShearCellOptions {
    /// The defaults with the bed heights raised, where the particles are larger than the
    /// fine spheres they were set for (R 0.05 m), to the same margins: 3 particle diameters
    /// between the vanes of the shear cell, 2.5 under the lid vanes of the wall test (a clump
    /// spans its [`crate::FineShape::bounding_factor`] in sphere diameters). For the fine spheres and smaller this is
    /// [`Self::default`].
    pub fn sized_for(m: &LabMaterial) -> Self {
        let o = Self::default();
        let d = 2.0 * m.bounding_radius_m();
        Self {
            bed_height_m: o.bed_height_m.max(2.0 * o.vane_height_m + 3.0 * d),
            wall_bed_height_m: o.wall_bed_height_m.max(o.vane_height_m + 2.5 * d),
            ..o
        }
    }

    /// Checks the options against the particles (the error names the field).
    pub fn validate(&self, m: &LabMaterial) -> Result<(), FeederDemError> {
        m.check()?;
        let d = 2.0 * m.bounding_radius_m();
        for (f, v) in [
            ("inner_radius_m", self.inner_radius_m),
            ("outer_radius_m", self.outer_radius_m),
            ("bed_height_m", self.bed_height_m),
            ("wall_bed_height_m", self.wall_bed_height_m),
            ("vane_height_m", self.vane_height_m),
            ("shear_speed_m_s", self.shear_speed_m_s),
            ("consolidation_time_s", self.consolidation_time_s),
            ("first_stage_time_s", self.first_stage_time_s),
            ("stage_time_s", self.stage_time_s),
            ("steady_fraction", self.steady_fraction),
            ("servo_gain_m_s", self.servo_gain_m_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(f, v, "must be a finite number > 0"));
            }
        }
        if !(self.dense_prep_time_s.is_finite() && self.dense_prep_time_s >= 0.0) {
            return Err(invalid(
                "dense_prep_time_s",
                self.dense_prep_time_s,
                "must be a finite number ≥ 0",
            ));
        }
        // stricter than LabMaterial::check's [0, 0.9)
        if m.radius_spread >= 0.5 {
            return Err(invalid(
                "material.radius_spread",
                m.radius_spread,
                "must lie in [0, 0.5)",
            ));
        }
        if self.normal_stresses_pa.is_empty() {
            return Err(FeederDemError::Invalid(
                "shear cell: normal_stresses_pa is empty (give at least one level)".into(),
            ));
        }
        for (k, &s) in self.normal_stresses_pa.iter().enumerate() {
            if !(s.is_finite() && s > 0.0) {
                return Err(invalid(
                    &format!("normal_stresses_pa[{k}]"),
                    s,
                    "must be a finite stress > 0 Pa",
                ));
            }
        }
        if self.outer_radius_m < self.inner_radius_m + 4.0 * d {
            return Err(invalid(
                "outer_radius_m",
                self.outer_radius_m,
                &format!(
                    "must exceed inner_radius_m {} by at least 4 particle diameters ({:.3} m)",
                    self.inner_radius_m,
                    4.0 * d
                ),
            ));
        }
        if self.vane_height_m < 0.5 * m.radius_m {
            return Err(invalid(
                "vane_height_m",
                self.vane_height_m,
                "must be at least half a particle radius (the vanes grip the bed)",
            ));
        }
        if self.bed_height_m < 2.0 * self.vane_height_m + 2.0 * d {
            return Err(invalid(
                "bed_height_m",
                self.bed_height_m,
                "must hold both vanes and 2 particle diameters between them",
            ));
        }
        if self.wall_bed_height_m < self.vane_height_m + 2.0 * d {
            return Err(invalid(
                "wall_bed_height_m",
                self.wall_bed_height_m,
                "must hold the lid vanes and 2 particle diameters below them",
            ));
        }
        if self.steady_fraction > 1.0 {
            return Err(invalid(
                "steady_fraction",
                self.steady_fraction,
                "must be ≤ 1",
            ));
        }
        if self.vane_count < 3 {
            return Err(invalid("vane_count", self.vane_count as f64, "must be ≥ 3"));
        }
        if self.segments < 12 {
            return Err(invalid("segments", self.segments as f64, "must be ≥ 12"));
        }
        if !(self.internal || self.wall) {
            return Err(FeederDemError::Invalid(
                "shear cell: internal and wall are both false (nothing to run)".into(),
            ));
        }
        Ok(())
    }

    /// Annulus area A = π (Ro² − Ri²) \[m²\].
    pub fn area_m2(&self) -> f64 {
        std::f64::consts::PI * (self.outer_radius_m.powi(2) - self.inner_radius_m.powi(2))
    }

    /// J = ∫ r dA = 2π (Ro³ − Ri³)/3 \[m³\] (τ = T/J for a uniform τ).
    pub fn polar_moment_m3(&self) -> f64 {
        2.0 * std::f64::consts::PI * (self.outer_radius_m.powi(3) - self.inner_radius_m.powi(3))
            / 3.0
    }

    /// Mean radius r̄ = (Ri + Ro)/2 \[m\].
    pub fn mean_radius_m(&self) -> f64 {
        0.5 * (self.inner_radius_m + self.outer_radius_m)
    }

    /// Base angular velocity Ω = v_s / r̄ \[rad/s\].
    pub fn omega_rad_s(&self) -> f64 {
        self.shear_speed_m_s / self.mean_radius_m()
    }

    /// Simulated time of one test \[s\].
    pub fn test_time_s(&self) -> f64 {
        self.dense_prep_time_s
            + self.consolidation_time_s
            + self.first_stage_time_s
            + self.stage_time_s * (self.normal_stresses_pa.len().saturating_sub(1)) as f64
    }
}
