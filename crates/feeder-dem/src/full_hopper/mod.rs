//! A coarse DEM of the **whole** hopper at rest (overburden option): the plane-flow
//! wedge of the scenario (`[hopper]`: half-angle α, top width D, length Lh, the vertical-wall
//! section H and the surcharge heap at the repose angle φr; `[outlet]`: outlet width), filled
//! with coarse spheres of the calibrated coal, closed at the outlet plane by a floor (the belt
//! at rest), settled, and then measured: the vertical stress profile pv(z) from the exact
//! static balance of the material above each level, and the outlet load Vf = floor force.
//! Compared with the analytic Roberts / AS 3774 pvod (the slice's overburden law) and used by
//! `overburden = "full-hopper"` as the slice's outlet-servo target.
//!
//! Frame: x along the hopper (0 … Lh), y across (0 = centre), z up from the outlet plane.
//!
//! ```text
//!        heap (repose angle φr, as Roberts' surcharge)       walls split in height bands:
//!          /\                                                each band is its own mesh, so
//!   |    /    \    |   vertical walls, H                      the engine reports the force
//!   |__/________\__|  z = hw + H                              of every band separately
//!    \            /
//!     \   wedge  /     half-width a(z) = wo/2 + z·tan α       pv(z)·A(z) = W(above z)
//!      \        /                                                        − Fz(walls above z)
//!       \______/       z = 0: floor (belt at rest), width wo  Vf = floor force
//! ```
//!
//! **Static balance.** In static equilibrium the weight of the particles whose centres lie
//! above a level z is carried by the walls above z and by the material below it:
//! `pv(z)·A(z) = W(z) − Σ_bands above z (−Fz,band)`, with A(z) = Lh·2a(z) (exact up to the
//! assignment of the particles that straddle the level). The side-wall seams are put
//! `r̄·sin α` below each level because a sphere touches an inclined wall that far below its
//! centre. At z = 0 this is the floor force; the residual `W − ΣFwalls − Ffloor` measures
//! how static the state is (reported, tested < 2 %).
//!
//! **Roberts' state.** The seed's Method 2 pvod (kFm, khf) is the *flow* (emptying) pressure
//! at the outlet; a DEM at rest after filling is in the *initial-filling* state. Like is
//! compared with like by also printing the same wedge slice balance with the filling-state
//! ratio K = Kj (the scenario's Janssen pressure ratio) and no switch factor (kFm = 1):
//! `j_fill = (m + 1)·[Kj·(1 + tan φw / tan α) − 1]` (Walker's distribution factor 1). Both
//! share the Janssen surcharge ps of the vertical section (the corrected γ·hs form).

use crate::config::{DemSettings, Friction};
use crate::model::{RobertsPressure, materials};
use crate::{FeederDemError, fnv1a, io_err};
use dem::{Interaction, Material, MaterialId, TriMesh, Vec3, WallId, World, WorldConfig};
use feeder_model::calc::{self, Variant};
use feeder_model::scenario::{Hopper, Scenario};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

mod report;
mod run;

pub use report::*;
pub use run::*;

/// Revision of the full-hopper fill procedure (bump when a change alters the settled state,
/// so cached checkpoints are not reused).
pub const FULL_HOPPER_REVISION: u32 = 2;
/// Default coarse sphere radius \[m\] (19 766 spheres in the CV014 hopper; ±10 % spread).
pub const DEFAULT_RADIUS_M: f64 = 0.16;
/// g \[m/s²\].
pub(super) const G: f64 = 9.81;

/// Friction of a wall group.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum WallFriction {
    /// Steel liner: coal–steel μs and μr of the calibration (as the feeder slice).
    Steel,
    /// No friction (μs = μr = 0): the walls carry only their normal force.
    Frictionless,
}

impl WallFriction {
    /// Parses "steel" / "frictionless".
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "steel" => Some(Self::Steel),
            "frictionless" => Some(Self::Frictionless),
            _ => None,
        }
    }
}

