//! The calibrated coal of the peer comparisons: particle density, shear modulus, radius band
//! and time-step fraction of `models/cv014.toml`, friction of `models/dem_calibration.toml`,
//! restitution and Poisson ratios of the feeder DEM's materials, and the contact law both
//! engines share (LIGGGHTS 3.8's `hertz tangential history rolling_friction cdt`).

use dem::{ContactModel, Material, RollingModel, RollingRadius};

/// The calibration file and the scenario the particles come from.
pub const CALIBRATION: &str = include_str!("../../../../models/dem_calibration.toml");
pub const SCENARIO: &str = include_str!("../../../../models/cv014.toml");

/// Coal–coal, coal–steel and coal–rubber restitution of the feeder DEM's materials (seed
/// Tables 14–15, [`dem::MaterialTable::seed_library`]).
pub const E_COAL_COAL: f64 = 0.6;
pub const E_COAL_STEEL: f64 = 0.22;
pub const E_COAL_RUBBER: f64 = 0.27;
/// Coal Poisson ratio of the seed's library (`Material::coal_optimised`).
pub const NU_COAL: f64 = 0.2;

/// A number of a TOML table at a key path.
pub fn toml_f64(t: &toml::Table, path: &[&str]) -> f64 {
    let mut v = t.get(path[0]).unwrap_or_else(|| panic!("{path:?}"));
    for k in &path[1..] {
        v = v.get(k).unwrap_or_else(|| panic!("{path:?}"));
    }
    v.as_float()
        .or_else(|| v.as_integer().map(|i| i as f64))
        .unwrap_or_else(|| panic!("{path:?} is not a number"))
}

/// The calibrated coal.
#[derive(Debug, Clone, Copy)]
pub struct Coal {
    pub mu_s_coal_coal: f64,
    pub mu_s_coal_steel: f64,
    pub mu_s_coal_rubber: f64,
    pub mu_r: f64,
    pub g_pa: f64,
    pub rho_kg_m3: f64,
    /// The scenario's fine radius band \[m\].
    pub r_min: f64,
    pub r_max: f64,
    /// Δt as a fraction of the smallest sphere's Rayleigh time.
    pub time_step_fraction: f64,
}

impl Coal {
    /// From the shipped calibration and scenario.
    pub fn calibrated() -> Self {
        let cal: toml::Table = CALIBRATION.parse().expect("models/dem_calibration.toml");
        let sc: toml::Table = SCENARIO.parse().expect("models/cv014.toml");
        let r_max = toml_f64(&sc, &["dem", "fine_radius_m"]);
        Self {
            mu_s_coal_coal: toml_f64(&cal, &["mu_s_coal_coal"]),
            mu_s_coal_steel: toml_f64(&cal, &["mu_s_coal_steel"]),
            mu_s_coal_rubber: toml_f64(&cal, &["mu_s_coal_rubber"]),
            mu_r: toml_f64(&cal, &["mu_r"]),
            g_pa: toml_f64(&sc, &["dem", "coal_shear_modulus_pa"]),
            rho_kg_m3: toml_f64(&sc, &["dem", "particle_density_kg_m3"]),
            r_min: r_max * (1.0 - toml_f64(&sc, &["dem", "radius_spread"])),
            r_max,
            time_step_fraction: toml_f64(&sc, &["dem", "time_step_fraction"]),
        }
    }

    /// The coal material.
    pub fn material(&self) -> Material {
        Material::new("coal", NU_COAL, self.g_pa, self.rho_kg_m3)
    }

    /// The feeder DEM's time step for spheres of radius `r_min` \[s\].
    pub fn time_step_s(&self, r_min: f64) -> f64 {
        self.time_step_fraction * self.material().rayleigh_time_s(r_min)
    }
}

/// LIGGGHTS 3.8's `hertz tangential history rolling_friction cdt` in this engine (R* in the
/// rolling torque, no no-reversal limit).
pub fn peer_law() -> ContactModel {
    ContactModel {
        rolling: RollingModel::ConstantTorqueUnlimited,
        rolling_radius: RollingRadius::Effective,
        ..ContactModel::default()
    }
}
