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

use std::path::{Path, PathBuf};
use std::time::Instant;

use dem::{Interaction, Material, MaterialId, TriMesh, Vec3, WallId, World, WorldConfig};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use super::config::{DemSettings, Friction};
use super::model::{RobertsPressure, materials};
use super::{FeederDemError, fnv1a, io_err};
use feeder_model::calc::{self, Variant};
use feeder_model::scenario::{Hopper, Scenario};

/// Revision of the full-hopper fill procedure (bump when a change alters the settled state,
/// so cached checkpoints are not reused).
pub const FULL_HOPPER_REVISION: u32 = 2;
/// Default coarse sphere radius \[m\] (19 766 spheres in the CV014 hopper; ±10 % spread).
pub const DEFAULT_RADIUS_M: f64 = 0.16;
/// g \[m/s²\].
const G: f64 = 9.81;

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
    /// data sheet's [`super::COAL_PARTICLE_DENSITY_KG_M3`] (then left out of the cache key,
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
        super::coal_density_kg_m3(self.particle_density_kg_m3)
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
/// with its own outlet and skirt widths, as [`super::overburden_law`] uses it).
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

/// One wall band (its meshes and its height range).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Band {
    /// Lower cut level \[m\].
    pub z_lo_m: f64,
    /// Upper cut level \[m\].
    pub z_hi_m: f64,
    /// Both side walls in the band (none above the side-wall top).
    pub side: Option<WallId>,
    /// Both end walls in the band.
    pub end: WallId,
}

/// Wall ids of the world.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FullHopperLayout {
    /// Bands from the floor up.
    pub bands: Vec<Band>,
    /// Floor (belt at rest).
    pub floor: WallId,
    /// Coal material.
    pub coal: MaterialId,
}

/// Averaged vertical support of one band at rest.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct BandForce {
    /// Lower cut level \[m\].
    pub z_lo_m: f64,
    /// Upper cut level \[m\].
    pub z_hi_m: f64,
    /// Upward force of the side walls on the material (−Fz of the walls) \[N\].
    pub side_n: f64,
    /// Upward force of the end walls on the material \[N\].
    pub end_n: f64,
}

/// One level of the measured profile.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ProfilePoint {
    /// Height above the outlet plane \[m\].
    pub z_m: f64,
    /// Interior width 2a(z) \[m\].
    pub width_m: f64,
    /// Weight of the particles whose centres lie above z \[N\].
    pub weight_above_n: f64,
    /// Vertical support of the walls above z \[N\].
    pub walls_above_n: f64,
    /// DEM mean vertical stress pv(z) = (W − walls)/A(z) \[Pa\].
    pub pv_dem_pa: f64,
    /// Hydrostatic γ_DEM·(z_eq − z) at the DEM's own bulk weight and equivalent level \[Pa\].
    pub pv_hydrostatic_pa: f64,
}

/// What the run measured (pure DEM; the analytic columns come from [`Comparison`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FullHopperResult {
    /// Spheres.
    pub particles: usize,
    /// Particle mass \[kg\].
    pub mass_kg: f64,
    /// Nominal radius \[m\].
    pub radius_m: f64,
    /// Time step \[s\].
    pub time_step_s: f64,
    /// Δt / T_R.
    pub time_step_fraction: f64,
    /// Simulated time \[s\].
    pub simulated_s: f64,
    /// Wall time of the fill and settle \[s\] (of the run that made the checkpoint).
    pub wall_time_s: f64,
    /// Kinetic energy at the end / (N·m̄·g·r̄).
    pub ke_ratio: f64,
    /// Total weight W \[N\].
    pub weight_n: f64,
    /// Floor force (the outlet load Vf at rest) \[N\].
    pub floor_n: f64,
    /// Vertical support of all walls \[N\].
    pub walls_n: f64,
    /// … of the side walls \[N\].
    pub side_walls_n: f64,
    /// … of the end walls \[N\].
    pub end_walls_n: f64,
    /// W − walls − floor \[N\] (0 in static equilibrium).
    pub residual_n: f64,
    /// Outlet area wo·Lh \[m²\].
    pub outlet_area_m2: f64,
    /// pvod = floor force / outlet area \[Pa\].
    pub pvod_pa: f64,
    /// DEM bulk weight γ_DEM (weight / volume of the wedge, or the lower half of a bin)
    /// \[N/m³\].
    pub bulk_weight_n_m3: f64,
    /// Equivalent level: the material above the wedge spread level over its top \[m\].
    pub equivalent_level_m: f64,
    /// Profile from the floor up.
    pub profile: Vec<ProfilePoint>,
    /// Band forces from the floor up.
    pub bands: Vec<BandForce>,
    /// Particles lost from the domain \[kg\].
    pub lost_kg: f64,
}

