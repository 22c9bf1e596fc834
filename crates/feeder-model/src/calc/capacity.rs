//! Plug-flow capacity estimate of a hopper outlet (reference-data §5).

use serde::Serialize;

use crate::scenario::{Outlet, Scenario};

/// Plug flow through the front opening: front height × skirt width × belt speed × bulk
/// density, kg/s (× 3.6 for t/h).
pub fn plug_flow_capacity(outlet: &Outlet) -> f64 {
    outlet.front_height_m * outlet.skirt_width_m * outlet.belt_speed_m_s * outlet.bulk_density_kg_m3
}

/// Plug flow through the skirt channel under the hopper's side ledges: side height × skirt
/// width × belt speed × bulk density, kg/s. The three site cases lie within −4 … +3 % of
/// it (the front gate above the side height adds little: the upper opening is fed only
/// through the outlet and moves slowly), where the front-height estimate is 26–38 % high.
pub fn skirt_channel_capacity(outlet: &Outlet) -> f64 {
    outlet.side_height_m * outlet.skirt_width_m * outlet.belt_speed_m_s * outlet.bulk_density_kg_m3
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
    /// Skirt-channel estimate ([`skirt_channel_capacity`]), kg/s.
    pub channel_estimate_kg_s: f64,
    /// channel estimate / measured.
    pub channel_ratio: Option<f64>,
}

/// The capacity case of a scenario (its `[outlet]`).
pub fn capacity_case(scenario: &Scenario) -> CapacityCase {
    let est = plug_flow_capacity(&scenario.outlet);
    let meas = scenario.outlet.measured_capacity_kg_s;
    let channel = skirt_channel_capacity(&scenario.outlet);
    CapacityCase {
        channel_estimate_kg_s: channel,
        channel_ratio: meas.map(|m| channel / m),
        case: scenario.meta.name.clone(),
        source: scenario.file(),
        estimate_kg_s: est,
        measured_kg_s: meas,
        ratio: meas.map(|m| est / m),
    }
}
