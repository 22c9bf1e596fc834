//! Calibration of the friction coefficients to the site shear force (`feeder calibrate`)
//! and the calibration file `models/dem_calibration.toml`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{FeederDemError, Friction};

/// The calibration file: the friction values and how they were found.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// Coal–coal μs.
    pub mu_s_coal_coal: f64,
    /// Coal–steel μs.
    pub mu_s_coal_steel: f64,
    /// Coal–rubber μs.
    pub mu_s_coal_rubber: f64,
    /// Rolling friction μr.
    pub mu_r: f64,
    /// Free text: target, achieved value, runs.
    #[serde(default)]
    pub note: String,
    /// Every run of the search: (μs coal–coal, μs coal–steel, μs coal–rubber, μr, shear kN).
    #[serde(default)]
    pub runs: Vec<[f64; 5]>,
}

/// Reads the friction values of a calibration file.
pub fn read_calibration(path: &Path) -> Result<Friction, FeederDemError> {
    let bad = |m: String| FeederDemError::Calibration {
        file: path.display().to_string(),
        message: m,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let c: CalibrationFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    for (k, v) in [
        ("mu_s_coal_coal", c.mu_s_coal_coal),
        ("mu_s_coal_steel", c.mu_s_coal_steel),
        ("mu_s_coal_rubber", c.mu_s_coal_rubber),
        ("mu_r", c.mu_r),
    ] {
        if !(v.is_finite() && (0.0..=5.0).contains(&v)) {
            return Err(bad(format!("{k} = {v} must be in [0, 5]")));
        }
    }
    Ok(Friction {
        mu_s_coal_coal: c.mu_s_coal_coal,
        mu_s_coal_steel: c.mu_s_coal_steel,
        mu_s_coal_rubber: c.mu_s_coal_rubber,
        mu_r: c.mu_r,
    })
}
