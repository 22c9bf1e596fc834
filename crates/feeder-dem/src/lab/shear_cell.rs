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

use std::time::Instant;

use dem::{
    Interaction, Material, MaterialId, MaterialTable, MeshMotion, TriMesh, Vec3, WallId, World,
    WorldConfig,
};
use indicatif::ProgressBar;
use serde::Serialize;

use super::{LabFigure, LabMaterial};
use crate::model::{Lcg, materials, sphere_mass_shares};
use crate::{FeederDemError, Friction};

/// g \[m/s²\].
const G: f64 = 9.81;

/// Spacing of the fill lattice over the particles' bounding radius.
const LATTICE_SPACING: f64 = 2.06;
/// Steps between two servo updates and force samples.
pub const SAMPLE_STEPS: u64 = 10;
/// Simulated time between two velocity/density profile samples \[s\].
const PROFILE_INTERVAL_S: f64 = 0.05;
/// Lid speed until it first reaches half its target force \[m/s\].
const APPROACH_SPEED_M_S: f64 = 0.5;
/// Integral time of the lid servo \[s\] (several times its proportional time constant,
/// 10–40 ms at the default gain).
const SERVO_TI_S: f64 = 0.25;
/// Number of blocks for the standard error of a steady-window mean.
const BLOCKS: usize = 10;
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