impl FullHopperResult {
    /// The profile point at level z (nearest) \[m\].
    pub fn at(&self, z: f64) -> Option<&ProfilePoint> {
        self.profile
            .iter()
            .min_by(|a, b| (a.z_m - z).abs().total_cmp(&(b.z_m - z).abs()))
    }
}

/// The full-hopper DEM.
#[derive(Debug)]
pub struct FullHopper {
    /// The world.
    pub world: World,
    /// Its spec.
    pub spec: FullHopperSpec,
    /// Wall ids.
    pub layout: FullHopperLayout,
}

fn quad(tris: &mut Vec<[Vec3; 3]>, a: Vec3, b: Vec3, c: Vec3, d: Vec3) {
    tris.push([a, b, c]);
    tris.push([a, c, d]);
}

impl FullHopper {
    /// Builds the walls (banded), the floor and the first lattice fill.
    pub fn new(spec: &FullHopperSpec) -> Result<Self, FeederDemError> {
        spec.validate()?;
        let (mut table, [coal, steel, rubber]) = materials(
            &spec.friction,
            spec.coal_shear_modulus_pa,
            spec.coal_density_kg_m3(),
            spec.cohesion_energy_density_j_m3,
        )?;
        let st = table.material(steel)?.clone();
        let smooth = table.add_material(Material::new(
            "steel (frictionless)",
            st.poisson_ratio,
            st.shear_modulus_pa,
            st.density_kg_m3,
        ))?;
        let fr = &spec.friction;
        table.set_interaction(smooth, coal, Interaction::new(0.22, 0.0, 0.0))?;
        for m in [steel, rubber, smooth] {
            table.set_interaction(smooth, m, Interaction::new(0.5, fr.mu_s_coal_coal, fr.mu_r))?;
        }
        let r_min = spec.radius_m * (1.0 - spec.radius_spread);
        let dt = spec.time_step_fraction * table.material(coal)?.rayleigh_time_s(r_min);
        let d2 = 0.5 * spec.top_width_m() + 1.0;
        let mut cfg = WorldConfig::new(
            Vec3::new(-1.0, -d2, -1.0),
            Vec3::new(spec.length_m + 1.0, d2, spec.apex_m() + 2.0),
            dt,
        );
        cfg.skin_m = 0.25 * spec.radius_m;
        let mut world = World::new(cfg, table)?;
        world.set_num_threads(spec.threads)?;
        let mat = |w: WallFriction| match w {
            WallFriction::Steel => steel,
            WallFriction::Frictionless => smooth,
        };
        let levels = spec.levels_m();
        let (l, ta) = (spec.length_m, spec.half_angle_rad.tan());
        let r_mean = spec.radius_m * (1.0 - 0.5 * spec.radius_spread);
        let alpha = spec.half_angle_rad;
        // a sphere touches an inclined wall r·sin α below its centre: shift the side seams
        let seam = |z: f64| {
            if z > 1e-9 && z < spec.wedge_height_m - 1e-9 {
                (z - r_mean * alpha.sin()).max(0.5 * z)
            } else {
                z
            }
        };
        let v = Vec3::new;
        let mut bands = vec![];
        for w in levels.windows(2) {
            let (za, zb) = (w[0], w[1]);
            let side = if zb <= spec.side_top_m() + 1e-9 {
                let (sa, sb) = (seam(za), seam(zb));
                let (aa, ab) = (spec.half_width_m(sa), spec.half_width_m(sb));
                let mut t = vec![];
                for s in [-1.0, 1.0] {
                    quad(
                        &mut t,
                        v(0.0, s * aa, sa),
                        v(l, s * aa, sa),
                        v(l, s * ab, sb),
                        v(0.0, s * ab, sb),
                    );
                }
                Some(world.add_mesh(TriMesh::from_triangle_soup(&t)?, mat(spec.side_walls))?)
            } else {
                None
            };
            let (aa, ab) = (spec.half_width_m(za), spec.half_width_m(zb));
            let mut t = vec![];
            for x in [0.0, l] {
                quad(
                    &mut t,
                    v(x, -aa, za),
                    v(x, aa, za),
                    v(x, ab, zb),
                    v(x, -ab, zb),
                );
            }
            let end = world.add_mesh(TriMesh::from_triangle_soup(&t)?, mat(spec.end_walls))?;
            bands.push(Band {
                z_lo_m: za,
                z_hi_m: zb,
                side,
                end,
            });
        }
        let _ = ta;
        let m = 0.05;
        let a0 = spec.half_width_m(0.0) + m;
        let floor = world.add_mesh(TriMesh::rectangle_z(-m, l + m, -a0, a0, 0.0)?, rubber)?;
        let mut h = Self {
            world,
            spec: spec.clone(),
            layout: FullHopperLayout { bands, floor, coal },
        };
        h.top_up(0)?;
        Ok(h)
    }