/// Geometry, particles and procedure of a full-hopper run (SI units, radians).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FullHopperSpec {
    /// Hopper length along x (Lh) \[m\].
    pub length_m: f64,
    /// Outlet width wo at z = 0 \[m\].
    pub outlet_width_m: f64,
    /// Wall half-angle α from the vertical (0: a prismatic bin) \[rad\].
    pub half_angle_rad: f64,
    /// Height of the converging wedge hw \[m\]; top width D = wo + 2·hw·tan α.
    pub wedge_height_m: f64,
    /// Height of the vertical-wall section above the wedge H \[m\].
    pub vertical_height_m: f64,
    /// Slope of the surcharge heap above the vertical section (0: level top) \[rad\].
    pub surcharge_angle_rad: f64,
    /// Sphere radius (nominal, radii uniform in \[(1 − spread)·R, R\]) \[m\].
    pub radius_m: f64,
    /// Relative radius spread.
    pub radius_spread: f64,
    /// Coal friction (coal–coal, coal–steel for steel walls, coal–rubber for the floor, μr).
    pub friction: Friction,
    /// Side (inclined and vertical) walls.
    pub side_walls: WallFriction,
    /// End walls (x = 0 and x = Lh; plane flow in Roberts' theory has none).
    pub end_walls: WallFriction,
    /// Coal shear modulus \[Pa\].
    pub coal_shear_modulus_pa: f64,
    /// Δt / Rayleigh time of the smallest sphere.
    pub time_step_fraction: f64,
    /// Height of the wall bands \[m\] (the profile resolution).
    pub band_height_m: f64,
    /// Extra levels where the profile is cut (e.g. the slice-lid level) \[m\].
    pub extra_levels_m: Vec<f64>,
    /// Top-up rounds after the first lattice fill (each fills the space the settling left
    /// under the nominal surface).
    pub top_up_rounds: usize,
    /// Settling time per fill round \[s\].
    pub round_time_s: f64,
    /// Least settling time after the last top-up \[s\].
    pub settle_min_s: f64,
    /// Most settling time after the last top-up \[s\].
    pub settle_max_s: f64,
    /// Settled when Σ½mv² < tolerance × N·m̄·g·r̄.
    pub ke_tolerance: f64,
    /// Averaging window of the wall forces at rest \[s\].
    pub average_s: f64,
    /// Seed of the fill (lattice jitter, radii, initial velocities): other seeds give other
    /// packings of the same hopper (the scatter of the measurement).
    pub seed: u64,
    /// Worker threads (0 = rayon's pool).
    pub threads: usize,
    /// Stated coal particle density \[kg/m³\] (`[dem] particle_density_kg_m3`); `None`: the
    /// data sheet's [`crate::COAL_PARTICLE_DENSITY_KG_M3`] (then left out of the cache key,
    /// which stays that of the full hoppers cached before the option existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub particle_density_kg_m3: Option<f64>,
    /// Coal–coal linear cohesion k \[J/m³\] (`[dem] cohesion_energy_density_j_m3`; 0 = none,
    /// then left out of the cache key).
    #[serde(default)]
    pub cohesion_energy_density_j_m3: f64,
}

impl FullHopperSpec {
    /// Coal particle density used \[kg/m³\]: the stated one, else the data sheet's.
    pub fn coal_density_kg_m3(&self) -> f64 {
        crate::coal_density_kg_m3(self.particle_density_kg_m3)
    }

    /// Top width D \[m\].
    pub fn top_width_m(&self) -> f64 {
        self.outlet_width_m + 2.0 * self.wedge_height_m * self.half_angle_rad.tan()
    }

    /// Half-width of the hopper interior at height z \[m\].
    pub fn half_width_m(&self, z: f64) -> f64 {
        0.5 * self.outlet_width_m + z.clamp(0.0, self.wedge_height_m) * self.half_angle_rad.tan()
    }

    /// Top of the vertical-wall section \[m\].
    pub fn vertical_top_m(&self) -> f64 {
        self.wedge_height_m + self.vertical_height_m
    }

