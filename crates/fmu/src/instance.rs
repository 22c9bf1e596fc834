//! One FMU instance in safe Rust: the co-simulation state machine, argument checks and the
//! get/set dispatch through the variable table. Shared by the FMI 2.0 and FMI 3.0 C layers
//! (which only convert pointers to slices and statuses to integers).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::model::CoSimModel;
use crate::variable::{Access, Causality, VarType, Variability, Variable};

/// Result of an FMI call (same numbering as `fmi2Status`; FMI 3 has the same first five).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(i32)]
pub enum Status {
    /// All well.
    Ok = 0,
    /// Something noteworthy, but the result is valid.
    Warning = 1,
    /// The call could not be carried out (e.g. a step beyond what the model can do).
    Discard = 2,
    /// The call was rejected or failed; the instance is still safe to reset, terminate, free.
    Error = 3,
    /// The instance is unusable (a panic was caught); only freeing is safe.
    Fatal = 4,
}

/// Phase of the co-simulation state machine (FMI 2.0 §4.2.4, FMI 3.0 §4.2 for CS).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// After instantiate or reset: parameters and start values may be set.
    Instantiated,
    /// Between enter and exit initialization mode.
    Initialization,
    /// Step mode: `doStep`, inputs and tunable parameters may be set, outputs read.
    Step,
    /// After terminate: outputs may still be read; reset or free.
    Terminated,
    /// A step failed: outputs may be read (last good values); reset, restore or free.
    Error,
    /// A panic was caught: only free is allowed.
    Fatal,
}