    /// Whether a sphere centre p (with clearance `inset`) lies in the nominal material space.
    fn inside(&self, p: Vec3, inset: f64) -> bool {
        let s = &self.spec;
        let cos_a = s.half_angle_rad.cos();
        p.x >= inset
            && p.x <= s.length_m - inset
            && p.z >= inset
            && p.y.abs() <= s.half_width_m(p.z) - inset / cos_a
            && p.z <= s.surface_m(p.y) - 0.5 * s.radius_m
    }

    /// Lattice fill (spacing 2.06 R, odd layers offset by half a spacing, jitter 1 % of R as
    /// the slice, random velocities ±√(g·R)) of the nominal material
    /// space above the current material in each lattice column (3 × 3 neighbourhood):
    /// round 0 fills the empty hopper, later rounds top up what the settling left. Returns
    /// the spheres added.
    pub fn top_up(&mut self, round: usize) -> Result<usize, FeederDemError> {
        let s = self.spec.clone();
        let r = s.radius_m;
        let d = 2.0 * r * 1.03;
        let nx = (s.length_m / d).floor() as usize;
        let ny = (s.top_width_m() / d).floor() as usize + 1;
        let nz = ((s.apex_m() + r) / d).ceil() as usize;
        let y0 = -0.5 * (ny - 1) as f64 * d;
        // highest sphere top per column
        let mut top = vec![f64::NEG_INFINITY; nx * ny];
        for (p, ri) in self.world.positions().iter().zip(self.world.radii()) {
            let i = ((p.x / d).floor().max(0.0) as usize).min(nx.saturating_sub(1));
            let j = (((p.y - y0) / d).round().max(0.0) as usize).min(ny - 1);
            let t = &mut top[j * nx + i];
            *t = t.max(p.z + ri);
        }
        let mut rng = super::model::Lcg(
            0x9e37_79b9_7f4a_7c15
                ^ (round as u64).wrapping_mul(0x2545_f491)
                ^ s.seed.wrapping_mul(0x9e37_79b9),
        );
        let mut added = 0;
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    // odd layers shifted by half a spacing in x and y: each sphere falls into
                    // a hollow of the layer below (diagonal contacts, a denser random packing
                    // than the cubic stack)
                    let off = if k % 2 == 1 { 0.5 * d } else { 0.0 };
                    let p = Vec3::new(
                        (i as f64 + 0.5) * d + off + 0.01 * r * (2.0 * rng.unit() - 1.0),
                        y0 + j as f64 * d + off + 0.01 * r * (2.0 * rng.unit() - 1.0),
                        (k as f64 + 0.5) * d,
                    );
                    let scale = 1.0 - s.radius_spread * rng.unit();
                    if !self.inside(p, r + 0.005) {
                        continue;
                    }
                    let mut below = f64::NEG_INFINITY;
                    for jj in j.saturating_sub(1)..=(j + 1).min(ny - 1) {
                        for ii in i.saturating_sub(1)..=(i + 1).min(nx - 1) {
                            below = below.max(top[jj * nx + ii]);
                        }
                    }
                    if p.z - r < below + 0.03 * r {
                        continue;
                    }
                    // random velocity (±√(g·R) per component): the collisions break the
                    // lattice into a random packing (a cubic stack in a prismatic bin
                    // would settle as vertical columns with no lateral stress, K ≈ 0)
                    let vj = (G * r).sqrt();
                    let vel = Vec3::new(
                        vj * (2.0 * rng.unit() - 1.0),
                        vj * (2.0 * rng.unit() - 1.0),
                        vj * (2.0 * rng.unit() - 1.0),
                    );
                    self.world
                        .add_sphere(p, vel, Vec3::zeros(), r * scale, self.layout.coal)?;
                    added += 1;
                }
            }
        }
        Ok(added)
    }

    /// Σ½mv² / (N·m̄·g·r̄) (translational; [`super::model::ke_ratio`]).
    pub fn ke_ratio(&self) -> f64 {
        super::model::ke_ratio(&self.world)
    }

    /// Runs whole steps covering `dt_s`.
    fn run_for(&mut self, dt_s: f64) {
        let n = ((dt_s / self.world.time_step_s()).round() as u64).max(1);
        self.world.run(n);
    }

    /// Fill rounds, settling until at rest (or `settle_max_s`), then the measurement
    /// averaged over `average_s`. `bar` shows the simulated time in ms.
    pub fn settle_and_measure(
        &mut self,
        bar: Option<&ProgressBar>,
    ) -> Result<FullHopperResult, FeederDemError> {
        let t0 = Instant::now();
        let s = self.spec.clone();
        let chunk = 0.05;
        let show = |h: &Self, stage: &str| {
            if let Some(b) = bar {
                b.set_position((h.world.time_s() * 1e3) as u64);
                b.set_message(format!(
                    "{stage} · {} particles · KE/(N·m·g·r) {:.1e}",
                    h.world.sphere_count(),
                    h.ke_ratio()
                ));
            }
        };
        for round in 0..=s.top_up_rounds {
            if round > 0 {
                self.top_up(round)?;
            }
            let t_end = self.world.time_s() + s.round_time_s;
            while self.world.time_s() < t_end - 1e-9 {
                self.run_for(chunk);
                show(
                    self,
                    &format!("fill round {}/{}", round + 1, s.top_up_rounds + 1),
                );
            }
        }
        let t_settle = self.world.time_s();
        loop {
            self.run_for(chunk);
            show(self, "settle");
            let t = self.world.time_s() - t_settle;
            if (t >= s.settle_min_s && self.ke_ratio() < s.ke_tolerance) || t >= s.settle_max_s {
                break;
            }
        }
        let res = self.measure(bar)?;
        Ok(FullHopperResult {
            wall_time_s: t0.elapsed().as_secs_f64(),
            ..res
        })
    }

    /// Averages the wall forces over `average_s` and evaluates the static balance.
    pub fn measure(
        &mut self,
        bar: Option<&ProgressBar>,
    ) -> Result<FullHopperResult, FeederDemError> {
        let s = self.spec.clone();
        let nb = self.layout.bands.len();
        let mut side = vec![0.0; nb];
        let mut end = vec![0.0; nb];
        let mut floor = 0.0;
        let steps = ((s.average_s / self.world.time_step_s()).round() as u64).max(1);
        for k in 0..steps {
            self.world.step();
            for (b, band) in self.layout.bands.iter().enumerate() {
                if let Some(w) = band.side {
                    side[b] -= self.world.wall_force(w)?.z;
                }
                end[b] -= self.world.wall_force(band.end)?.z;
            }
            floor -= self.world.wall_force(self.layout.floor)?.z;
            if k % 200 == 0
                && let Some(b) = bar
            {
                b.set_position((self.world.time_s() * 1e3) as u64);
                b.set_message("measuring the forces at rest");
            }
        }
        let n = steps as f64;
        side.iter_mut().for_each(|f| *f /= n);
        end.iter_mut().for_each(|f| *f /= n);
        floor /= n;
        let w = &self.world;
        let masses: Vec<f64> = (0..w.sphere_count()).map(|i| w.mass_of(i)).collect();
        let weight_above = |z: f64| -> f64 {
            w.positions()
                .iter()
                .zip(&masses)
                .filter(|(p, _)| p.z > z)
                .map(|(_, m)| m * G)
                .sum()
        };
        let weight: f64 = masses.iter().sum::<f64>() * G;
        let bands: Vec<BandForce> = self
            .layout
            .bands
            .iter()
            .enumerate()
            .map(|(b, band)| BandForce {
                z_lo_m: band.z_lo_m,
                z_hi_m: band.z_hi_m,
                side_n: side[b],
                end_n: end[b],
            })
            .collect();
        let side_walls: f64 = side.iter().sum();
        let end_walls: f64 = end.iter().sum();
        // bulk weight: the wedge (or, for a bin, its lower half), always full
        let z_ref = if s.wedge_height_m > 2.0 * s.radius_m {
            s.wedge_height_m
        } else {
            0.5 * s.vertical_top_m()
        };
        let w_ref_above = weight_above(z_ref);
        let gamma = (weight - w_ref_above) / s.volume_below_m3(z_ref);
        let z_eq = z_ref + w_ref_above / (gamma * s.area_m2(z_ref));
        let mut profile = vec![];
        for band_lo in bands.iter().map(|b| b.z_lo_m) {
            let z = band_lo;
            let walls_above: f64 = bands
                .iter()
                .filter(|b| b.z_lo_m >= z - 1e-9)
                .map(|b| b.side_n + b.end_n)
                .sum();
            let wa = weight_above(z);
            let area = s.area_m2(z);
            profile.push(ProfilePoint {
                z_m: z,
                width_m: 2.0 * s.half_width_m(z),
                weight_above_n: wa,
                walls_above_n: walls_above,
                pv_dem_pa: (wa - walls_above) / area,
                pv_hydrostatic_pa: (gamma * (z_eq - z)).max(0.0),
            });
            if z >= s.vertical_top_m() - 1e-9 {
                break;
            }
        }
        let area0 = s.area_m2(0.0);
        let tr = w.rayleigh_time_s().unwrap_or(f64::NAN);
        Ok(FullHopperResult {
            particles: w.sphere_count(),
            mass_kg: weight / G,
            radius_m: s.radius_m,
            time_step_s: w.time_step_s(),
            time_step_fraction: w.time_step_s() / tr,
            simulated_s: w.time_s(),
            wall_time_s: 0.0,
            ke_ratio: self.ke_ratio(),
            weight_n: weight,
            floor_n: floor,
            walls_n: side_walls + end_walls,
            side_walls_n: side_walls,
            end_walls_n: end_walls,
            residual_n: weight - side_walls - end_walls - floor,
            outlet_area_m2: area0,
            pvod_pa: floor / area0,
            bulk_weight_n_m3: gamma,
            equivalent_level_m: z_eq,
            profile,
            bands,
            lost_kg: w.contact_stats().lost_mass_kg,
        })
    }

    /// Checkpoint: meta (spec, layout, result) + world.
    pub fn save(&self, result: &FullHopperResult) -> Result<Vec<u8>, FeederDemError> {
        let meta = serde_json::to_vec(&(&self.spec, &self.layout, result))
            .map_err(|e| FeederDemError::Checkpoint(e.to_string()))?;
        let mut out = (meta.len() as u64).to_le_bytes().to_vec();
        out.extend_from_slice(&meta);
        out.extend_from_slice(&self.world.save_checkpoint()?);
        Ok(out)
    }

    /// Restores a checkpoint written by [`FullHopper::save`].
    pub fn load(bytes: &[u8], threads: usize) -> Result<(Self, FullHopperResult), FeederDemError> {
        let bad = |m: &str| FeederDemError::Checkpoint(m.to_string());
        if bytes.len() < 8 {
            return Err(bad("truncated full-hopper checkpoint"));
        }
        let n = u64::from_le_bytes(bytes[..8].try_into().map_err(|_| bad("truncated"))?) as usize;
        if bytes.len() < 8 + n {
            return Err(bad("truncated full-hopper checkpoint"));
        }
        let (spec, layout, result): (FullHopperSpec, FullHopperLayout, FullHopperResult) =
            serde_json::from_slice(&bytes[8..8 + n]).map_err(|e| bad(&e.to_string()))?;
        let mut world = World::load_checkpoint(&bytes[8 + n..])?;
        world.set_num_threads(threads)?;
        Ok((
            Self {
                world,
                spec,
                layout,
            },
            result,
        ))
    }

    /// All wall meshes merged (VTK of the geometry).
    pub fn walls_mesh(&self) -> Result<TriMesh, FeederDemError> {
        let mut out: Option<TriMesh> = None;
        for b in &self.layout.bands {
            for w in b.side.iter().chain(std::iter::once(&b.end)) {
                if let dem::WallShape::Mesh(m) = self.world.wall_shape(*w)? {
                    match &mut out {
                        Some(o) => o.append(m),
                        None => out = Some(m.clone()),
                    }
                }
            }
        }
        out.ok_or_else(|| FeederDemError::Invalid("full hopper without walls".into()))
    }
}

