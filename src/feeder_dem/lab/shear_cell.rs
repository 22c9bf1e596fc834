//! Jenike shear cell of the DEM particles (seed 7.1.2): coal on coal → the effective angle
//! of internal friction δ (lab 57°), coal on a steel liner plate → the wall friction angle
//! φw (lab 46°). Under construction in this session: [`figures`] returns an error until the
//! test is written.

use super::{LabFigure, LabMaterial};
use crate::feeder_dem::FeederDemError;

/// Settings of the shear-cell tests.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ShearCellOptions {}

/// Runs the shear-cell tests and returns δ and φw beside the laboratory's values.
pub fn figures(
    _m: &LabMaterial,
    _opts: &ShearCellOptions,
) -> Result<Vec<LabFigure>, FeederDemError> {
    Err(FeederDemError::Checkpoint(
        "shear cell: not written yet".into(),
    ))
}
