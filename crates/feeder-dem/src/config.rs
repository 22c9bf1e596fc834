//! The `[dem]` table of a scenario file and the fidelity presets.
//!
//! Every key is optional; a missing key takes the documented default below. The shipped
//! scenarios write every key with a comment saying where its value comes from (most are
//! assumptions: no CAD of the hopper exists, reference-data §1, §2, §5 give only the main dimensions).

use serde::{Deserialize, Serialize};

pub use feeder_model::dem_table::{
    DemKeyError, DemTable, FRICTION_KEYS, Overburden, held_flags, parse_overburden,
};

/// Fully resolved DEM settings (SI, radians).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DemSettings {
    /// Preset name.
    pub fidelity: String,
    /// Lh \[m\].
    pub hopper_length_m: f64,
    /// α \[rad\].
    pub half_angle_rad: f64,
    /// Belt length \[m\].
    pub belt_length_m: f64,
    /// Belt width \[m\].
    pub belt_width_m: f64,
    /// Tail clearance \[m\].
    pub tail_clearance_m: f64,
    /// Hopper outlet width inside liners \[m\].
    pub outlet_width_m: f64,
    /// Skirt width inside liners \[m\].
    pub skirt_width_m: f64,
    /// Front gate height above the belt \[m\].
    pub front_height_m: f64,
    /// Side height in the modified zone (or everywhere without modification) \[m\].
    pub side_height_m: f64,
    /// Side height outside the modified zone \[m\].
    pub unmodified_side_height_m: f64,
    /// Modified zone length \[m\].
    pub modification_length_m: f64,
    /// Downstream skirt height \[m\].
    pub downstream_skirt_height_m: f64,
    /// Gate → discharge plane \[m\].
    pub discharge_distance_m: f64,
    /// Slice height above the outlet \[m\].
    pub slice_height_m: f64,
    /// Fine layer thickness \[m\].
    pub fine_layer_m: f64,
    /// Fine radius \[m\].
    pub fine_radius_m: f64,
    /// Coarse radius \[m\].
    pub coarse_radius_m: f64,
    /// Radius spread (±fraction).
    pub radius_spread: f64,
    /// Overburden boundary.
    pub overburden: Overburden,
    /// Overburden multiplier.
    pub overburden_factor: f64,
    /// Overburden servoed to give pv(wo)·wo·Lh × factor through the outlet plane.
    pub overburden_at_outlet: bool,
    /// Shape of the fine layer's particles (spheres or one of the clumps).
    pub fine_shape: super::fine_shape::FineShape,
    /// Δt / T_R.
    pub time_step_fraction: f64,
    /// Coal shear modulus \[Pa\].
    pub coal_shear_modulus_pa: f64,
    /// Fill time \[s\].
    pub fill_time_s: f64,
    /// Ramp time \[s\].
    pub ramp_time_s: f64,
    /// Steady time \[s\].
    pub steady_time_s: f64,
    /// Full belt speed \[m/s\].
    pub belt_speed_m_s: f64,
    /// Friction values.
    pub friction: Friction,
    /// Where the friction values come from.
    pub friction_source: String,
    /// VTK interval \[s\].
    pub vtk_interval_s: f64,
    /// Sample interval \[s\].
    pub sample_interval_s: f64,
    /// Threads.
    pub threads: usize,
    /// Seed of the fill's lattice jitter and radii.
    pub fill_seed: u64,
    /// Resupply the slice from above during the belt run (`[dem] resupply`). Not serialised
    /// when off, so the calibration fingerprints of runs without it stay as they were.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub resupply: bool,
    /// Stated coal particle density ρp (`[dem] particle_density_kg_m3`) \[kg/m³\]; `None`:
    /// the data sheet's [`super::COAL_PARTICLE_DENSITY_KG_M3`]. Not serialised when `None`
    /// (and left out of the fill key), so the fingerprints and cached fills of runs without
    /// it stay as they were.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub particle_density_kg_m3: Option<f64>,
    /// Coal–coal linear cohesion k \[J/m³\] (`[dem] cohesion_energy_density_j_m3`; 0 = none).
    /// Not serialised when 0 (and left out of the fill key), so the fingerprints and cached
    /// fills of cohesionless runs stay as they were.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub cohesion_energy_density_j_m3: f64,
    /// Top the slice up to the lids' starting height in the first half of the fill
    /// (`[dem] fill_top_up`). Not serialised when off (and left out of the fill key), so the
    /// fingerprints and cached fills of runs without it stay as they were.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub fill_top_up: bool,
    /// Width of the outlet servo's load \[m\] (`[dem] overburden_width_m`; `None`: the
    /// outlet width). Not serialised when `None` (and left out of the fill key), so the
    /// fingerprints and cached fills of runs without it stay as they were.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overburden_width_m: Option<f64>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl DemSettings {
    /// Coal particle density used \[kg/m³\]: the stated one, else the data sheet's.
    pub fn coal_density_kg_m3(&self) -> f64 {
        super::coal_density_kg_m3(self.particle_density_kg_m3)
    }

    /// Width b of the outlet servo's load pv(b)·b·Lh × factor \[m\]: `[dem]
    /// overburden_width_m`, else the outlet width.
    pub fn load_width_m(&self) -> f64 {
        self.overburden_width_m.unwrap_or(self.outlet_width_m)
    }
}

/// How a report names the coal particle density: the value and where it comes from.
pub fn particle_density_label(stated: Option<f64>) -> String {
    match stated {
        None => format!(
            "ρp {:.0} kg/m³ (data sheet, seed Table 12)",
            super::COAL_PARTICLE_DENSITY_KG_M3
        ),
        Some(r) => format!(
            "ρp {r:.0} kg/m³ (stated, [dem] particle_density_kg_m3: bulk-density matched; data sheet {:.0})",
            super::COAL_PARTICLE_DENSITY_KG_M3
        ),
    }
}

/// The fill seed of every fill before `[dem] fill_seed` existed (and its default).
pub const DEFAULT_FILL_SEED: u64 = 0x9e37_79b9_7f4a_7c15;

/// The four calibrated friction coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Friction {
    /// Coal–coal μs.
    pub mu_s_coal_coal: f64,
    /// Coal–steel μs.
    pub mu_s_coal_steel: f64,
    /// Coal–rubber μs.
    pub mu_s_coal_rubber: f64,
    /// Rolling friction μr (all coal pairs).
    pub mu_r: f64,
}

impl Default for Friction {
    fn default() -> Self {
        Self {
            mu_s_coal_coal: 0.55,
            mu_s_coal_steel: 0.45,
            mu_s_coal_rubber: 0.6,
            mu_r: 0.15,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn particle_density_label_says_where_it_comes_from() {
        let d = particle_density_label(None);
        assert!(d.contains("1357") && d.contains("data sheet"), "{d}");
        let s = particle_density_label(Some(1879.0));
        assert!(s.contains("1879") && s.contains("stated"), "{s}");
    }
}
