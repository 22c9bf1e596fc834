//! The trait a physics model implements to become an FMU.

use std::path::Path;

use crate::Error;
use crate::variable::Variable;

/// Static facts about one FMU: identifiers, GUID and default experiment.
#[derive(Debug, Clone, Copy)]
pub struct ModelInfo {
    /// FMI `modelIdentifier`: the shared-library name inside `binaries/` (no `lib` prefix).
    pub model_identifier: &'static str,
    /// One-line description written to `modelDescription.xml`.
    pub description: &'static str,
    /// The GUID (FMI 2 `guid`, FMI 3 `instantiationToken`). `fmi2Instantiate` checks it
    /// against this same constant, so XML and binary cannot disagree.
    pub guid: &'static str,
    /// `DefaultExperiment` stop time [s].
    pub default_stop_time_s: f64,
    /// `DefaultExperiment` step size [s] (the communication step the model is tested with).
    pub default_step_s: f64,
    /// Longest communication step accepted [s]: a longer `doStep` is refused with an error
    /// instead of running (the drive sub-steps at ≤ 1 ms, so an absurd step would hang the
    /// importer).
    pub max_step_s: f64,
    /// Files of `models/` copied into the FMU's `resources/` folder.
    pub resource_files: &'static [&'static str],
    /// HTML paragraphs of `documentation/index.html` ([`crate::doc`]): the model's
    /// assumptions, where it is valid, and the reference data it was checked against.
    pub notes: &'static str,
    /// Background colour of the FMU icon (0xRRGGBB).
    pub icon_rgb: u32,
}

/// A co-simulation model. The FMI layers (`fmi2`, `fmi3`) own the state machine, argument
/// checks and the C interface; the model only holds physics and its parameters.
///
/// Life cycle seen by the model: [`CoSimModel::new`] → every start value of the variable
/// table is set through its setter (so the XML start values are exactly the values used) →
/// the importer's sets → [`CoSimModel::exit_initialization`] → [`CoSimModel::do_step`]…
/// `fmi2Reset` repeats the cycle from `new`. FMU state save/restore, reset and the initial
/// copy use [`CoSimModel::duplicate`].
pub trait CoSimModel: Send + Sized + 'static {
    /// Identifiers and defaults.
    const INFO: ModelInfo;

    /// The variable table (value references unique). Called once per instance.
    fn variables() -> Vec<Variable<Self>>;

    /// Creates the model; `resources` is the FMU's unpacked `resources/` folder if the
    /// importer gave one (files listed in [`ModelInfo::resource_files`] are there).
    fn new(resources: Option<&Path>) -> Result<Self, Error>;

    /// End of initialization at time `start_time_s`: validate parameters, build the physics,
    /// compute the outputs at the start time.
    fn exit_initialization(&mut self, start_time_s: f64) -> Result<(), Error>;

    /// An independent copy of the whole model state (FMU state save/restore, `reset`). Plain
    /// data models return `Ok(self.clone())`; a model whose state cannot be cloned directly
    /// (the DEM) goes through its checkpoint and may fail.
    fn duplicate(&self) -> Result<Self, Error>;

    /// `canSerializeFMUstate`: [`CoSimModel::serialize_state`] and
    /// [`CoSimModel::deserialize_state`] are implemented.
    const CAN_SERIALIZE_STATE: bool = false;

    /// The whole model state as bytes (`fmi2SerializeFMUstate`).
    fn serialize_state(&self) -> Result<Vec<u8>, Error> {
        Err(Error::Model(format!(
            "{} cannot serialize its FMU state (canSerializeFMUstate = false)",
            Self::INFO.model_identifier
        )))
    }

    /// A model from bytes written by [`CoSimModel::serialize_state`]
    /// (`fmi2DeSerializeFMUstate`); `self` is the instance that reads them.
    fn deserialize_state(&self, bytes: &[u8]) -> Result<Self, Error> {
        let _ = bytes;
        Err(Error::Model(format!(
            "{} cannot deserialize an FMU state (canSerializeFMUstate = false)",
            Self::INFO.model_identifier
        )))
    }

    /// Advance from `t_s` to `t_s + h_s` with the inputs currently set (held constant).
    /// On error the instance goes to the FMI error state.
    fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), Error>;
}