    /// Nominal material surface at y \[m\] (heap on top of the vertical section).
    pub fn surface_m(&self, y: f64) -> f64 {
        self.vertical_top_m()
            + (0.5 * self.top_width_m() - y.abs()).max(0.0) * self.surcharge_angle_rad.tan()
    }

    /// Heap apex \[m\].
    pub fn apex_m(&self) -> f64 {
        self.surface_m(0.0)
    }

    /// Top of the side walls: the vertical section plus a guard of two sphere diameters
    /// that holds the foot of the heap \[m\].
    pub fn side_top_m(&self) -> f64 {
        self.vertical_top_m() + 4.0 * self.radius_m
    }

    /// Horizontal cross-section of the interior at z \[m²\].
    pub fn area_m2(&self, z: f64) -> f64 {
        self.length_m * 2.0 * self.half_width_m(z)
    }

    /// Volume of the interior between the floor and z (z ≤ vertical top) \[m³\].
    pub fn volume_below_m3(&self, z: f64) -> f64 {
        let zw = z.min(self.wedge_height_m);
        let wedge = self.length_m * zw * (self.half_width_m(0.0) + self.half_width_m(zw));
        let vert = (z - self.wedge_height_m).max(0.0) * self.area_m2(self.wedge_height_m);
        wedge + vert
    }