/// Cache key of a settled full hopper (threads excluded).
pub fn cache_key(spec: &FullHopperSpec) -> u64 {
    let mut s = spec.clone();
    s.threads = 0;
    fnv1a(
        format!(
            "{}|fh{FULL_HOPPER_REVISION}|{s:?}",
            env!("CARGO_PKG_VERSION")
        )
        .replace(", particle_density_kg_m3: None", "")
        .replace(", cohesion_energy_density_j_m3: 0.0", "")
        .as_bytes(),
    )
}

/// Runs (or loads from the checkpoint in `dir`) the settled full hopper. Returns the model
/// (`None` when only the cached result was read and `need_world` is false), the result and
/// whether it came from the cache.
pub fn run_or_load(
    spec: &FullHopperSpec,
    dir: &Path,
    use_cache: bool,
    need_world: bool,
    bar: Option<&ProgressBar>,
) -> Result<(Option<FullHopper>, FullHopperResult, bool), FeederDemError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let key = cache_key(spec);
    let ckpt = dir.join(format!("full-hopper-{key:016x}.ckpt"));
    let json = dir.join(format!("full-hopper-{key:016x}.json"));
    if use_cache {
        if !need_world
            && let Ok(text) = std::fs::read_to_string(&json)
            && let Ok(r) = serde_json::from_str::<FullHopperResult>(&text)
        {
            return Ok((None, r, true));
        }
        if let Ok(bytes) = std::fs::read(&ckpt)
            && let Ok((m, r)) = FullHopper::load(&bytes, spec.threads)
            && cache_key(&m.spec) == key
        {
            return Ok((Some(m), r, true));
        }
    }
    let mut m = FullHopper::new(spec)?;
    let r = m.settle_and_measure(bar)?;
    std::fs::write(&ckpt, m.save(&r)?).map_err(|e| io_err(&ckpt, e))?;
    let text =
        serde_json::to_string_pretty(&r).map_err(|e| FeederDemError::Checkpoint(e.to_string()))?;
    std::fs::write(&json, text).map_err(|e| io_err(&json, e))?;
    Ok((Some(m), r, false))
}