/// Severity and category handed to the log sink.
pub type LogSink = Box<dyn FnMut(Status, &'static str, &str)>;

/// A saved FMU state (`fmi2GetFMUstate`): the whole model plus the state machine.
pub struct SavedState<M> {
    model: M,
    phase: Phase,
    time_s: f64,
    start_time_s: f64,
}

/// One instance of model `M`.
pub struct Instance<M: CoSimModel> {
    name: String,
    vars: Vec<Variable<M>>,
    index: HashMap<u32, usize>,
    model: M,
    initial: M,
    phase: Phase,
    time_s: f64,
    start_time_s: f64,
    debug: bool,
    log: LogSink,
    resources: Option<PathBuf>,
    time_vr: Option<u32>,
}

/// Relative tolerance with which `currentCommunicationPoint` must equal the instance time.
const TIME_TOLERANCE: f64 = 1e-9;

impl<M: CoSimModel> Instance<M> {
    /// Creates the model, applies every start value of the table through its setter and keeps
    /// a copy of that initial state for `reset`. Errors are logged and returned.
    pub fn new(
        name: &str,
        resources: Option<&Path>,
        debug: bool,
        mut log: LogSink,
    ) -> Result<Self, crate::Error> {
        let vars = M::variables();
        let mut index = HashMap::with_capacity(vars.len());
        for (i, v) in vars.iter().enumerate() {
            if index.insert(v.vr, i).is_some() {
                let e = crate::Error::Table(format!("duplicate value reference {}", v.vr));
                log(Status::Fatal, "logStatusFatal", &e.to_string());
                return Err(e);
            }
        }
        let mut model = match M::new(resources) {
            Ok(m) => m,
            Err(e) => {
                log(Status::Error, "logStatusError", &e.to_string());
                return Err(e);
            }
        };
        if let Err(e) = apply_starts(&vars, &mut model) {
            log(Status::Error, "logStatusError", &e.to_string());
            return Err(e);
        }
        let initial = match model.duplicate() {
            Ok(m) => m,
            Err(e) => {
                log(Status::Error, "logStatusError", &e.to_string());
                return Err(e);
            }
        };
        let mut inst = Instance {
            name: name.to_owned(),
            vars,
            index,
            initial,
            model,
            phase: Phase::Instantiated,
            time_s: 0.0,
            start_time_s: 0.0,
            debug,
            log,
            resources: resources.map(Path::to_path_buf),
            time_vr: None,
        };
        let msg = format!(
            "instantiated {} '{}' (resources: {})",
            M::INFO.model_identifier,
            inst.name,
            inst.resources
                .as_deref()
                .map(|p| p.display().to_string())
                .unwrap_or_else(|| "none, built-in defaults".into())
        );
        inst.debug_log(&msg);
        Ok(inst)
    }

    /// Makes `vr` read the simulation time (FMI 3's independent variable `time`).
    pub fn expose_time(&mut self, vr: u32) {
        self.time_vr = Some(vr);
    }

    /// Instance name given at instantiation.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Current simulation time [s].
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// The model (for tests and in-process use).
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Switches debug logging (`fmi2SetDebugLogging`).
    pub fn set_debug_logging(&mut self, on: bool) {
        self.debug = on;
    }

    /// Logs an error and returns `Status::Error`.
    pub fn error(&mut self, msg: &str) -> Status {
        (self.log)(Status::Error, "logStatusError", msg);
        Status::Error
    }

    /// Logs a message in category `logCalls` when debug logging is on.
    pub fn debug_log(&mut self, msg: &str) {
        if self.debug {
            (self.log)(Status::Ok, "logCalls", msg);
        }
    }

    /// Marks the instance unusable after a caught panic.
    pub fn poison(&mut self, what: &str) {
        self.phase = Phase::Fatal;
        (self.log)(
            Status::Fatal,
            "logStatusFatal",
            &format!("internal error (panic) in {what}; the instance can only be freed"),
        );
    }

    fn wrong_phase(&mut self, call: &str) -> Status {
        let msg = format!("{call} is not allowed in phase {:?}", self.phase);
        self.error(&msg)
    }

    fn fatal_guard(&mut self, call: &str) -> Option<Status> {
        if self.phase == Phase::Fatal {
            (self.log)(
                Status::Fatal,
                "logStatusFatal",
                &format!("{call}: instance is unusable after an internal error; free it"),
            );
            Some(Status::Fatal)
        } else {
            None
        }
    }

    /// `fmi2SetupExperiment`: only in phase `Instantiated`.
    pub fn setup_experiment(&mut self, start_time_s: f64, stop_time_s: Option<f64>) -> Status {
        if let Some(s) = self.fatal_guard("setupExperiment") {
            return s;
        }
        if self.phase != Phase::Instantiated {
            return self.wrong_phase("setupExperiment");
        }
        if !start_time_s.is_finite() {
            return self.error(&format!(
                "setupExperiment: startTime {start_time_s} is not finite"
            ));
        }
        if let Some(stop) = stop_time_s
            && !(stop.is_finite() && stop >= start_time_s)
        {
            return self.error(&format!(
                "setupExperiment: stopTime {stop} must be finite and >= startTime {start_time_s}"
            ));
        }
        self.start_time_s = start_time_s;
        self.time_s = start_time_s;
        Status::Ok
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> Status {
        if let Some(s) = self.fatal_guard("enterInitializationMode") {
            return s;
        }
        if self.phase != Phase::Instantiated {
            return self.wrong_phase("enterInitializationMode");
        }
        self.phase = Phase::Initialization;
        Status::Ok
    }

    /// `fmi2ExitInitializationMode`: the model validates its parameters and builds itself.
    pub fn exit_initialization_mode(&mut self) -> Status {
        if let Some(s) = self.fatal_guard("exitInitializationMode") {
            return s;
        }
        if self.phase != Phase::Initialization {
            return self.wrong_phase("exitInitializationMode");
        }
        match self.model.exit_initialization(self.start_time_s) {
            Ok(()) => {
                self.phase = Phase::Step;
                self.time_s = self.start_time_s;
                Status::Ok
            }
            Err(e) => {
                // Stay in initialization so that a corrected parameter can be set and retried.
                self.error(&format!("exitInitializationMode: {e}"))
            }
        }
    }

    /// `fmi2DoStep`.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Status {
        if let Some(s) = self.fatal_guard("doStep") {
            return s;
        }
        if self.phase != Phase::Step {
            return self.wrong_phase("doStep");
        }
        if !t_s.is_finite() {
            return self.error(&format!(
                "doStep: currentCommunicationPoint {t_s} is not finite"
            ));
        }
        if !(h_s.is_finite() && h_s > 0.0) {
            return self.error(&format!(
                "doStep: communicationStepSize {h_s} must be finite and > 0"
            ));
        }
        if h_s > M::INFO.max_step_s {
            return self.error(&format!(
                "doStep: communicationStepSize {h_s} s exceeds the maximum {} s of {}",
                M::INFO.max_step_s,
                M::INFO.model_identifier
            ));
        }
        let tol = TIME_TOLERANCE * t_s.abs().max(1.0);
        if (t_s - self.time_s).abs() > tol {
            let msg = format!(
                "doStep: currentCommunicationPoint {t_s} differs from the instance time {} \
                 (no rollback: restore a saved FMU state to go back)",
                self.time_s
            );
            return self.error(&msg);
        }
        match self.model.do_step(t_s, h_s) {
            Ok(()) => {
                self.time_s = t_s + h_s;
                Status::Ok
            }
            Err(e) => {
                self.phase = Phase::Error;
                self.error(&format!("doStep at t = {t_s} s, h = {h_s} s: {e}"))
            }
        }
    }

    /// `fmi2Terminate`: from step mode or the error state.
    pub fn terminate(&mut self) -> Status {
        if let Some(s) = self.fatal_guard("terminate") {
            return s;
        }
        match self.phase {
            Phase::Step | Phase::Error => {
                self.phase = Phase::Terminated;
                Status::Ok
            }
            _ => self.wrong_phase("terminate"),
        }
    }

    /// `fmi2Reset`: back to the state right after instantiation (start values applied).
    pub fn reset(&mut self) -> Status {
        if let Some(s) = self.fatal_guard("reset") {
            return s;
        }
        match self.initial.duplicate() {
            Ok(m) => self.model = m,
            Err(e) => return self.error(&format!("reset: {e}")),
        }
        self.phase = Phase::Instantiated;
        self.time_s = 0.0;
        self.start_time_s = 0.0;
        Status::Ok
    }

    /// `fmi2GetFMUstate`.
    pub fn save_state(&mut self) -> Result<SavedState<M>, Status> {
        if let Some(s) = self.fatal_guard("getFMUstate") {
            return Err(s);
        }
        let model = match self.model.duplicate() {
            Ok(m) => m,
            Err(e) => return Err(self.error(&format!("getFMUstate: {e}"))),
        };
        Ok(SavedState {
            model,
            phase: self.phase,
            time_s: self.time_s,
            start_time_s: self.start_time_s,
        })
    }

    /// `fmi2SetFMUstate`.
    pub fn restore_state(&mut self, s: &SavedState<M>) -> Status {
        if let Some(st) = self.fatal_guard("setFMUstate") {
            return st;
        }
        match s.model.duplicate() {
            Ok(m) => self.model = m,
            Err(e) => return self.error(&format!("setFMUstate: {e}")),
        }
        self.phase = s.phase;
        self.time_s = s.time_s;
        self.start_time_s = s.start_time_s;
        Status::Ok
    }

    /// `fmi2SerializeFMUstate` / `fmi3SerializeFMUState` (`call` names it in messages): the
    /// saved state as bytes — a header ([`STATE_MAGIC`], the model's GUID, phase, times) and
    /// the model's own [`CoSimModel::serialize_state`].
    pub fn serialize_state(&mut self, call: &str, s: &SavedState<M>) -> Result<Vec<u8>, Status> {
        if let Some(st) = self.fatal_guard(call) {
            return Err(st);
        }
        let model = s
            .model
            .serialize_state()
            .map_err(|e| self.error(&format!("{call}: {e}")))?;
        let guid = M::INFO.guid.as_bytes();
        let mut out = Vec::with_capacity(model.len() + guid.len() + 40);
        out.extend_from_slice(STATE_MAGIC);
        out.extend_from_slice(&(guid.len() as u32).to_le_bytes());
        out.extend_from_slice(guid);
        out.push(phase_code(s.phase));
        out.extend_from_slice(&s.time_s.to_le_bytes());
        out.extend_from_slice(&s.start_time_s.to_le_bytes());
        out.extend_from_slice(&model);
        Ok(out)
    }

    /// `fmi2DeSerializeFMUstate` / `fmi3DeserializeFMUState` (`call` names it in messages):
    /// reads bytes written by [`Instance::serialize_state`] of this model. Another model's or
    /// a corrupt buffer is an error naming why, and so is a well-formed state whose inputs or
    /// parameters are not finite or lie outside their min/max (what `setReal` /
    /// `setInteger` would refuse).
    pub fn deserialize_state(&mut self, call: &str, bytes: &[u8]) -> Result<SavedState<M>, Status> {
        if let Some(st) = self.fatal_guard(call) {
            return Err(st);
        }
        let r = parse_state_header(bytes, M::INFO.guid).and_then(|(phase, t, t0, rest)| {
            let model = self
                .model
                .deserialize_state(rest)
                .map_err(|e| e.to_string())?;
            check_settable_ranges(&self.vars, &model)?;
            Ok(SavedState {
                model,
                phase,
                time_s: t,
                start_time_s: t0,
            })
        });
        r.map_err(|e| self.error(&format!("{call}: {e}")))
    }

    fn lookup(&mut self, call: &str, vr: u32, ty: VarType) -> Result<usize, Status> {
        match self.index.get(&vr) {
            None => Err(self.error(&format!("{call}: unknown value reference {vr}"))),
            Some(&i) if self.vars[i].var_type() != ty => {
                let (name, actual) = (self.vars[i].name, self.vars[i].var_type());
                Err(self.error(&format!(
                    "{call}: value reference {vr} ({name}) is a {actual}, not a {ty}"
                )))
            }
            Some(&i) => Ok(i),
        }
    }

    fn check_get_phase(&mut self, call: &str) -> Result<(), Status> {
        if let Some(s) = self.fatal_guard(call) {
            return Err(s);
        }
        match self.phase {
            Phase::Initialization | Phase::Step | Phase::Terminated | Phase::Error => Ok(()),
            _ => Err(self.wrong_phase(call)),
        }
    }

    fn check_settable(&mut self, call: &str, i: usize) -> Result<(), Status> {
        let v = &self.vars[i];
        let ok = match self.phase {
            Phase::Instantiated | Phase::Initialization => v.is_settable(),
            Phase::Step => {
                v.causality == Causality::Input
                    || (v.causality == Causality::Parameter
                        && v.variability == Variability::Tunable)
            }
            _ => false,
        };
        if ok {
            Ok(())
        } else {
            let msg = format!(
                "{call}: {} (value reference {}, causality {}, variability {}) cannot be set in phase {:?}",
                v.name,
                v.vr,
                v.causality.as_str(),
                v.variability.as_str(),
                self.phase
            );
            Err(self.error(&msg))
        }
    }

    /// Reads reals (`fmi2GetReal`). `vrs` and `out` have the same length.
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        if let Err(s) = self.check_get_phase("getReal") {
            return s;
        }
        let mut idx = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            if Some(vr) == self.time_vr {
                idx.push(None);
                continue;
            }
            match self.lookup("getReal", vr, VarType::Real) {
                Ok(i) => idx.push(Some(i)),
                Err(s) => return s,
            }
        }
        for (o, i) in out.iter_mut().zip(idx) {
            match i {
                None => *o = self.time_s,
                Some(i) => {
                    if let Access::Real { get, .. } = &self.vars[i].access {
                        *o = get(&self.model);
                    }
                }
            }
        }
        Status::Ok
    }

    /// Reads integers (`fmi2GetInteger`).
    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        if let Err(s) = self.check_get_phase("getInteger") {
            return s;
        }
        let mut idx = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            match self.lookup("getInteger", vr, VarType::Integer) {
                Ok(i) => idx.push(i),
                Err(s) => return s,
            }
        }
        for (o, i) in out.iter_mut().zip(idx) {
            if let Access::Integer { get, .. } = &self.vars[i].access {
                *o = get(&self.model);
            }
        }
        Status::Ok
    }

    /// Reads booleans (`fmi2GetBoolean`).
    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> Status {
        if let Err(s) = self.check_get_phase("getBoolean") {
            return s;
        }
        let mut idx = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            match self.lookup("getBoolean", vr, VarType::Boolean) {
                Ok(i) => idx.push(i),
                Err(s) => return s,
            }
        }
        for (o, i) in out.iter_mut().zip(idx) {
            if let Access::Boolean { get, .. } = &self.vars[i].access {
                *o = get(&self.model);
            }
        }
        Status::Ok
    }

    /// The models have no variables of this type (String; FMI 3 Float32, Int8 …, Binary,
    /// Clock): any value reference is refused, naming its actual type if it exists.
    pub fn get_or_set_string(&mut self, call: &str, vrs: &[u32]) -> Status {
        if let Some(s) = self.fatal_guard(call) {
            return s;
        }
        match vrs.first() {
            None => Status::Ok,
            Some(&vr) => {
                let msg = match self.index.get(&vr) {
                    Some(&i) => format!(
                        "{call}: value reference {vr} ({}) is a {}, not of the type of this call",
                        self.vars[i].name,
                        self.vars[i].var_type()
                    ),
                    None if Some(vr) == self.time_vr => {
                        format!("{call}: value reference {vr} (time) is a Float64")
                    }
                    None => format!("{call}: unknown value reference {vr}"),
                };
                self.error(&msg)
            }
        }
    }

    /// Writes reals (`fmi2SetReal`): all values are checked (known, settable now, finite,
    /// within min/max) before any is applied.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        if let Some(s) = self.fatal_guard("setReal") {
            return s;
        }
        let mut todo = Vec::with_capacity(vrs.len());
        for (&vr, &x) in vrs.iter().zip(values) {
            let i = match self.lookup("setReal", vr, VarType::Real) {
                Ok(i) => i,
                Err(s) => return s,
            };
            if let Err(s) = self.check_settable("setReal", i) {
                return s;
            }
            let name = self.vars[i].name;
            if !x.is_finite() {
                return self.error(&format!("setReal: {name} = {x} is not a finite number"));
            }
            if let Access::Real {
                set: Some(set),
                min,
                max,
                unit,
                ..
            } = &self.vars[i].access
            {
                let (min, max, unit, set) = (*min, *max, *unit, set.clone());
                if let Some(lo) = min
                    && x < lo
                {
                    return self.error(&format!("setReal: {name} = {x} {unit} is below min {lo}"));
                }
                if let Some(hi) = max
                    && x > hi
                {
                    return self.error(&format!("setReal: {name} = {x} {unit} is above max {hi}"));
                }
                todo.push((name, set, x));
            }
        }
        for (name, set, x) in todo {
            if let Err(e) = set(&mut self.model, x) {
                return self.error(&format!("setReal: {name} = {x}: {e}"));
            }
        }
        Status::Ok
    }

    /// Writes integers (`fmi2SetInteger`).
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        if let Some(s) = self.fatal_guard("setInteger") {
            return s;
        }
        let mut todo = Vec::with_capacity(vrs.len());
        for (&vr, &x) in vrs.iter().zip(values) {
            let i = match self.lookup("setInteger", vr, VarType::Integer) {
                Ok(i) => i,
                Err(s) => return s,
            };
            if let Err(s) = self.check_settable("setInteger", i) {
                return s;
            }
            let name = self.vars[i].name;
            if let Access::Integer {
                set: Some(set),
                min,
                max,
                ..
            } = &self.vars[i].access
            {
                let (min, max, set) = (*min, *max, set.clone());
                if min.is_some_and(|lo| x < lo) || max.is_some_and(|hi| x > hi) {
                    return self.error(&format!("setInteger: {name} = {x} is out of range"));
                }
                todo.push((name, set, x));
            }
        }
        for (name, set, x) in todo {
            if let Err(e) = set(&mut self.model, x) {
                return self.error(&format!("setInteger: {name} = {x}: {e}"));
            }
        }
        Status::Ok
    }

    /// Writes booleans (`fmi2SetBoolean`).
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Status {
        if let Some(s) = self.fatal_guard("setBoolean") {
            return s;
        }
        let mut todo = Vec::with_capacity(vrs.len());
        for (&vr, &x) in vrs.iter().zip(values) {
            let i = match self.lookup("setBoolean", vr, VarType::Boolean) {
                Ok(i) => i,
                Err(s) => return s,
            };
            if let Err(s) = self.check_settable("setBoolean", i) {
                return s;
            }
            if let Access::Boolean { set: Some(set), .. } = &self.vars[i].access {
                todo.push((self.vars[i].name, set.clone(), x));
            }
        }
        for (name, set, x) in todo {
            if let Err(e) = set(&mut self.model, x) {
                return self.error(&format!("setBoolean: {name} = {x}: {e}"));
            }
        }
        Status::Ok
    }
}

