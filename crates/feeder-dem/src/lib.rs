//! The belt feeder in DEM: parametric geometry from the scenario, fill and
//! overburden, the start-up run (`feeder dem SCENARIO`), calibration of the friction
//! coefficients to the site shear force (`feeder calibrate`), and the load surrogate.
//!
//! Data flow: [`Scenario`] (`[outlet]`, `[hopper]`, `[dem]`) → [`DemSettings`] →
//! [`geometry::generate`] → [`FeederDem`] (a `dem::World`) → [`run::run_startup`] (CSV, PNG,
//! VTK) / [`calibrate`].
//!
//! For the co-simulation the model is stepped from outside:
//! [`FeederDem::set_belt_speed`] with the drive's belt speed, [`FeederDem::advance`] for one
//! macro step, [`FeederDem::take_sample`] for the averaged shear force.
#![warn(missing_docs)]

pub mod calibrate;
pub mod cli;
pub mod config;
pub mod fine_shape;
pub mod full_hopper;
pub mod geometry;
pub mod lab;
pub mod model;
pub mod output;
pub mod run;
pub mod section;
pub mod surrogate;

use std::path::{Path, PathBuf};

pub use config::{DemSettings, DemTable, Friction, Overburden};
pub use geometry::{FeederGeometry, Part};
pub use model::{FeederDem, FineShape, RobertsPressure, Sample};

use feeder_model::calc::{self, Variant};
use feeder_model::scenario::{Origin, Scenario};