    /// Checks the values (names the field).
    pub fn validate(&self) -> Result<(), FeederDemError> {
        let bad = |f: &str, v: f64, r: &str| {
            Err(FeederDemError::Invalid(format!(
                "full hopper: {f} = {v} {r}"
            )))
        };
        let pos = [
            ("length_m", self.length_m),
            ("outlet_width_m", self.outlet_width_m),
            ("radius_m", self.radius_m),
            ("coal_shear_modulus_pa", self.coal_shear_modulus_pa),
            ("time_step_fraction", self.time_step_fraction),
            ("band_height_m", self.band_height_m),
            ("round_time_s", self.round_time_s),
            ("ke_tolerance", self.ke_tolerance),
            ("average_s", self.average_s),
            ("particle_density_kg_m3", self.coal_density_kg_m3()),
        ];
        for (f, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return bad(f, v, "must be > 0");
            }
        }
        let nonneg = [
            ("wedge_height_m", self.wedge_height_m),
            ("vertical_height_m", self.vertical_height_m),
            ("surcharge_angle_rad", self.surcharge_angle_rad),
            ("settle_min_s", self.settle_min_s),
            ("settle_max_s", self.settle_max_s),
            ("radius_spread", self.radius_spread),
        ];
        for (f, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return bad(f, v, "must be ≥ 0");
            }
        }
        if !(self.half_angle_rad >= 0.0 && self.half_angle_rad < 60f64.to_radians()) {
            return bad(
                "half_angle_rad",
                self.half_angle_rad,
                "must be in [0, 60°) from the vertical",
            );
        }
        if self.surcharge_angle_rad >= 60f64.to_radians() {
            return bad(
                "surcharge_angle_rad",
                self.surcharge_angle_rad,
                "must be < 60°",
            );
        }
        if self.radius_spread >= 0.5 {
            return bad("radius_spread", self.radius_spread, "must be < 0.5");
        }
        if self.wedge_height_m + self.vertical_height_m <= 4.0 * self.radius_m {
            return bad(
                "wedge_height_m + vertical_height_m",
                self.wedge_height_m + self.vertical_height_m,
                "must hold more than two sphere diameters",
            );
        }
        if self.outlet_width_m < 2.0 * 1.03 * self.radius_m + 0.02
            || self.length_m < 2.0 * 1.03 * self.radius_m + 0.02
        {
            return bad(
                "radius_m",
                self.radius_m,
                "is too large: one sphere must fit across the outlet and along the hopper",
            );
        }
        if self.settle_max_s < self.settle_min_s {
            return bad("settle_max_s", self.settle_max_s, "must be ≥ settle_min_s");
        }
        Ok(())
    }

    /// The whole hopper of a scenario: α and the outlet width wo of the feeder slice
    /// (`DemSettings`), the top width D, the vertical section H and (rectangular surcharge,
    /// `surcharge_factor_ms = 0`) the heap at the repose angle from `[hopper]` / `[material]`
    /// as Roberts' Method 2 uses them: hw = (D − wo)/(2 tan α). Same friction, coal G and
    /// Δt fraction as the slice; levels cut at the slice-lid height (`dem.slice_height_m`).
    pub fn from_scenario(
        s: &Scenario,
        settings: &DemSettings,
        radius_m: f64,
    ) -> Result<Self, FeederDemError> {
        let h = scenario_hopper(s)?;
        let ta = settings.half_angle_rad.tan();
        if ta.is_nan() || ta <= 0.0 {
            return Err(FeederDemError::Invalid(
                "full hopper: needs a converging hopper (hopper.half_angle_deg > 0)".into(),
            ));
        }
        let wo = settings.outlet_width_m;
        let hw = (h.diameter_m - wo) / (2.0 * ta);
        if hw.is_nan() || hw <= 0.0 {
            return Err(FeederDemError::Invalid(format!(
                "full hopper: hopper.diameter_m {} must exceed the outlet width {wo} m",
                h.diameter_m
            )));
        }
        let spec = Self {
            length_m: settings.hopper_length_m,
            outlet_width_m: wo,
            half_angle_rad: settings.half_angle_rad,
            wedge_height_m: hw,
            vertical_height_m: h.wall_contact_height_m,
            surcharge_angle_rad: if h.surcharge_factor_ms == 0.0 {
                s.material.repose_angle_rad
            } else {
                0.0
            },
            radius_m,
            radius_spread: settings.radius_spread,
            friction: settings.friction,
            side_walls: WallFriction::Steel,
            end_walls: WallFriction::Steel,
            coal_shear_modulus_pa: settings.coal_shear_modulus_pa,
            time_step_fraction: settings.time_step_fraction,
            band_height_m: 0.5,
            extra_levels_m: vec![settings.slice_height_m],
            top_up_rounds: 3,
            round_time_s: 2.0,
            settle_min_s: 1.5,
            settle_max_s: 6.0,
            ke_tolerance: 1e-4,
            average_s: 0.25,
            seed: 0,
            threads: settings.threads,
            particle_density_kg_m3: settings.particle_density_kg_m3,
            cohesion_energy_density_j_m3: settings.cohesion_energy_density_j_m3,
        };
        spec.validate()?;
        Ok(spec)
    }

    /// Cut levels: floor, every `band_height_m`, the wedge top, the vertical top, the extra
    /// levels, the side-wall top and (above it, end walls only) the heap apex.
    pub fn levels_m(&self) -> Vec<f64> {
        let top_side = self.side_top_m();
        let mut z = vec![0.0, self.wedge_height_m, self.vertical_top_m(), top_side];
        let mut k = 1.0;
        while k * self.band_height_m < self.vertical_top_m() - 1e-9 {
            z.push(k * self.band_height_m);
            k += 1.0;
        }
        for &e in &self.extra_levels_m {
            if e > 0.0 && e < self.vertical_top_m() {
                z.push(e);
            }
        }
        let apex = self.apex_m() + 2.0 * self.radius_m;
        if apex > top_side + 1e-9 {
            z.push(apex);
        }
        z.sort_by(|a, b| a.total_cmp(b));
        z.dedup_by(|a, b| (*a - *b).abs() < 0.05 * self.radius_m);
        z
    }
}

/// The `[hopper]` of a scenario (CV404 has none: the CV013/CV014 design hopper of seed 8.2
/// with its own outlet and skirt widths, as [`crate::overburden_law`] uses it).
pub fn scenario_hopper(s: &Scenario) -> Result<Hopper, FeederDemError> {
    Ok(match &s.hopper {
        Some(h) => h.clone(),
        None => {
            let base = Scenario::default_builtin()?;
            let mut h = base.require_hopper("the DEM overburden")?.clone();
            h.front_width_m = s.outlet.outlet_width_m;
            h.skirt_width_m = s.outlet.skirt_width_m;
            h
        }
    })
}

