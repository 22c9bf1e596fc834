//! Co-simulation master: the drive (through `FeederDrive.fmu` with the Rust `fmi` crate, or
//! `drivetrain::Drive` in process) coupled step by step to a belt load behind the
//! [`BeltLoad`] trait (surrogate table, constant, `FeederLoadSurrogate.fmu`; the feeder DEM
//! later).
//!
//! ```text
//!            v_belt (drive → load)
//!   drive ───────────────────────────▶ load
//!     ▲      F_shear (load → drive)      │
//!     └──────────────────────────────────┘   fixed macro step h (default 2 ms)
//! ```
//! Gauss–Seidel (default): the drive steps with the load's last force, then the load with
//! the drive's new speed. Jacobi: both from the start-of-step values. Optional linear
//! extrapolation of the force to the middle of the step.
#![warn(missing_docs)]

pub mod dem_load;
pub mod drive;
pub mod fmu_slave;
pub mod load;
pub mod master;

pub use dem_load::DemLoad;
pub use drive::{DriveSetup, DriveSide, DriveSignals, FmuDrive, InProcessDrive};
pub use fmu_slave::FmuSlave;
pub use load::{BeltLoad, ConstantLoad, FmuSurrogateLoad, SurrogateLoad};
pub use master::{
    CoSimRun, CoSimSample, DEFAULT_MACRO_STEP_S, Extrapolation, MAX_HALVINGS, MasterOptions,
    Progress, Scheme, run,
};

/// Errors of the co-simulation.
#[derive(Debug, thiserror::Error)]
pub enum CoSimError {
    /// An FMU could not be loaded or a call failed.
    #[error("{file}: {msg}")]
    Fmu {
        /// The archive.
        file: String,
        /// The call and the reason.
        msg: String,
    },
    /// The in-process drive refused an input or diverged.
    #[error("drive: {0}")]
    Drive(drivetrain::Error),
    /// The belt load failed.
    #[error("belt load: {0}")]
    Load(String),
    /// A master option is out of range.
    #[error("{0}")]
    Option(String),
}

impl CoSimError {
    /// `what` cannot `verb` (save / restore) its state, which step rejection needs.
    pub fn no_state(what: &str, verb: &str) -> Self {
        CoSimError::Option(format!(
            "{what}: cannot {verb} its state (step rejection needs it)"
        ))
    }
}
