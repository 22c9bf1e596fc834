//! `feeder`: the application crate. It reads scenarios, runs the analytic feeder-load
//! calculation, couples the DEM belt load to the drive model and diagnoses recordings.
//! The physics lives in the `dem` and `drivetrain` crates; this crate does the I/O.
#![warn(missing_docs)]

pub mod bench;
pub mod calc;
pub mod cosim;
pub mod dem_cli;
pub mod diagnose;
pub mod drive;
pub mod feeder_dem;
pub mod plot;
pub mod recording;
pub mod report;
pub mod scenario;
pub mod ssp;
pub mod startup;
pub mod vtk;
