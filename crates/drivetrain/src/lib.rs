//! Feeder drive model: supply, 110 kW induction motor (double-cage equivalent circuit and
//! dynamic dq model), Voith constant-fill fluid coupling with delay chamber, gearbox, pulley,
//! belt and load. Pure physics: no I/O, no printing. SI units inside, units in names.
//!
//! Entry points: [`Drive`] (stepping API for the FMU and the co-simulation master),
//! [`simulate_start`] (a DOL start sampled for the CLI and tests), [`steady_running`]
//! (fast steady state), [`fit_datasheet`] (equivalent circuit from the data sheet), and
//! [`Effect`] (optional physics = the diagnosis catalogue).
#![warn(missing_docs)]
#![deny(unsafe_code)]

pub mod coupling;
pub mod dq;
pub mod drive;
pub mod effect;
pub mod error;
pub mod motor;
pub mod params;

pub use coupling::CouplingParams;
pub use drive::{
    Contact, Drive, EnergyAccount, Inputs, Outputs, State, SteadyPoint, simulate_start,
    steady_running,
};
pub use effect::{Effect, ParamBound};
pub use error::{Error, Result};
pub use motor::{
    FitReport, FitTarget, Motor, MotorCircuit, MotorDatasheet, OperatingPoint, evaluate_circuit,
    fit_datasheet,
};
pub use params::{
    ConveyorParams, DriveParams, GearboxParams, LoadSpec, MotorSpec, ShearSpec, SolverParams,
    SupplyParams,
};

/// Sample of [`simulate_start`] (same as [`Outputs`]).
pub type Sample = Outputs;