/// Default folder of the full-hopper run of a scenario: `out/dem-<stem>/full-hopper`.
pub fn default_dir(s: &Scenario) -> PathBuf {
    let stem = match &s.origin {
        feeder_model::scenario::Origin::File(p) => {
            p.file_stem().map(|x| x.to_string_lossy().to_string())
        }
        feeder_model::scenario::Origin::Builtin(b) => Path::new(b)
            .file_stem()
            .map(|x| x.to_string_lossy().to_string()),
    }
    .unwrap_or_else(|| "cv014".into());
    PathBuf::from(format!("out/dem-{stem}/full-hopper"))
}

/// The measured outlet pressure for `overburden = "full-hopper"`: the default full hopper
/// of the scenario (R [`DEFAULT_RADIUS_M`], steel walls) from its cache in
/// [`default_dir`], run first when there is none (a few minutes on 2 cores) \[Pa\].
pub fn outlet_pressure_for(s: &Scenario, settings: &DemSettings) -> Result<f64, FeederDemError> {
    let spec = FullHopperSpec::from_scenario(s, settings, DEFAULT_RADIUS_M)?;
    let dir = default_dir(s);
    let cached = dir
        .join(format!("full-hopper-{:016x}.json", cache_key(&spec)))
        .exists();
    if !cached {
        eprintln!(
            "overburden = \"full-hopper\": running the coarse full-hopper DEM first (cached in {})",
            dir.display()
        );
    }
    let (_, r, _) = run_or_load(&spec, &dir, true, false, None)?;
    Ok(r.pvod_pa)
}

