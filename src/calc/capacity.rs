//! Plug-flow capacity estimate of a hopper outlet (SPEC §5).

use serde::Serialize;

use crate::scenario::{Outlet, Scenario};

/// Plug flow through the front opening: front height × skirt width × belt speed × bulk
/// density, kg/s (× 3.6 for t/h).
pub fn plug_flow_capacity(outlet: &Outlet) -> f64 {
    outlet.front_height_m * outlet.skirt_width_m * outlet.belt_speed_m_s * outlet.bulk_density_kg_m3
}

/// One capacity case: estimate against the measurement.
#[derive(Debug, Clone, Serialize)]
pub struct CapacityCase {
    /// Case name (`[meta] name`).
    pub case: String,
    /// Scenario file.
    pub source: String,
    /// Plug-flow estimate, kg/s.
    pub estimate_kg_s: f64,
    /// Measured, kg/s.
    pub measured_kg_s: Option<f64>,
    /// estimate / measured.
    pub ratio: Option<f64>,
}

/// The capacity case of a scenario (its `[outlet]`).
pub fn capacity_case(scenario: &Scenario) -> CapacityCase {
    let est = plug_flow_capacity(&scenario.outlet);
    let meas = scenario.outlet.measured_capacity_kg_s;
    CapacityCase {
        case: scenario.meta.name.clone(),
        source: scenario.file(),
        estimate_kg_s: est,
        measured_kg_s: meas,
        ratio: meas.map(|m| est / m),
    }
}