/// The analytic references of a scenario: Roberts' flow law (the seed's Method 2 with the
/// corrected surcharge, as the slice's overburden) and the filling-state slice balance
/// (K = Kj, kFm = 1; see the module docs), with the Janssen parameters of the vertical
/// section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnalyticLaws {
    /// Roberts / AS 3774 flow pressure law (Method 2, corrected ps).
    pub flow: RobertsPressure,
    /// Filling-state wedge balance (K = Kj, kFm = 1), same ps.
    pub filling: Option<RobertsPressure>,
    /// Janssen k = Kj·tan φw of the vertical section.
    pub janssen_k: f64,
    /// Janssen hydraulic radius R = D/(2(1 + mc)) \[m\].
    pub janssen_radius_m: f64,
    /// Equivalent surcharge head he = Hs/(ms + 2) \[m\].
    pub surcharge_head_m: f64,
    /// γ of the analytic calculation \[N/m³\].
    pub gamma_n_m3: f64,
    /// Roberts' Method 2 pvod at its own BF \[Pa\] (the seed's figure).
    pub method2_pvod_pa: f64,
    /// Method 2 Vf = pvod·BF·Lh \[N\].
    pub method2_vf_n: f64,
    /// The BF of Method 2 (`hopper.front_width_m`) \[m\].
    pub method2_bf_m: f64,
}

impl AnalyticLaws {
    /// From a scenario.
    pub fn from_scenario(s: &Scenario) -> Result<Self, FeederDemError> {
        let h = scenario_hopper(s)?;
        let theta = s.feeder.as_ref().map(|f| f.inclination_rad).unwrap_or(0.0);
        let m2 = calc::method2(&h, &s.material, theta, Variant::Corrected)?;
        let gamma = s.material.specific_weight_n_m3;
        let flow = RobertsPressure::from_method2(&m2, &h, gamma);
        let tw = s.material.wall_friction_angle_rad.tan();
        let j_fill = (h.hopper_factor_m + 1.0)
            * (h.pressure_ratio_kj * (1.0 + tw / h.half_angle_rad.tan()) - 1.0);
        let filling = ((j_fill - 1.0).abs() > 1e-6).then_some(RobertsPressure {
            kfm: 1.0,
            j: j_fill,
            ..flow
        });
        Ok(Self {
            flow,
            filling,
            janssen_k: h.pressure_ratio_kj * tw,
            janssen_radius_m: m2.effective_radius_m,
            surcharge_head_m: m2.effective_head_m,
            gamma_n_m3: gamma,
            method2_pvod_pa: m2.pvod_pa,
            method2_vf_n: m2.vertical_load_n,
            method2_bf_m: h.front_width_m,
        })
    }

    /// Janssen pressure in the vertical section at depth `s_m` below its top (surcharge
    /// γ·he on top) \[Pa\]; at s = H this is Roberts' ps.
    pub fn janssen_pa(&self, s_m: f64) -> f64 {
        let (g, k, r) = (self.gamma_n_m3, self.janssen_k, self.janssen_radius_m);
        let e = (-k * s_m.max(0.0) / r).exp();
        g * r / k * (1.0 - e) + g * self.surcharge_head_m * e
    }

    /// (flow, filling) pressure at height z of a full-hopper spec \[Pa\]: the wedge law at
    /// the width there, Janssen in the vertical section above it.
    pub fn at(&self, spec: &FullHopperSpec, z: f64) -> (f64, Option<f64>) {
        if z <= spec.wedge_height_m {
            let w = 2.0 * spec.half_width_m(z);
            (
                self.flow.pressure_pa(w),
                self.filling.map(|f| f.pressure_pa(w)),
            )
        } else {
            let p = self.janssen_pa(spec.vertical_top_m() - z);
            (p, Some(p))
        }
    }
}