/// One row of `full_hopper.csv`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CompareRow {
    /// Height above the outlet \[m\].
    pub z_m: f64,
    /// Interior width \[m\].
    pub width_m: f64,
    /// DEM pv \[kPa\].
    pub pv_dem_kpa: f64,
    /// Roberts flow pv \[kPa\].
    pub pv_roberts_flow_kpa: f64,
    /// Filling-state balance (K = Kj, kFm = 1) \[kPa\].
    pub pv_filling_kj_kpa: f64,
    /// Hydrostatic at the DEM bulk weight \[kPa\].
    pub pv_hydrostatic_kpa: f64,
    /// Weight above z \[kN\].
    pub weight_above_kn: f64,
    /// Wall support above z \[kN\].
    pub walls_above_kn: f64,
}

/// The DEM profile beside the analytic laws.
pub fn compare(
    r: &FullHopperResult,
    spec: &FullHopperSpec,
    laws: &AnalyticLaws,
) -> Vec<CompareRow> {
    r.profile
        .iter()
        .map(|p| {
            let (flow, fill) = laws.at(spec, p.z_m);
            CompareRow {
                z_m: p.z_m,
                width_m: p.width_m,
                pv_dem_kpa: p.pv_dem_pa / 1e3,
                pv_roberts_flow_kpa: flow / 1e3,
                pv_filling_kj_kpa: fill.unwrap_or(f64::NAN) / 1e3,
                pv_hydrostatic_kpa: p.pv_hydrostatic_pa / 1e3,
                weight_above_kn: p.weight_above_n / 1e3,
                walls_above_kn: p.walls_above_n / 1e3,
            }
        })
        .collect()
}

fn pct(a: f64, b: f64) -> String {
    format!("{:+.1} %", 100.0 * (a - b) / b)
}