/// Errors of the feeder DEM commands.
#[derive(Debug, thiserror::Error)]
pub enum FeederDemError {
    /// DEM engine error.
    #[error("dem: {0}")]
    Dem(#[from] dem::Error),
    /// Scenario problem.
    #[error(transparent)]
    Scenario(#[from] feeder_model::scenario::ScenarioError),
    /// Analytic calculation problem.
    #[error(transparent)]
    Calc(#[from] feeder_model::calc::CalcError),
    /// File output/input.
    #[error("{file}: {message}")]
    Io {
        /// File.
        file: String,
        /// Message.
        message: String,
    },
    /// Checkpoint problem.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// Calibration file problem.
    #[error("calibration file {file}: {message}")]
    Calibration {
        /// File.
        file: String,
        /// Message.
        message: String,
    },
    /// A bad option value (the message names it).
    #[error("{0}")]
    Invalid(String),
}

pub(crate) fn io_err(file: &Path, e: impl std::fmt::Display) -> FeederDemError {
    FeederDemError::Io {
        file: file.display().to_string(),
        message: e.to_string(),
    }
}

/// The seed's "optimised" coal shear modulus (reference-data §6, Tables 12–13) \[Pa\].
pub const COAL_G_OPTIMISED_PA: f64 = 1e6;

/// Coal particle (solid) density of the data sheet, reference-data §6 Table 12 \[kg/m³\] (the
/// default of `[dem] particle_density_kg_m3`; `dem::Material::coal_optimised`'s value).
pub const COAL_PARTICLE_DENSITY_KG_M3: f64 = 1357.0;

/// Coal particle density used \[kg/m³\]: the stated `[dem] particle_density_kg_m3`, else the
/// data sheet's [`COAL_PARTICLE_DENSITY_KG_M3`] (every model that takes the option).
pub fn coal_density_kg_m3(stated: Option<f64>) -> f64 {
    stated.unwrap_or(COAL_PARTICLE_DENSITY_KG_M3)
}

/// Default calibration file name (in `models/`, next to the scenario).
pub const CALIBRATION_FILE: &str = "dem_calibration.toml";

/// The calibration file a scenario names (`[dem] calibration_file`, relative to the
/// scenario; absent: [`CALIBRATION_FILE`]); `None` when it names none (`""`).
pub fn calibration_path(s: &Scenario) -> Option<PathBuf> {
    let name = s
        .dem
        .as_ref()
        .and_then(|d| d.calibration_file.clone())
        .unwrap_or_else(|| CALIBRATION_FILE.into());
    (!name.is_empty()).then(|| scenario_relative(s, &name))
}

/// Resolves a file named in a scenario: next to the scenario file, or in `models/` for a
/// built-in scenario.
pub fn scenario_relative(s: &Scenario, name: &str) -> PathBuf {
    match &s.origin {
        Origin::File(p) => p.parent().unwrap_or_else(|| Path::new("")).join(name),
        Origin::Builtin(b) => Path::new(b)
            .parent()
            .unwrap_or_else(|| Path::new(""))
            .join(name),
    }
}

impl DemSettings {
    /// Resolves the `[dem]` table of a scenario with the defaults, the outlet dimensions and
    /// (if the calibration file exists) the calibrated friction coefficients, and the
    /// calibrated particle density when the file has one (`--match-stream-density`).
    pub fn from_scenario(s: &Scenario) -> Result<Self, FeederDemError> {
        let d = s.dem.clone().unwrap_or_default();
        let fidelity = d.fidelity.clone().unwrap_or_else(|| "standard".into());
        let high = fidelity == "high";
        let o = &s.outlet;
        let mut friction = Friction {
            mu_s_coal_coal: d
                .mu_s_coal_coal
                .unwrap_or(Friction::default().mu_s_coal_coal),
            mu_s_coal_steel: d
                .mu_s_coal_steel
                .unwrap_or(Friction::default().mu_s_coal_steel),
            mu_s_coal_rubber: d
                .mu_s_coal_rubber
                .unwrap_or(Friction::default().mu_s_coal_rubber),
            mu_r: d.mu_r.unwrap_or(Friction::default().mu_r),
        };
        let mut friction_source = format!("scenario {} [dem] (or defaults)", s.file());
        let mut particle_density = d.particle_density_kg_m3;
        if let Some(p) = calibration_path(s) {
            if p.exists() {
                let (f, rho) = calibrate::read_calibration_values(&p)?;
                friction = f;
                friction_source = format!("calibration {}", p.display());
                // ρp fitted with the friction (`feeder calibrate --match-stream-density`)
                if let Some(r) = rho {
                    particle_density = Some(r);
                    friction_source.push_str(&format!(" (with its ρp {r:.1} kg/m³)"));
                }
            }
        }
        let fine = d.fine_radius_m.unwrap_or(if high { 0.04 } else { 0.05 });
        let coarse = d
            .coarse_radius_m
            .unwrap_or(if high { 0.06 } else { 0.08 })
            .max(fine);
        Ok(Self {
            fidelity,
            hopper_length_m: d
                .hopper_length_m
                .or(s.hopper.as_ref().map(|h| h.length_m))
                .unwrap_or(8.72),
            half_angle_rad: d
                .half_angle_deg
                .map(f64::to_radians)
                .or(s.hopper.as_ref().map(|h| h.half_angle_rad))
                .unwrap_or(30f64.to_radians()),
            belt_length_m: d
                .belt_length_m
                .or(s.feeder.as_ref().map(|f| f.length_m))
                .unwrap_or(16.0),
            belt_width_m: d
                .belt_width_m
                .or(s.feeder.as_ref().map(|f| f.belt_width_m))
                .unwrap_or(2.5),
            tail_clearance_m: d.tail_clearance_m.unwrap_or(1.0),
            outlet_width_m: o.outlet_width_m,
            skirt_width_m: o.skirt_width_m,
            front_height_m: o.front_height_m,
            side_height_m: o.side_height_m,
            unmodified_side_height_m: d.unmodified_side_height_m.unwrap_or(o.side_height_m),
            modification_length_m: d.modification_length_m.unwrap_or(0.0),
            downstream_skirt_height_m: d
                .downstream_skirt_height_m
                .unwrap_or(o.front_height_m + 0.3),
            discharge_distance_m: d.discharge_distance_m.unwrap_or(2.0),
            slice_height_m: d.slice_height_m.unwrap_or(if high { 1.5 } else { 1.0 }),
            fine_layer_m: d.fine_layer_m.unwrap_or(0.3),
            fine_radius_m: fine,
            coarse_radius_m: coarse,
            radius_spread: d.radius_spread.unwrap_or(0.1),
            overburden: d
                .overburden
                .as_deref()
                .and_then(config::parse_overburden)
                .unwrap_or(Overburden::Roberts),
            overburden_factor: d.overburden_factor.unwrap_or(1.0),
            overburden_at_outlet: d.overburden_at.as_deref() == Some("outlet"),
            fine_shape: d
                .fine_particles
                .as_deref()
                .and_then(model::FineShape::from_key)
                .unwrap_or_default(),
            time_step_fraction: d
                .time_step_fraction
                .unwrap_or(if high { 0.10 } else { 0.15 }),
            coal_shear_modulus_pa: d.coal_shear_modulus_pa.unwrap_or(COAL_G_OPTIMISED_PA),
            fill_time_s: d.fill_time_s.unwrap_or(10.0),
            ramp_time_s: d.ramp_time_s.unwrap_or(4.0),
            steady_time_s: d.steady_time_s.unwrap_or(6.0),
            belt_speed_m_s: o.belt_speed_m_s,
            friction,
            friction_source,
            vtk_interval_s: d.vtk_interval_s.unwrap_or(0.5),
            sample_interval_s: d.sample_interval_s.unwrap_or(0.01),
            threads: d.threads.unwrap_or(2),
            fill_seed: d.fill_seed.unwrap_or(config::DEFAULT_FILL_SEED),
            resupply: d.resupply.unwrap_or(false),
            particle_density_kg_m3: particle_density,
            cohesion_energy_density_j_m3: d.cohesion_energy_density_j_m3.unwrap_or(0.0),
            fill_top_up: d.fill_top_up.unwrap_or(false),
            overburden_width_m: d.overburden_width_m,
        })
    }
}

/// The Roberts / AS 3774 pressure law for the overburden of a scenario: Method 2 on the
/// scenario's `[hopper]` (CV404 has none: the CV013/CV014 design hopper of seed 8.2 with
/// its own outlet width, an assumption stated in `models/cv404.toml`).
pub fn overburden_law(
    s: &Scenario,
    settings: &DemSettings,
) -> Result<Option<(RobertsPressure, calc::Method2)>, FeederDemError> {
    let variant = match settings.overburden {
        Overburden::None => return Ok(None),
        Overburden::Roberts | Overburden::FullHopper => Variant::Corrected,
        Overburden::RobertsSeedLiteral => Variant::SeedLiteral,
    };
    let hopper = full_hopper::scenario_hopper(s)?;
    let theta = s.feeder.as_ref().map(|f| f.inclination_rad).unwrap_or(0.0);
    let m2 = calc::method2(&hopper, &s.material, theta, variant)?;
    let mut law = RobertsPressure::from_method2(&m2, &hopper, s.material.specific_weight_n_m3);
    if settings.overburden == Overburden::FullHopper {
        // same shape, scaled so pv at the outlet width is the DEM's pvod: the outlet servo
        // target pv(wo)·wo·Lh becomes the floor force of the full-hopper DEM at rest
        let pv_dem = full_hopper::outlet_pressure_for(s, settings)?;
        law.kfm *= pv_dem / law.pressure_pa(settings.outlet_width_m);
    }
    Ok(Some((law, m2)))
}

/// FNV-1a 64-bit hash (stable across Rust versions; keys the fill checkpoint).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod test_support {
    /// Runs the test from the workspace root, as the `feeder` command runs from a checkout: a
    /// built-in scenario names its drive and calibration files relative to it
    /// (`models/…`). Every test that reads them calls this first; they all set the same
    /// directory, so the order they run in does not matter.
    pub fn workspace_cwd() {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
            std::env::set_current_dir(root).expect("workspace root");
        });
    }
}