/// Every settable variable of `m` holds a value `setReal` / `setInteger` would accept
/// (finite, within min/max); else the first offender is named.
fn check_settable_ranges<M>(vars: &[Variable<M>], m: &M) -> Result<(), String> {
    for v in vars {
        match &v.access {
            Access::Real {
                get,
                set: Some(_),
                min,
                max,
                unit,
                ..
            } => {
                let x = get(m);
                let below = min.is_some_and(|lo| x < lo);
                let above = max.is_some_and(|hi| x > hi);
                if !x.is_finite() || below || above {
                    return Err(format!(
                        "the state sets {} = {x} {unit}, outside [{}, {}]",
                        v.name,
                        min.unwrap_or(f64::NEG_INFINITY),
                        max.unwrap_or(f64::INFINITY)
                    ));
                }
            }
            Access::Integer {
                get,
                set: Some(_),
                min,
                max,
                ..
            } => {
                let x = get(m);
                if min.is_some_and(|lo| x < lo) || max.is_some_and(|hi| x > hi) {
                    return Err(format!(
                        "the state sets {} = {x}, outside [{}, {}]",
                        v.name,
                        min.unwrap_or(i32::MIN),
                        max.unwrap_or(i32::MAX)
                    ));
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// First bytes of a serialized FMU state.
pub const STATE_MAGIC: &[u8; 8] = b"FDRSTAT1";

fn phase_code(p: Phase) -> u8 {
    match p {
        Phase::Instantiated => 0,
        Phase::Initialization => 1,
        Phase::Step => 2,
        Phase::Terminated => 3,
        Phase::Error => 4,
        Phase::Fatal => 5,
    }
}

/// Checks the header of a serialized state; returns phase, time, start time and the model
/// bytes.
fn parse_state_header<'a>(b: &'a [u8], guid: &str) -> Result<(Phase, f64, f64, &'a [u8]), String> {
    let short = || format!("truncated FMU state ({} bytes)", b.len());
    let rest = b
        .strip_prefix(STATE_MAGIC.as_slice())
        .ok_or_else(|| "not a serialized FMU state of this library (bad magic)".to_string())?;
    let n = u32::from_le_bytes(
        rest.get(..4)
            .ok_or_else(short)?
            .try_into()
            .map_err(|_| short())?,
    ) as usize;
    let g = rest.get(4..4 + n).ok_or_else(short)?;
    if g != guid.as_bytes() {
        return Err(format!(
            "the state was serialized by the model with GUID {:?}, this is {guid}",
            String::from_utf8_lossy(g)
        ));
    }
    let rest = &rest[4 + n..];
    let phase = match rest.first().ok_or_else(short)? {
        0 => Phase::Instantiated,
        1 => Phase::Initialization,
        2 => Phase::Step,
        3 => Phase::Terminated,
        4 => Phase::Error,
        c => return Err(format!("invalid phase code {c} in the FMU state")),
    };
    let f = |k: usize| -> Result<f64, String> {
        let x = rest.get(1 + 8 * k..9 + 8 * k).ok_or_else(short)?;
        let x = f64::from_le_bytes(x.try_into().map_err(|_| short())?);
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("non-finite time {x} in the FMU state"))
        }
    };
    Ok((phase, f(0)?, f(1)?, &rest[17..]))
}

/// Applies every start value of the table through its setter.
fn apply_starts<M>(vars: &[Variable<M>], model: &mut M) -> Result<(), crate::Error> {
    for v in vars {
        let r = match &v.access {
            Access::Real {
                set: Some(set),
                start: Some(x),
                ..
            } => set(model, *x),
            Access::Integer {
                set: Some(set),
                start: Some(x),
                ..
            } => set(model, *x),
            Access::Boolean {
                set: Some(set),
                start: Some(x),
                ..
            } => set(model, *x),
            _ => Ok(()),
        };
        r.map_err(|e| crate::Error::Table(format!("start value of {}: {e}", v.name)))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::cell::RefCell;
    use std::rc::Rc;

    use super::*;
    use crate::models::LoadSurrogate;
    use crate::models::load_surrogate::{shipped, vr};

    type Log = Rc<RefCell<Vec<(Status, String)>>>;

    fn inst() -> (Instance<LoadSurrogate>, Log) {
        let log: Log = Rc::default();
        let l2 = log.clone();
        let i = Instance::<LoadSurrogate>::new(
            "t",
            None,
            false,
            Box::new(move |s, _c, m| l2.borrow_mut().push((s, m.to_owned()))),
        )
        .unwrap();
        (i, log)
    }

    fn to_step(i: &mut Instance<LoadSurrogate>) {
        assert_eq!(i.setup_experiment(0.0, Some(10.0)), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        assert_eq!(i.phase(), Phase::Step);
    }

    #[test]
    fn legal_sequence_and_values() {
        let (mut i, log) = inst();
        to_step(&mut i);
        assert_eq!(i.set_real(&[vr::BELT_SPEED], &[0.7]), Status::Ok);
        let mut f = [0.0];
        assert_eq!(i.get_real(&[vr::SHEAR_FORCE], &mut f), Status::Ok);
        let running = shipped::raw().running_n();
        assert!(
            (f[0] - running).abs() <= 1e-9 * running,
            "{} vs {running}",
            f[0]
        );
        assert_eq!(i.do_step(0.0, 0.01), Status::Ok);
        assert_eq!(i.do_step(0.01, 0.01), Status::Ok);
        assert!((i.time_s() - 0.02).abs() < 1e-15);
        assert_eq!(i.terminate(), Status::Ok);
        assert_eq!(i.get_real(&[vr::SHEAR_FORCE], &mut f), Status::Ok);
        assert!(log.borrow().is_empty(), "{:?}", log.borrow());
    }

    #[test]
    fn out_of_order_calls_are_errors_and_change_nothing() {
        let (mut i, log) = inst();
        let mut f = [0.0];
        assert_eq!(i.do_step(0.0, 0.1), Status::Error);
        assert_eq!(i.get_real(&[vr::SHEAR_FORCE], &mut f), Status::Error);
        assert_eq!(i.exit_initialization_mode(), Status::Error);
        assert_eq!(i.terminate(), Status::Error);
        assert_eq!(i.phase(), Phase::Instantiated);
        to_step(&mut i);
        assert_eq!(i.setup_experiment(0.0, None), Status::Error);
        assert_eq!(i.enter_initialization_mode(), Status::Error);
        // a fixed parameter after initialization
        assert_eq!(i.set_real(&[vr::ACCEL_FILTER_TIME], &[0.5]), Status::Error);
        assert_eq!(
            i.set_boolean(&[vr::USE_ACCELERATION], &[false]),
            Status::Error
        );
        // an output is never settable
        assert_eq!(i.set_real(&[vr::SHEAR_FORCE], &[1.0]), Status::Error);
        // the tunable one is
        assert_eq!(i.set_real(&[vr::SCALE], &[2.0]), Status::Ok);
        assert_eq!(i.phase(), Phase::Step);
        let msgs: Vec<String> = log.borrow().iter().map(|m| m.1.clone()).collect();
        assert!(
            msgs.iter().any(|m| m.contains("accel_filter_time_s")),
            "{msgs:?}"
        );
        assert!(msgs.iter().all(|m| !m.is_empty()));
    }

    #[test]
    fn bad_arguments_are_errors() {
        let (mut i, log) = inst();
        to_step(&mut i);
        let mut f = [0.0];
        assert_eq!(i.get_real(&[999], &mut f), Status::Error);
        assert_eq!(
            i.get_boolean(&[vr::SHEAR_FORCE], &mut [false]),
            Status::Error
        );
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e3] {
            assert_eq!(i.set_real(&[vr::BELT_SPEED], &[x]), Status::Error, "{x}");
        }
        // atomic: nothing applied when one value of the call is bad
        assert_eq!(
            i.set_real(&[vr::BELT_SPEED, 999], &[0.7, 1.0]),
            Status::Error
        );
        assert_eq!(i.get_real(&[vr::SHEAR_FORCE], &mut f), Status::Ok);
        let standstill = shipped::raw().standstill_n();
        assert!(
            (f[0] - standstill).abs() <= 1e-9 * standstill,
            "speed stayed 0: {} vs {standstill}",
            f[0]
        );
        assert_eq!(i.get_real(&[vr::BELT_SPEED], &mut f), Status::Ok);
        assert_eq!(f[0], 0.0, "the speed of the refused call was not applied");
        for h in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(i.do_step(0.0, h), Status::Error, "h = {h}");
        }
        assert_eq!(i.do_step(f64::NAN, 0.1), Status::Error);
        assert_eq!(i.do_step(0.5, 0.1), Status::Error, "time mismatch");
        assert_eq!(
            i.get_or_set_string("fmi2GetString", &[vr::SCALE]),
            Status::Error
        );
        assert_eq!(i.get_or_set_string("fmi2GetString", &[]), Status::Ok);
        assert_eq!(i.phase(), Phase::Step);
        assert_eq!(i.do_step(0.0, 0.1), Status::Ok, "still usable");
        assert!(log.borrow().iter().all(|(s, _)| *s == Status::Error));
        assert!(
            log.borrow()
                .iter()
                .any(|(_, m)| m.contains("unknown value reference 999"))
        );
    }

    #[test]
    fn reset_restores_the_initial_state() {
        let (mut i, _) = inst();
        let fresh = {
            let (mut j, _) = inst();
            to_step(&mut j);
            let mut f = [0.0; 2];
            j.get_real(&[vr::SHEAR_FORCE, vr::BELT_ACCEL], &mut f);
            f
        };
        to_step(&mut i);
        i.set_real(&[vr::BELT_SPEED, vr::SCALE], &[0.3, 3.0]);
        i.do_step(0.0, 0.1);
        i.set_real(&[vr::BELT_SPEED], &[0.7]);
        i.do_step(0.1, 0.1);
        assert_eq!(i.reset(), Status::Ok);
        assert_eq!(i.phase(), Phase::Instantiated);
        to_step(&mut i);
        let mut f = [0.0; 2];
        i.get_real(&[vr::SHEAR_FORCE, vr::BELT_ACCEL], &mut f);
        assert_eq!(f, fresh);
        assert_eq!(i.time_s(), 0.0);
    }

    #[test]
    fn saved_state_round_trip() {
        let (mut i, _) = inst();
        to_step(&mut i);
        i.set_real(&[vr::BELT_SPEED], &[0.2]);
        i.do_step(0.0, 0.1);
        let s = i.save_state().unwrap();
        let mut a = [0.0; 2];
        i.set_real(&[vr::BELT_SPEED], &[0.6]);
        i.do_step(0.1, 0.1);
        i.get_real(&[vr::SHEAR_FORCE, vr::BELT_ACCEL], &mut a);
        assert_eq!(i.restore_state(&s), Status::Ok);
        assert!((i.time_s() - 0.1).abs() < 1e-15);
        i.set_real(&[vr::BELT_SPEED], &[0.6]);
        i.do_step(0.1, 0.1);
        let mut b = [0.0; 2];
        i.get_real(&[vr::SHEAR_FORCE, vr::BELT_ACCEL], &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn instances_are_independent() {
        let (mut a, _) = inst();
        let (mut b, _) = inst();
        to_step(&mut a);
        to_step(&mut b);
        a.set_real(&[vr::BELT_SPEED, vr::SCALE], &[0.7, 2.0]);
        let (mut fa, mut fb) = ([0.0], [0.0]);
        a.get_real(&[vr::SHEAR_FORCE], &mut fa);
        b.get_real(&[vr::SHEAR_FORCE], &mut fb);
        let r = shipped::raw();
        assert!((fa[0] - 2.0 * r.running_n()).abs() <= 1e-9 * fa[0]);
        assert!((fb[0] - r.standstill_n()).abs() <= 1e-9 * fb[0]);
    }

    #[test]
    fn start_values_are_the_values_in_use() {
        let (mut i, _) = inst();
        to_step(&mut i);
        for v in LoadSurrogate::variables() {
            if let Access::Real { start: Some(s), .. } = &v.access {
                let mut x = [f64::NAN];
                assert_eq!(i.get_real(&[v.vr], &mut x), Status::Ok);
                assert_eq!(x[0], *s, "{}", v.name);
            }
        }
    }

    #[test]
    fn a_panicking_model_poisons_only_its_instance() {
        let (mut i, log) = inst();
        i.poison("test");
        assert_eq!(i.do_step(0.0, 0.1), Status::Fatal);
        assert_eq!(i.reset(), Status::Fatal);
        assert!(log.borrow().iter().any(|(s, _)| *s == Status::Fatal));
        let (mut j, _) = inst();
        to_step(&mut j);
    }
}