/// Writes the summary table (DEM against Roberts flow, the filling-state balance and the
/// hydrostatic head) at the outlet and at the slice-lid level.
pub fn print_report(
    r: &FullHopperResult,
    spec: &FullHopperSpec,
    laws: &AnalyticLaws,
    lid_z_m: f64,
    cached: bool,
    out: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    writeln!(
        out,
        "Full-hopper DEM (coarse, at rest): Lh {:.2} m, outlet {:.3} m, α {:.1}°, wedge {:.2} m to D {:.2} m, \
         vertical {:.2} m, heap {:.1}°; side walls {:?}, end walls {:?}",
        spec.length_m,
        spec.outlet_width_m,
        spec.half_angle_rad.to_degrees(),
        spec.wedge_height_m,
        spec.top_width_m(),
        spec.vertical_height_m,
        spec.surcharge_angle_rad.to_degrees(),
        spec.side_walls,
        spec.end_walls
    )?;
    writeln!(
        out,
        "  {} spheres R {:.3} m (±{:.0} %), {:.1} t; Δt {:.3e} s ({:.0} % of T_R); {:.2} s simulated, \
         wall {:.0} s{}; KE/(N·m·g·r) {:.1e}",
        r.particles,
        spec.radius_m,
        100.0 * spec.radius_spread,
        r.mass_kg / 1e3,
        r.time_step_s,
        100.0 * r.time_step_fraction,
        r.simulated_s,
        r.wall_time_s,
        if cached { " (from checkpoint)" } else { "" },
        r.ke_ratio
    )?;
    writeln!(
        out,
        "  balance: weight {:.1} kN = walls {:.1} (sides {:.1}, ends {:.1}) + floor {:.1} + residual {:.2} kN ({:+.2} %)",
        r.weight_n / 1e3,
        r.walls_n / 1e3,
        r.side_walls_n / 1e3,
        r.end_walls_n / 1e3,
        r.floor_n / 1e3,
        r.residual_n / 1e3,
        100.0 * r.residual_n / r.weight_n
    )?;
    writeln!(
        out,
        "  DEM bulk weight γ {:.0} N/m³ (Roberts γ {:.0}: {}); equivalent level {:.2} m above the outlet",
        r.bulk_weight_n_m3,
        laws.gamma_n_m3,
        pct(r.bulk_weight_n_m3, laws.gamma_n_m3),
        r.equivalent_level_m
    )?;
    writeln!(
        out,
        "  {:<38} {:>9} {:>12} {:>8} {:>12} {:>8} {:>11}",
        "quantity", "DEM", "Roberts flow", "diff", "filling Kj", "diff", "hydrostatic"
    )?;
    let row = |out: &mut dyn std::io::Write, name: &str, z: f64, dem: f64, scale: f64| {
        let (fl, fi) = laws.at(spec, z);
        let hyd = r.at(z).map(|p| p.pv_hydrostatic_pa).unwrap_or(f64::NAN);
        let fi = fi.unwrap_or(f64::NAN);
        writeln!(
            out,
            "  {name:<38} {:>9.2} {:>12.2} {:>8} {:>12.2} {:>8} {:>11.2}",
            dem * scale,
            fl * scale,
            pct(dem, fl),
            fi * scale,
            pct(dem, fi),
            hyd * scale
        )
    };
    row(out, "pvod at the outlet, floor [kPa]", 0.0, r.pvod_pa, 1e-3)?;
    if let Some(p) = r.at(lid_z_m) {
        row(
            out,
            &format!("pv at the slice lid, z {:.2} m [kPa]", p.z_m),
            p.z_m,
            p.pv_dem_pa,
            1e-3,
        )?;
    }
    let a = r.outlet_area_m2;
    let (fl, fi) = laws.at(spec, 0.0);
    writeln!(
        out,
        "  Vf [kN]: DEM {:.1}, Roberts flow {:.1} ({}), filling Kj {:.1} ({}); seed Method 2 (BF {:.3} m): pvod {:.2} kPa, Vf {:.1} kN",
        r.floor_n / 1e3,
        fl * a / 1e3,
        pct(r.floor_n, fl * a),
        fi.unwrap_or(f64::NAN) * a / 1e3,
        pct(r.floor_n, fi.unwrap_or(f64::NAN) * a),
        laws.method2_bf_m,
        laws.method2_pvod_pa / 1e3,
        laws.method2_vf_n / 1e3
    )?;
    let gr = r.bulk_weight_n_m3 / laws.gamma_n_m3;
    let fi = fi.unwrap_or(f64::NAN);
    writeln!(
        out,
        "  at the DEM's bulk weight (pv ∝ γ): Roberts flow pvod {:.2} kPa (DEM {}), filling Kj {:.2} kPa (DEM {})",
        fl * gr / 1e3,
        pct(r.pvod_pa, fl * gr),
        fi * gr / 1e3,
        pct(r.pvod_pa, fi * gr)
    )?;
    Ok(())
}

/// PNG: pv(z) of the DEM beside the analytic laws.
pub fn plot(path: &Path, rows: &[CompareRow], title: &str) -> Result<(), FeederDemError> {
    use plotters::prelude::*;
    let e = |m: String| io_err(path, m);
    let zmax = rows.iter().map(|r| r.z_m).fold(1.0, f64::max) * 1.05;
    let pmax = rows
        .iter()
        .flat_map(|r| {
            [
                r.pv_dem_kpa,
                r.pv_roberts_flow_kpa,
                r.pv_filling_kj_kpa,
                r.pv_hydrostatic_kpa,
            ]
        })
        .filter(|x| x.is_finite())
        .fold(1.0, f64::max)
        * 1.1;
    let root = BitMapBackend::new(path, (1000, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
    let mut c = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..pmax, 0.0..zmax)
        .map_err(|x| e(x.to_string()))?;
    c.configure_mesh()
        .x_desc("mean vertical stress pv [kPa]")
        .y_desc("height above the outlet z [m]")
        .draw()
        .map_err(|x| e(x.to_string()))?;
    type Column = fn(&CompareRow) -> f64;
    let series: [(&str, RGBColor, Column); 4] = [
        ("DEM: (W above − walls above)/A", BLUE, |r| r.pv_dem_kpa),
        ("Roberts / AS 3774 flow (seed Method 2)", RED, |r| {
            r.pv_roberts_flow_kpa
        }),
        ("filling: wedge balance K = Kj, kFm = 1", MAGENTA, |r| {
            r.pv_filling_kj_kpa
        }),
        ("hydrostatic γ_DEM·(z_eq − z)", BLACK, |r| {
            r.pv_hydrostatic_kpa
        }),
    ];
    for (label, color, f) in series {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| (f(r), r.z_m))
            .filter(|p| p.0.is_finite())
            .collect();
        c.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(|x| e(x.to_string()))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        if label.starts_with("DEM") {
            c.draw_series(pts.iter().map(|p| Circle::new(*p, 3, color.filled())))
                .map_err(|x| e(x.to_string()))?;
        }
    }
    c.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|x| e(x.to_string()))?;
    root.present().map_err(|x| e(x.to_string()))?;
    Ok(())
}

