//! A thin FMI 2.0 Co-Simulation slave over the Rust `fmi` crate (0.8): unzip, instantiate,
//! look value references up by name in the FMU's own `modelDescription.xml`, set/get reals,
//! `doStep`. Every failure becomes a [`CoSimError::Fmu`] naming the file and the call.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, FmuState, InstanceCS};
use fmi::traits::{FmiImport, FmiStatus};

use super::CoSimError;

/// One instantiated FMU (the import is kept alive as long as the instance: it owns the
/// unzipped folder with the shared library and `resources/`).
pub struct FmuSlave {
    // field order = drop order: free the instance before deleting the unzipped folder
    instance: InstanceCS,
    _import: Fmi2Import,
    /// The archive.
    pub path: PathBuf,
    /// `modelName` of the FMU.
    pub model_name: String,
    /// `guid` of the FMU.
    pub guid: String,
    vrs: HashMap<String, u32>,
    time_s: f64,
    saved: Option<(FmuState, f64)>,
}

impl std::fmt::Debug for FmuSlave {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FmuSlave")
            .field("path", &self.path)
            .field("model_name", &self.model_name)
            .field("time_s", &self.time_s)
            .finish()
    }
}

impl FmuSlave {
    /// Unzips `path`, checks it is FMI 2.0 Co-Simulation and instantiates it (`name` is the
    /// instance name). The instance is left in the Instantiated phase: set parameters, then
    /// call [`FmuSlave::initialize`].
    pub fn open(path: &Path, name: &str) -> Result<Self, CoSimError> {
        let err = |call: &str, msg: String| CoSimError::Fmu {
            file: path.display().to_string(),
            msg: format!("{call}: {msg}"),
        };
        let import: Fmi2Import =
            fmi::import::from_path(path).map_err(|e| err("import", e.to_string()))?;
        let md = import.model_description();
        let model_name = md.model_name.clone();
        let guid = md.guid.clone();
        let vrs = md
            .get_model_variables()
            .map(|v| (v.name.clone(), v.value_reference))
            .collect();
        let instance = import
            .instantiate_cs(name, false, false)
            .map_err(|e| err("fmi2Instantiate", e.to_string()))?;
        Ok(FmuSlave {
            instance,
            _import: import,
            path: path.to_path_buf(),
            saved: None,
            model_name,
            guid,
            vrs,
            time_s: 0.0,
        })
    }

    fn err(&self, call: &str, msg: impl std::fmt::Display) -> CoSimError {
        CoSimError::Fmu {
            file: self.path.display().to_string(),
            msg: format!("{call}: {msg}"),
        }
    }

    /// Value reference of the variable `name` (from the FMU's modelDescription.xml).
    pub fn vr(&self, name: &str) -> Result<u32, CoSimError> {
        self.vrs.get(name).copied().ok_or_else(|| {
            self.err(
                "modelDescription.xml",
                format!("no variable named {name:?} in {}", self.model_name),
            )
        })
    }

    /// `fmi2SetReal` on named variables.
    pub fn set_reals(&mut self, names: &[&str], values: &[f64]) -> Result<(), CoSimError> {
        let vrs = names
            .iter()
            .map(|n| self.vr(n))
            .collect::<Result<Vec<_>, _>>()?;
        self.set_reals_vr(&vrs, values)
    }

    /// `fmi2SetReal` by value reference.
    pub fn set_reals_vr(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), CoSimError> {
        if vrs.len() != values.len() {
            return Err(self.err(
                "fmi2SetReal",
                "value references and values differ in length",
            ));
        }
        self.instance
            .set_real(vrs, values)
            .map(|_| ())
            .map_err(|e| self.err("fmi2SetReal", format!("{e:?} (vr {vrs:?} = {values:?})")))
    }

    /// `fmi2GetReal` by value reference into `out`.
    pub fn get_reals_vr(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), CoSimError> {
        if vrs.len() != out.len() {
            return Err(self.err(
                "fmi2GetReal",
                "value references and outputs differ in length",
            ));
        }
        self.instance
            .get_real(vrs, out)
            .map(|_| ())
            .map_err(|e| self.err("fmi2GetReal", format!("{e:?}")))
    }

    /// `fmi2GetBoolean` of one variable.
    pub fn get_bool_vr(&mut self, vr: u32) -> Result<bool, CoSimError> {
        let mut v = [0];
        self.instance
            .get_boolean(&[vr], &mut v)
            .map_err(|e| self.err("fmi2GetBoolean", format!("{e:?}")))?;
        Ok(v[0] != 0)
    }

    /// `fmi2SetupExperiment(t0)`, `fmi2EnterInitializationMode`, `fmi2ExitInitializationMode`.
    pub fn initialize(&mut self, t0_s: f64) -> Result<(), CoSimError> {
        self.instance
            .setup_experiment(None, t0_s, None)
            .map_err(|e| self.err("fmi2SetupExperiment", format!("{e:?}")))?;
        self.instance
            .enter_initialization_mode()
            .map_err(|e| self.err("fmi2EnterInitializationMode", format!("{e:?}")))?;
        self.instance
            .exit_initialization_mode()
            .map_err(|e| self.err("fmi2ExitInitializationMode", format!("{e:?}")))?;
        self.time_s = t0_s;
        Ok(())
    }

    /// `fmi2GetFMUstate` into the one slot this slave keeps (the first save allocates it,
    /// later saves overwrite it).
    pub fn save_state(&mut self) -> Result<(), CoSimError> {
        match &self.saved {
            Some((s, _)) => {
                let st = self.instance.update_fmu_state(s);
                st.ok()
                    .map_err(|e| self.err("fmi2GetFMUstate", format!("{e:?}")))?;
            }
            None => {
                let s = self
                    .instance
                    .get_fmu_state()
                    .map_err(|e| self.err("fmi2GetFMUstate", format!("{e:?}")))?;
                self.saved = Some((s, self.time_s));
            }
        }
        if let Some(x) = self.saved.as_mut() {
            x.1 = self.time_s;
        }
        Ok(())
    }

    /// `fmi2SetFMUstate` of the last [`FmuSlave::save_state`].
    pub fn restore_state(&mut self) -> Result<(), CoSimError> {
        let Some((s, t)) = &self.saved else {
            return Err(self.err("fmi2SetFMUstate", "no state saved"));
        };
        let t = *t;
        let st = self.instance.set_fmu_state(s);
        st.ok()
            .map_err(|e| self.err("fmi2SetFMUstate", format!("{e:?}")))?;
        self.time_s = t;
        Ok(())
    }

    /// `fmi2DoStep(t, h)`; `t` must be the instance time.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), CoSimError> {
        self.instance
            .do_step(t_s, h_s, true)
            .map_err(|e| self.err("fmi2DoStep", format!("{e:?} at t = {t_s} s, h = {h_s} s")))?;
        self.time_s = t_s + h_s;
        Ok(())
    }
}

impl Drop for FmuSlave {
    fn drop(&mut self) {
        // fmi2Terminate before fmi2FreeInstance (which the instance's own Drop calls);
        // a failure here has nowhere to go and the instance is freed anyway.
        let _ = self.instance.terminate();
    }
}
