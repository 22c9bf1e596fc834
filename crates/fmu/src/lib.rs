//! FMI 2.0 / 3.0 Co-Simulation wrappers of the feeder physics.
//!
//! Structure:
//! - [`variable`]: the variable table type — one table per model generates both the
//!   `modelDescription.xml` ([`xml`]) and the get/set dispatch ([`instance`]).
//! - [`model::CoSimModel`]: the trait a physics model implements (new, exit
//!   initialization, step, `duplicate` for state save/restore and reset, optional state
//!   serialization).
//! - [`instance::Instance`]: the state machine and argument checks, in safe Rust.
//! - [`fmi2`], [`fmi3`]: the C interfaces (the only `unsafe` of the project) and the
//!   `export_fmi2!` / `export_fmi3!` macros that the small cdylib crates
//!   (`fmu/feeder_drive`, `fmu/feeder_load_surrogate`, `fmu/feeder_load_dem`) invoke. The
//!   DEM load's model lives in its crate (`feeder_load_dem`, it wraps the application's
//!   feeder DEM), which also packages `FeederLoadDEM.fmu` ([`package::build_dem`]).
//! - [`state`]: the FMU-state registry (get/set/free FMU state) both C layers share.
//! - [`package`]: writes the `.fmu` zip archives.
//! - [`ssp`]: SSP 1.0 packages of coupled archives (`FeederStartup.ssp`).
//! - [`crosscheck`]: the FMI cross-check result set of each archive (`feeder fmu cross-check`).
//! - [`doc`]: `documentation/index.html` and the icon of each archive.
//! - [`units`]: the units' SI definitions and display units written to the XML.
//! - [`models`]: the models (`FeederLoadSurrogate`, `FeederDrive`).
#![warn(missing_docs)]

pub mod crosscheck;
pub mod doc;
pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod model;
pub mod models;
pub mod package;
pub mod ssp;
pub mod state;
pub mod units;
pub mod uri;
pub mod variable;
pub mod xml;

pub use instance::{Instance, Phase, Status};
pub use model::{CoSimModel, ModelInfo};

use std::path::PathBuf;

/// Errors of the FMU crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A TOML file did not parse.
    #[error("{file}: {msg}")]
    Parse {
        /// The file.
        file: String,
        /// The parser's message (names the field).
        msg: String,
    },
    /// A table or variable definition is inconsistent.
    #[error("{0}")]
    Table(String),
    /// A parameter value is not acceptable to the model.
    #[error("parameter {name}: {msg}")]
    Parameter {
        /// Variable name.
        name: String,
        /// Why.
        msg: String,
    },
    /// The resource location given by the importer is not usable.
    #[error("resource location {uri:?}: {why}")]
    ResourceUri {
        /// The URI as given.
        uri: String,
        /// Why it was refused.
        why: String,
    },
    /// The physics failed during a step.
    #[error("model: {0}")]
    Model(String),
    /// Packaging failed.
    #[error("packaging: {0}")]
    Package(String),
}