/// Options of `feeder dem SCENARIO --full-hopper`.
#[derive(Debug, Clone)]
pub struct FullHopperOptions {
    /// Output folder (default [`default_dir`]).
    pub out_dir: Option<PathBuf>,
    /// Sphere radius \[m\].
    pub radius_m: f64,
    /// End walls (steel as the slice, or frictionless = Roberts' plane flow).
    pub end_walls: WallFriction,
    /// Seed of the fill ([`FullHopperSpec::seed`]).
    pub seed: u64,
    /// Threads (0: the scenario's).
    pub threads: usize,
    /// Reuse the checkpoint.
    pub use_cache: bool,
    /// Write the VTK of the settled hopper.
    pub write_vtk: bool,
    /// Progress bar.
    pub progress: bool,
}

impl Default for FullHopperOptions {
    fn default() -> Self {
        Self {
            out_dir: None,
            radius_m: DEFAULT_RADIUS_M,
            end_walls: WallFriction::Steel,
            seed: 0,
            threads: 0,
            use_cache: true,
            write_vtk: true,
            progress: true,
        }
    }
}

/// `feeder dem SCENARIO --full-hopper`: runs (or loads) the settled full hopper, prints the
/// comparison and writes `full_hopper.csv`, `full_hopper.png`, `full_hopper.json`, the
/// VTK of the particles and walls. Returns the result and the files.
pub fn run_cli(
    s: &Scenario,
    opts: &FullHopperOptions,
    out: &mut dyn std::io::Write,
) -> Result<(FullHopperResult, Vec<PathBuf>), FeederDemError> {
    let mut settings = DemSettings::from_scenario(s)?;
    if opts.threads > 0 {
        settings.threads = opts.threads;
    }
    let mut spec = FullHopperSpec::from_scenario(s, &settings, opts.radius_m)?;
    spec.end_walls = opts.end_walls;
    spec.seed = opts.seed;
    let laws = AnalyticLaws::from_scenario(s)?;
    let dir = opts.out_dir.clone().unwrap_or_else(|| default_dir(s));
    let bar = if opts.progress {
        let t = spec.round_time_s * (spec.top_up_rounds + 1) as f64
            + spec.settle_max_s
            + spec.average_s;
        let b = ProgressBar::new((t * 1e3) as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] sim {pos:>6}/{len} ms  ETA {eta} (upper bound)  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        Some(b)
    } else {
        None
    };
    let (m, r, cached) = run_or_load(&spec, &dir, opts.use_cache, opts.write_vtk, bar.as_ref())?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let mut files = vec![];
    let rows = compare(&r, &spec, &laws);
    let csv_path = dir.join("full_hopper.csv");
    {
        let mut w = csv::Writer::from_path(&csv_path).map_err(|e| io_err(&csv_path, e))?;
        for row in &rows {
            w.serialize(row).map_err(|e| io_err(&csv_path, e))?;
        }
        w.flush().map_err(|e| io_err(&csv_path, e))?;
    }
    files.push(csv_path);
    let png = dir.join("full_hopper.png");
    plot(
        &png,
        &rows,
        &format!(
            "{}: vertical stress in the full hopper at rest (DEM, {} spheres R {:.2} m)",
            s.meta.name, r.particles, spec.radius_m
        ),
    )?;
    files.push(png);
    let json = dir.join("full_hopper.json");
    let text = serde_json::to_string_pretty(&(&spec, &laws, &r)).map_err(|e| io_err(&json, e))?;
    std::fs::write(&json, text).map_err(|e| io_err(&json, e))?;
    files.push(json);
    if opts.write_vtk
        && let Some(m) = &m
    {
        let p = dir.join("full_hopper_particles.vtk");
        std::fs::write(&p, super::output::particles_vtk(&m.world)).map_err(|e| io_err(&p, e))?;
        files.push(p);
        let g = dir.join("full_hopper_walls.vtk");
        std::fs::write(
            &g,
            super::output::mesh_vtk(&m.walls_mesh()?, "full hopper walls"),
        )
        .map_err(|e| io_err(&g, e))?;
        files.push(g);
    }
    print_report(&r, &spec, &laws, settings.slice_height_m, cached, out)
        .map_err(|e| io_err(Path::new("stdout"), e))?;
    for f in &files {
        writeln!(out, "  wrote {}", f.display()).map_err(|e| io_err(Path::new("stdout"), e))?;
    }
    Ok((r, files))
}
