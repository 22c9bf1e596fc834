//! Calibration of the friction coefficients to the site shear force (`feeder calibrate`)
//! and the calibration file `models/dem_calibration.toml`.

use crate::DemTable;
use crate::cli::print_summary;
use crate::config::{DEFAULT_FILL_SEED, FRICTION_KEYS, held_flags};
use crate::output::Row;
use crate::run::{self, FILL_REVISION, RunOptions, RunSummary, prepare, run_belt};
use crate::{DemSettings, FeederDem, RobertsPressure, io_err, overburden_law};
use crate::{FeederDemError, Friction};
pub use feeder_model::dem_table::Matched;
use feeder_model::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::path::PathBuf;
use std::time::Instant;

mod cli;
mod driver;
mod file;
mod line;
mod search;
#[cfg(test)]
mod tests;
mod write;

pub use cli::*;
pub use driver::*;
pub use file::*;
pub use line::*;
pub use search::*;
pub use write::*;
