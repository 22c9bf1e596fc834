//! `feeder`: the command line. One module per command beside the library crates it drives
//! — `feeder_model` (scenarios, calc, recordings), `feeder_dem`, `feeder_cosim`,
//! `feeder_diagnose` — and the outputs a person reads (plots, ParaView files, reports).
#![warn(missing_docs)]

pub mod bench;
pub mod dem_cli;
pub mod diagnose_cli;
pub mod drive;
pub mod plot;
pub mod ssp;
pub mod startup;
pub mod vtk;
