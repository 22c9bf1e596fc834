//! Analytic feeder loads (seed section 8) and the site back-calculation (section 9.4).
//!
//! Pure functions with typed inputs (the validated [`crate::scenario`] structs) and typed,
//! serialisable outputs in SI units:
//!
//! - [`method1`]: Bridgestone shear with the Hh ≤ 3·Bs cap;
//! - [`method2`]: Roberts / AS 3774 shear in two [`Variant`]s (the seed's unit slip and the
//!   dimensionally correct surcharge pressure);
//! - [`conveyor_resistance`]: DIN 22101 / ISO 5048 main, secondary, special resistances;
//! - [`design_chain`]: Fe max, absorbed and motor power, installed power check;
//! - [`site_back_calculation`]: power from √3·V·I·cos φ, forces P·η/v, shear by difference;
//! - [`plug_flow_capacity`] / [`capacity_case`]: the reference-data §5 capacity estimate;
//! - [`run`]: everything for one scenario, as a [`CalcReport`] (table and JSON).

mod capacity;
mod power;
mod resistance;
mod shear;
mod site;
mod summary;

pub use capacity::{CapacityCase, capacity_case, plug_flow_capacity, skirt_channel_capacity};
pub use power::{Chain, DesignChain, design_chain};
pub use resistance::{Resistance, ResistanceGroup, ResistanceItem, conveyor_resistance};
pub use shear::{Method1, Method2, Variant, method1, method2};
pub use site::{SiteBackCalc, site_back_calculation};
pub use summary::{CalcJson, CalcOptions, CalcReport, CapacityJson, run};

use crate::scenario::ScenarioError;

/// Standard gravity used by the case study, m/s².
pub const G_M_S2: f64 = 9.81;

/// Errors of the calculation.
#[derive(Debug, thiserror::Error)]
pub enum CalcError {
    /// A table needed by the calculation is missing (or another scenario error).
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// An intermediate left its physical range (the inputs are valid one by one but not
    /// together).
    #[error("{quantity} = {value}: {reason}")]
    NonPhysical {
        /// Which intermediate.
        quantity: &'static str,
        /// Its value.
        value: f64,
        /// Why it is unusable.
        reason: String,
    },
}

/// Result alias of this module.
pub type Result<T> = std::result::Result<T, CalcError>;

fn check_finite(quantity: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(CalcError::NonPhysical {
            quantity,
            value,
            reason: "not a finite number for these inputs".to_string(),
        })
    }
}