fn invalid(field: &str, v: f64, why: &str) -> FeederDemError {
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
fn block_stats(x: &[f64]) -> (f64, f64, f64) {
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

/// One force sample.
#[derive(Debug, Clone, Copy, Default)]
struct ForceSample {
    lid_fz: f64,
    lid_tz: f64,
    base_fz: f64,
    base_tz: f64,
    lid_z: f64,
}

/// The cell world.
struct Cell {
    world: World,
    kind: CellKind,
    opts: ShearCellOptions,
    lid: WallId,
    base: WallId,
    lid_z: f64,
    rho_p: f64,
    mass: Vec<f64>,
    /// The lid has reached half its target once (before: approach speed).
    approached: bool,
    /// Time integral of the relative force error since then \[s\].
    integral_s: f64,
    /// Current gravity \[m/s²\] (downwards).
    g: f64,
    /// The frictionless contact laws of a dense preparation.
    prep_table: Option<MaterialTable>,
}

fn annulus(r0: f64, r1: f64, z: f64, n: usize) -> Result<TriMesh, dem::Error> {
    let mut t = vec![];
    for k in 0..n {
        let (a, b) = (
            std::f64::consts::TAU * k as f64 / n as f64,
            std::f64::consts::TAU * (k + 1) as f64 / n as f64,
        );
        let p = |r: f64, th: f64| Vec3::new(r * th.cos(), r * th.sin(), z);
        let (p0, p1, p2, p3) = (p(r0, a), p(r1, a), p(r1, b), p(r0, b));
        t.push([p0, p1, p2]);
        t.push([p0, p2, p3]);
    }
    TriMesh::from_triangle_soup(&t)
}

fn cylinder(r: f64, z0: f64, z1: f64, n: usize) -> Result<TriMesh, dem::Error> {
    let mut t = vec![];
    for k in 0..n {
        let (a, b) = (
            std::f64::consts::TAU * k as f64 / n as f64,
            std::f64::consts::TAU * (k + 1) as f64 / n as f64,
        );
        let p = |th: f64, z: f64| Vec3::new(r * th.cos(), r * th.sin(), z);
        t.push([p(a, z0), p(b, z0), p(b, z1)]);
        t.push([p(a, z0), p(b, z1), p(a, z1)]);
    }
    TriMesh::from_triangle_soup(&t)
}

fn vanes(r0: f64, r1: f64, z0: f64, z1: f64, n: usize) -> Result<TriMesh, dem::Error> {
    let mut t = vec![];
    for k in 0..n {
        let a = std::f64::consts::TAU * (k as f64 + 0.5) / n as f64;
        let p = |r: f64, z: f64| Vec3::new(r * a.cos(), r * a.sin(), z);
        t.push([p(r0, z0), p(r1, z0), p(r1, z1)]);
        t.push([p(r0, z0), p(r1, z1), p(r0, z1)]);
    }
    TriMesh::from_triangle_soup(&t)
}

/// Distance from p to the nearest vane plane (radial half-planes at the vane angles) \[m\].
fn vane_distance(p: Vec3, n: usize) -> f64 {
    let th = p.y.atan2(p.x);
    let rho = p.x.hypot(p.y);
    let step = std::f64::consts::TAU / n as f64;
    let k = ((th / step) - 0.5).round();
    let dth = th - (k + 0.5) * step;
    rho * dth.sin().abs()
}

/// The cell's contact laws at friction `fr`: the feeder's coal, steel and rubber, a
/// frictionless wall for the rings and the gripping vanes (the coal–coal law on a steel
/// body); ids in the order coal, steel, rubber, smooth, grip.
fn cell_materials(
    m: &LabMaterial,
    fr: &Friction,
) -> Result<(MaterialTable, [MaterialId; 5]), FeederDemError> {
    let (mut table, [coal, steel, rubber]) = materials(
        fr,
        m.coal_shear_modulus_pa,
        m.coal_density_kg_m3(),
        m.cohesion_energy_density_j_m3,
    )?;
    let st = table.material(steel)?.clone();
    let smooth = table.add_material(Material::new(
        "frictionless wall",
        st.poisson_ratio,
        st.shear_modulus_pa,
        st.density_kg_m3,
    ))?;
    // the gripping plates and vanes: the coal–coal contact law on a steel body
    let grip = table.add_material(Material::new(
        "shear-cell vanes",
        st.poisson_ratio,
        st.shear_modulus_pa,
        st.density_kg_m3,
    ))?;
    // wall–wall pairs never touch; every pair must be defined
    let ids: [MaterialId; 5] = [coal, steel, rubber, smooth, grip];
    for &a in &ids[1..] {
        for &b in &ids[1..] {
            table.set_interaction(a, b, Interaction::new(0.5, 0.5, 0.0))?;
        }
    }
    table.set_interaction(smooth, coal, Interaction::new(0.6, 0.0, 0.0))?;
    table.set_interaction(
        grip,
        coal,
        Interaction::new(0.6, fr.mu_s_coal_coal, fr.mu_r),
    )?;
    Ok((table, ids))
}

impl Cell {
    fn new(
        m: &LabMaterial,
        opts: &ShearCellOptions,
        kind: CellKind,
    ) -> Result<Self, FeederDemError> {
        let (table, [coal, steel, _, smooth, grip]) = cell_materials(m, &m.friction)?;
        let prep_table = if opts.dense_prep_time_s > 0.0 {
            let zero = Friction {
                mu_s_coal_coal: 0.0,
                mu_s_coal_steel: 0.0,
                mu_s_coal_rubber: 0.0,
                mu_r: 0.0,
            };
            Some(cell_materials(m, &zero)?.0)
        } else {
            None
        };
        let rho_p = table.material(coal)?.density_kg_m3;
        let dt = m.time_step_s(&table, coal)?;
        let (ri, ro, hv, nv, ns) = (
            opts.inner_radius_m,
            opts.outer_radius_m,
            opts.vane_height_m,
            opts.vane_count,
            opts.segments,
        );
        let bed = match kind {
            CellKind::Internal => opts.bed_height_m,
            CellKind::Wall => opts.wall_bed_height_m,
        };
        // a cubic lattice fill settles from ≈ 41 % to ≈ 60 % solids; with a dense preparation
        // a clump lattice (fewer solids: the clumps are spaced by their bounding diameter)
        // starts taller by the ratio of the sphere lattice's solid fraction to its own
        let loose = if prep_table.is_some() {
            let t = m.shape.template(1.0)?;
            let cell = (LATTICE_SPACING * m.shape.bounding_factor()).powi(3);
            (4.0 / 3.0 * std::f64::consts::PI / LATTICE_SPACING.powi(3)) / (t.volume_m3 / cell)
        } else {
            1.0
        };
        let h0 = loose * bed / 0.7 + 0.5 * m.radius_m;
        let ext = ro + 0.3;
        let mut cfg = WorldConfig::new(
            Vec3::new(-ext, -ext, -0.3),
            Vec3::new(ext, ext, h0 + hv + 0.5),
            dt,
        );
        cfg.skin_m = 0.25 * m.radius_m;
        let mut world = World::new(cfg, table)?;
        world.set_num_threads(m.threads)?;
        let lip = 0.02;
        world.add_mesh(cylinder(ri, -0.05, h0 + 0.3, ns)?, smooth)?;
        world.add_mesh(cylinder(ro, -0.05, h0 + 0.3, ns)?, smooth)?;
        let base = match kind {
            CellKind::Internal => {
                let mut b = annulus(ri - lip, ro + lip, 0.0, ns)?;
                b.append(&vanes(ri, ro, 0.0, hv, nv)?);
                world.add_mesh(b, grip)?
            }
            CellKind::Wall => world.add_mesh(annulus(ri - lip, ro + lip, 0.0, ns)?, steel)?,
        };
        let mut l = annulus(ri - lip, ro + lip, h0, ns)?;
        l.append(&vanes(ri, ro, h0 - hv, h0, nv)?);
        let lid = world.add_mesh(l, grip)?;
        for w in [lid, base] {
            world.set_torque_reference(w, Vec3::zeros())?;
        }
        let mut c = Self {
            world,
            kind,
            opts: opts.clone(),
            lid,
            base,
            lid_z: h0,
            rho_p,
            mass: vec![],
            approached: false,
            integral_s: 0.0,
            g: G,
            prep_table,
        };
        c.fill(m, coal, h0)?;
        c.mass = sphere_mass_shares(&c.world);
        Ok(c)
    }

    /// Cubic lattice (spacing [`LATTICE_SPACING`] × bounding radius, odd layers offset by half a spacing,
    /// jitter 1 % of R) in the annulus between the base (its vanes) and the lid (its vanes),
    /// radii uniform in [(1 − spread) R, R] as the feeder's fill.
    fn fill(&mut self, m: &LabMaterial, coal: MaterialId, h0: f64) -> Result<(), FeederDemError> {
        let o = &self.opts;
        let mut rng = Lcg(m.seed ^ 0x5eed_ce11_0000_0001 ^ (self.kind as u64).wrapping_mul(0x9e37));
        let template = if m.shape.is_clump() {
            Some(self.world.add_clump_template(m.shape.template(1.0)?))
        } else {
            None
        };
        let rb = m.bounding_radius_m();
        let d = LATTICE_SPACING * rb;
        let clear = rb + 0.005;
        let n = ((o.outer_radius_m + d) / d).ceil() as i64;
        let nz = ((h0 - 2.0 * clear) / d).floor().max(0.0) as i64 + 1;
        let hv = o.vane_height_m;
        for k in 0..nz {
            let z = clear + k as f64 * d;
            if z > h0 - clear {
                break;
            }
            let off = if k % 2 == 1 { 0.5 * d } else { 0.0 };
            for i in -n..=n {
                for j in -n..=n {
                    let p = Vec3::new(
                        i as f64 * d + off + 0.01 * m.radius_m * (2.0 * rng.unit() - 1.0),
                        j as f64 * d + off + 0.01 * m.radius_m * (2.0 * rng.unit() - 1.0),
                        z,
                    );
                    let rho = p.x.hypot(p.y);
                    if rho < o.inner_radius_m + clear || rho > o.outer_radius_m - clear {
                        continue;
                    }
                    let near_base_vane = self.kind == CellKind::Internal && z < hv + clear;
                    let near_lid_vane = z > h0 - hv - clear;
                    if (near_base_vane || near_lid_vane) && vane_distance(p, o.vane_count) < clear {
                        continue;
                    }
                    let r = m.radius_m * (1.0 - m.radius_spread * rng.unit());
                    match template {
                        Some(t) => {
                            let q = rng.rotation();
                            self.world
                                .add_clump(t, r, p, q, Vec3::zeros(), Vec3::zeros(), coal)?;
                        }
                        None => {
                            self.world
                                .add_sphere(p, Vec3::zeros(), Vec3::zeros(), r, coal)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn sample(&self) -> Result<ForceSample, FeederDemError> {
        let lf = self.world.wall_force(self.lid)?;
        let lt = self.world.wall_torque(self.lid)?;
        let bf = self.world.wall_force(self.base)?;
        let bt = self.world.wall_torque(self.base)?;
        Ok(ForceSample {
            lid_fz: lf.z,
            lid_tz: lt.z,
            base_fz: -bf.z,
            base_tz: bt.z,
            lid_z: self.lid_z,
        })
    }

    /// Sets the lid's vertical speed from the servo law and the base's rotation.
    fn servo(&mut self, target_n: f64, omega: f64) -> Result<(), FeederDemError> {
        let f = self.world.wall_force(self.lid)?.z;
        let e = ((target_n - f) / target_n).clamp(-1.0, 1.0);
        if f >= 0.5 * target_n {
            self.approached = true;
        }
        let h = self.world.time_step_s() * SAMPLE_STEPS as f64;
        let vz = if !self.approached {
            -APPROACH_SPEED_M_S
        } else {
            // proportional-integral: the integral removes the offset a steadily compacting
            // or dilating bed would leave with a proportional servo alone
            self.integral_s = (self.integral_s + e * h).clamp(-SERVO_TI_S, SERVO_TI_S);
            -self.opts.servo_gain_m_s * (e + self.integral_s / SERVO_TI_S)
        };
        self.world.set_wall_motion(
            self.lid,
            MeshMotion {
                velocity_m_s: Vec3::new(0.0, 0.0, vz),
                ..Default::default()
            },
        )?;
        self.world.set_wall_motion(
            self.base,
            MeshMotion {
                angular_velocity_rad_s: Vec3::new(0.0, 0.0, omega),
                ..Default::default()
            },
        )?;
        self.lid_z += vz * h;
        Ok(())
    }

    /// Bin edges of the profiles: bins of R/2 from the base to the lid plate.
    fn bins(&self, r: f64) -> (f64, usize) {
        let w = 0.5 * r;
        (w, ((self.lid_z / w).ceil() as usize).max(1))
    }

    /// Adds the current mass per z bin \[kg\] and the azimuthal velocity (sum of u, count).
    fn profile_add(
        &self,
        w: f64,
        mass: &mut [f64],
        u: &mut [(f64, f64)],
        roll: &mut (f64, f64),
        omega: f64,
    ) {
        let x = self.world.positions();
        let v = self.world.velocities();
        let om = self.world.angular_velocities();
        let r = self.world.radii();
        let nb = mass.len();
        for i in 0..x.len() {
            let vol = 4.0 / 3.0 * std::f64::consts::PI * r[i].powi(3);
            let lo = (((x[i].z - r[i]) / w).floor().max(0.0) as usize).min(nb - 1);
            let hi = (((x[i].z + r[i]) / w).floor().max(0.0) as usize).min(nb - 1);
            for (k, mk) in mass.iter_mut().enumerate().take(hi + 1).skip(lo) {
                let f = sphere_slab_volume_m3(x[i].z, r[i], k as f64 * w, (k + 1) as f64 * w) / vol;
                *mk += f * self.mass[i];
            }
            let rho = x[i].x.hypot(x[i].y);
            if rho > 0.0 && omega != 0.0 {
                let vt = (-x[i].y * v[i].x + x[i].x * v[i].y) / rho;
                let b = ((x[i].z / w).floor().max(0.0) as usize).min(nb - 1);
                u[b].0 += vt / (omega * rho);
                u[b].1 += 1.0;
                if x[i].z < 1.5 * r[i] {
                    let vs = om[i].cross(&Vec3::new(0.0, 0.0, -r[i]));
                    roll.0 += (-x[i].y * vs.x + x[i].x * vs.y) / rho / (omega * rho);
                    roll.1 += 1.0;
                }
            }
        }
    }

    fn run_steps(
        &mut self,
        n_samples: u64,
        target_pa: f64,
        omega: f64,
        bar: Option<&ProgressBar>,
        t0_bar: f64,
        mut each: impl FnMut(&Self, u64) -> Result<(), FeederDemError>,
    ) -> Result<Vec<ForceSample>, FeederDemError> {
        let target_n = target_pa * self.opts.area_m2();
        let mut out = Vec::with_capacity(n_samples as usize);
        for k in 0..n_samples {
            self.servo(target_n, omega)?;
            self.world.run(SAMPLE_STEPS);
            out.push(self.sample()?);
            each(self, k)?;
            if let Some(b) = bar {
                if k % 50 == 0 {
                    let t =
                        t0_bar + (k + 1) as f64 * SAMPLE_STEPS as f64 * self.world.time_step_s();
                    b.set_position((t * 1000.0) as u64);
                    b.set_message(format!(
                        "{:?} σ★ {:.0} kPa, {} spheres",
                        self.kind,
                        target_pa / 1e3,
                        self.world.sphere_count()
                    ));
                }
            }
        }
        Ok(out)
    }
}

/// Runs one test (all levels on one bed).
pub fn run_test(
    m: &LabMaterial,
    opts: &ShearCellOptions,
    kind: CellKind,
    bar: Option<&ProgressBar>,
    bar_offset_s: f64,
) -> Result<ShearTest, FeederDemError> {
    opts.validate(m)?;
    let wall0 = Instant::now();
    let mut c = Cell::new(m, opts, kind)?;
    let dt = c.world.time_step_s();
    let per = |t: f64| ((t / (dt * SAMPLE_STEPS as f64)).round() as u64).max(1);
    let omega = opts.omega_rad_s();
    let area = opts.area_m2();
    let j = opts.polar_moment_m3();
    let r_nom = m.radius_m;
    let d_mean = 2.0 * r_nom * (1.0 - 0.5 * m.radius_spread);
    let mut t_bar = bar_offset_s;
    // the dense preparation (frictionless; only if asked), then the consolidation at the
    // test's friction; base at rest, lid servoed to the first level
    for (prep, time) in [
        (true, opts.dense_prep_time_s),
        (false, opts.consolidation_time_s),
    ] {
        // the test's contact laws, put back after the preparation
        let test_table = if prep {
            let Some(t) = c.prep_table.clone() else {
                continue;
            };
            let test = c.world.materials().clone();
            c.world.set_materials(t)?;
            Some(test)
        } else {
            None
        };
        c.run_steps(
            per(time),
            opts.normal_stresses_pa[0],
            0.0,
            bar,
            t_bar,
            |_, _| Ok(()),
        )?;
        if let Some(t) = test_table {
            c.world.set_materials(t)?;
        }
        t_bar += time;
    }
    if !opts.shear_gravity {
        c.world.set_gravity(Vec3::zeros());
        c.g = 0.0;
    }
    let mut stages = vec![];
    for (k, &target) in opts.normal_stresses_pa.iter().enumerate() {
        let t_stage = if k == 0 {
            opts.first_stage_time_s
        } else {
            opts.stage_time_s
        };
        let n = per(t_stage);
        let n_win = ((n as f64 * opts.steady_fraction).round() as u64).clamp(1, n);
        let win0 = n - n_win;
        let every = ((PROFILE_INTERVAL_S / (dt * SAMPLE_STEPS as f64)).round() as u64).max(1);
        let (w, nb) = c.bins(r_nom);
        let nb = nb + 4;
        let mut mass = vec![0.0; nb];
        let mut u = vec![(0.0, 0.0); nb];
        let mut roll = (0.0, 0.0);
        let mut n_prof = 0usize;
        let samples = c.run_steps(n, target, omega, bar, t_bar, |cell, s| {
            if s >= win0 && (s - win0) % every == 0 {
                cell.profile_add(w, &mut mass, &mut u, &mut roll, omega);
                n_prof += 1;
            }
            Ok(())
        })?;
        t_bar += t_stage;
        let win = &samples[win0 as usize..];
        let np = n_prof.max(1) as f64;
        for x in mass.iter_mut() {
            *x /= np;
        }
        let weight_total: f64 = mass.iter().sum::<f64>() * c.g;
        let lid_fz: Vec<f64> = win.iter().map(|s| s.lid_fz).collect();
        let lid_z = win.iter().map(|s| s.lid_z).sum::<f64>() / win.len() as f64;
        let (lid_f, _, _) = block_stats(&lid_fz);
        let profile: Vec<(f64, f64)> = u
            .iter()
            .enumerate()
            .filter(|(_, (_, c))| *c > 0.0)
            .map(|(k, (s, c))| ((k as f64 + 0.5) * w, s / c))
            .collect();
        let bed_top = lid_z;
        let bed_bottom = 0.0;
        let bed_density = mass.iter().sum::<f64>() / (area * (bed_top - bed_bottom));
        let hv = opts.vane_height_m;
        // the shear zone (internal) and the measuring plane
        let (band_z, band_lo, band_hi) = match kind {
            CellKind::Internal => {
                let inner: Vec<(f64, f64)> = profile
                    .iter()
                    .copied()
                    .filter(|(z, _)| *z > hv && *z < lid_z - hv)
                    .collect();
                // from the top down: first crossing of u = 1/2
                let mut zb = None;
                for p in inner.windows(2).rev() {
                    let ((z0, u0), (z1, u1)) = (p[0], p[1]);
                    if (u0 - 0.5) * (u1 - 0.5) <= 0.0 && u0 != u1 {
                        zb = Some(z0 + (0.5 - u0) * (z1 - z0) / (u1 - u0));
                        break;
                    }
                }
                let zb = zb.unwrap_or_else(|| {
                    if inner.iter().all(|p| p.1 > 0.5) {
                        lid_z - hv
                    } else {
                        hv
                    }
                });
                let mut lo = zb;
                let mut hi = zb;
                for &(z, uu) in &profile {
                    if uu > 0.1 && uu < 0.9 && z > hv && z < lid_z - hv {
                        lo = lo.min(z - 0.5 * w);
                        hi = hi.max(z + 0.5 * w);
                    }
                }
                if hi - lo < 4.0 * w {
                    lo = zb - 2.0 * w;
                    hi = zb + 2.0 * w;
                }
                (zb, lo.max(0.0), hi.min(lid_z))
            }
            CellKind::Wall => (0.0, 0.0, 4.0 * w),
        };
        let mass_between = |a: f64, b: f64| -> f64 {
            mass.iter()
                .enumerate()
                .map(|(k, mk)| {
                    let (z0, z1) = (k as f64 * w, (k + 1) as f64 * w);
                    let o = (z1.min(b) - z0.max(a)).max(0.0);
                    mk * o / w
                })
                .sum()
        };
        let band_density = mass_between(band_lo, band_hi) / (area * (band_hi - band_lo));
        let weight_above = mass_between(band_z, f64::INFINITY) * c.g;
        let (sig, tau): (Vec<f64>, Vec<f64>) = match kind {
            CellKind::Internal => win
                .iter()
                .map(|s| ((s.lid_fz + weight_above) / area, s.lid_tz / j))
                .unzip(),
            CellKind::Wall => win
                .iter()
                .map(|s| (s.base_fz / area, -s.base_tz / j))
                .unzip(),
        };
        let history: Vec<(f64, f64)> = {
            let nb = 20.min(samples.len());
            let bl = samples.len() / nb;
            let ts = dt * SAMPLE_STEPS as f64;
            (0..nb)
                .map(|k| {
                    let part = &samples[k * bl..(k + 1) * bl];
                    let (ss, tt) = part.iter().fold((0.0, 0.0), |(a, b), s| match kind {
                        CellKind::Internal => {
                            (a + s.lid_fz + weight_above, b + s.lid_tz / j * area)
                        }
                        CellKind::Wall => (a + s.base_fz, b - s.base_tz / j * area),
                    });
                    (((k as f64 + 0.5) * bl as f64) * ts, tt / ss)
                })
                .collect()
        };
        let ratio_series: Vec<f64> = sig
            .iter()
            .zip(&tau)
            .map(|(s, t)| t / s.max(f64::MIN_POSITIVE))
            .collect();
        let (s_mean, _, _) = block_stats(&sig);
        let (t_mean, _, _) = block_stats(&tau);
        let (_, r_se, r_drift) = block_stats(&ratio_series);
        let ratio = t_mean / s_mean;
        let angle = ratio.atan().to_degrees();
        let angle_se = (r_se / (1.0 + ratio * ratio)).to_degrees();
        let base_f = win.iter().map(|s| s.base_fz).sum::<f64>() / win.len() as f64;
        let lid_t = win.iter().map(|s| s.lid_tz).sum::<f64>() / win.len() as f64;
        let base_t = win.iter().map(|s| s.base_tz).sum::<f64>() / win.len() as f64;
        let thickness = match kind {
            CellKind::Internal => band_hi - band_lo,
            CellKind::Wall => d_mean,
        };
        let gamma_dot = opts.shear_speed_m_s / thickness.max(d_mean);
        stages.push(ShearStage {
            target_pa: target,
            lid_pa: lid_f / area,
            sigma_pa: s_mean,
            tau_pa: t_mean,
            ratio,
            ratio_se: r_se,
            ratio_drift: r_drift,
            angle_deg: angle,
            angle_se_deg: angle_se,
            band_z_m: band_z,
            band_thickness_m: thickness,
            band_density_kg_m3: band_density,
            bed_density_kg_m3: bed_density,
            inertial_number: gamma_dot * d_mean / (s_mean / c.rho_p).sqrt(),
            weight_balance: base_f / (lid_f + weight_total),
            torque_balance: -base_t / lid_t,
            lid_z_m: lid_z,
            profile,
            base_roll: roll.0 / roll.1.max(1.0),
            history,
        });
    }
    Ok(ShearTest {
        kind,
        spheres: c.world.sphere_count(),
        time_step_s: dt,
        simulated_s: c.world.time_s(),
        wall_s: wall0.elapsed().as_secs_f64(),
        stages,
    })
}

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

fn rms(x: impl Iterator<Item = f64>) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_sized_for_clumps_hold_them_and_leave_the_spheres_as_they_were() {
        crate::test_support::workspace_cwd();
        let sc = feeder_model::scenario::Scenario::default_builtin().unwrap();
        let st = crate::DemSettings::from_scenario(&sc).unwrap();
        let spheres = LabMaterial::from_settings(&st);
        assert_eq!(
            ShearCellOptions::sized_for(&spheres).wall_bed_height_m,
            ShearCellOptions::default().wall_bed_height_m
        );
        assert!(
            ShearCellOptions::sized_for(&spheres)
                .validate(&spheres)
                .is_ok()
        );
        // 3-sphere clumps of the same spheres span 0.15 m: the default wall bed (0.35 m) is
        // short of the vanes + 2 clump diameters and is refused naming the field; sized, both
        // cells pass with the spheres' margins
        let clumps = LabMaterial {
            shape: crate::FineShape::Clumps,
            ..spheres
        };
        let e = ShearCellOptions::default()
            .validate(&clumps)
            .unwrap_err()
            .to_string();
        assert!(e.contains("wall_bed_height_m"), "{e}");
        let o = ShearCellOptions::sized_for(&clumps);
        assert!(o.validate(&clumps).is_ok());
        assert!((o.wall_bed_height_m - (0.1 + 2.5 * 0.15)).abs() < 1e-9);
        assert!((o.bed_height_m - (0.2 + 3.0 * 0.15)).abs() < 1e-9);
        // rods of the same spheres span 4 radii = 0.2 m
        let rods = LabMaterial {
            shape: crate::FineShape::RodClumps,
            ..spheres
        };
        let o = ShearCellOptions::sized_for(&rods);
        assert!(o.validate(&rods).is_ok());
        assert!((o.wall_bed_height_m - (0.1 + 2.5 * 0.2)).abs() < 1e-9);
    }

    #[test]
    fn mohr_circle_of_a_line_through_the_origin_gives_delta_equal_phi() {
        for phi in [10.0f64, 30.0, 40.0, 57.0] {
            let t = phi.to_radians().tan();
            let (s1, s2, d) = mohr_delta(10e3, 10e3 * t, t);
            assert!((d - phi).abs() < 1e-9, "{phi}: {d}");
            // sin δ = (σ1 − σ2)/(σ1 + σ2)
            let d2 = ((s1 - s2) / (s1 + s2)).asin().to_degrees();
            assert!((d2 - phi).abs() < 1e-9);
        }
    }

    #[test]
    fn locus_with_cohesion_gives_delta_above_phi() {
        // τ = 1 kPa + σ tan 30°: the EYL through the origin is steeper than the YL
        let t = 30f64.to_radians().tan();
        let pts: Vec<(f64, f64)> = [5e3, 15e3, 30e3]
            .iter()
            .map(|&s| (s, 1e3 + s * t))
            .collect();
        let l = effective_yield_locus(&pts).unwrap();
        assert!((l.phi_deg - 30.0).abs() < 1e-9 && (l.intercept_pa - 1e3).abs() < 1e-6);
        // at σ = 5 kPa by hand: s = σ + τ tanφ, R = τ/cosφ
        let tau = 1e3 + 5e3 * t;
        let s = 5e3 + tau * t;
        let r = tau / 30f64.to_radians().cos();
        let d = (r / s).asin().to_degrees();
        assert!((l.delta_levels_deg[0] - d).abs() < 1e-9);
        assert!(l.delta_levels_deg.iter().all(|&d| d > 30.0));
        // falling with the stress level (the cohesion matters less)
        assert!(l.delta_levels_deg[0] > l.delta_levels_deg[2]);
        assert!(l.delta_spread_deg > 0.0);
    }

    #[test]
    fn sphere_slab_volumes_add_up() {
        let r = 0.05;
        let v = 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
        assert!((sphere_slab_volume_m3(0.0, r, -1.0, 1.0) - v).abs() < 1e-15);
        // hemisphere
        assert!((sphere_slab_volume_m3(0.0, r, 0.0, 1.0) - 0.5 * v).abs() < 1e-15);
        let parts: f64 = (0..7)
            .map(|k| {
                sphere_slab_volume_m3(0.013, r, -0.1 + 0.03 * k as f64, -0.07 + 0.03 * k as f64)
            })
            .sum();
        assert!((parts - v).abs() < 1e-15);
    }

    #[test]
    fn vane_distance_is_perpendicular_distance() {
        let n = 4; // vanes at 45°, 135°, ...
        let p = Vec3::new(1.0, 0.0, 0.0); // 45° from the vane at 45°
        assert!((vane_distance(p, n) - 45f64.to_radians().sin()).abs() < 1e-12);
        let a = 45f64.to_radians() + 0.01;
        let q = Vec3::new(a.cos(), a.sin(), 0.3);
        assert!((vane_distance(q, n) - 0.01f64.sin()).abs() < 1e-12);
    }

    #[test]
    fn block_stats_of_a_constant_and_a_ramp() {
        let (m, se, dr) = block_stats(&[2.0; 100]);
        assert!(m == 2.0 && se == 0.0 && dr == 0.0);
        let ramp: Vec<f64> = (0..100).map(|k| 1.0 + k as f64 / 100.0).collect();
        let (_, _, dr) = block_stats(&ramp);
        assert!(dr > 0.3 && dr < 0.4);
    }
}
