//! FMI 2.0 Co-Simulation C interface, generic over a [`CoSimModel`].
//!
//! Each function here is the body of one exported `fmi2*` symbol; [`crate::export_fmi2!`]
//! generates the `#[no_mangle]` wrappers in a cdylib. Every body:
//! - checks the component pointer against the registry of live instances of this model
//!   (null, freed or foreign pointers give `fmi2Error`, never a dereference),
//! - checks every array pointer for null before building a slice,
//! - runs inside `catch_unwind`: a panic becomes `fmi2Fatal` (or a null instance) and the
//!   instance is marked unusable — it never unwinds into the importer.
//!
//! The file is long because the standard's C API is wide: one body per `fmi2*` function of
//! FMI 2.0 Co-Simulation, each a few checked lines; splitting them would scatter one interface.
#![allow(
    non_camel_case_types,
    non_snake_case,
    non_upper_case_globals,
    missing_docs
)]

use std::any::TypeId;
use std::collections::HashMap;
use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;

use crate::instance::{Instance, LogSink, Status};
use crate::model::CoSimModel;
use crate::state::{FMI2_CALLS, FMI2_SERIALIZE_CALLS, StateRegistry};
use crate::uri::resource_path_from_uri;

pub type fmi2Component = *mut c_void;
pub type fmi2ComponentEnvironment = *mut c_void;
pub type fmi2FMUstate = *mut c_void;
pub type fmi2ValueReference = c_uint;
pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
pub type fmi2Boolean = c_int;
pub type fmi2Char = c_char;
pub type fmi2String = *const fmi2Char;
pub type fmi2Byte = c_char;
pub type fmi2Status = c_int;
pub type fmi2Type = c_int;
pub type fmi2StatusKind = c_int;

pub const fmi2OK: fmi2Status = 0;
pub const fmi2Warning: fmi2Status = 1;
pub const fmi2Discard: fmi2Status = 2;
pub const fmi2Error: fmi2Status = 3;
pub const fmi2Fatal: fmi2Status = 4;
pub const fmi2CoSimulation: fmi2Type = 1;
pub const fmi2True: fmi2Boolean = 1;
pub const fmi2False: fmi2Boolean = 0;
pub const fmi2LastSuccessfulTime: fmi2StatusKind = 2;
pub const fmi2Terminated: fmi2StatusKind = 3;

/// `fmi2CallbackLogger`: printf-style and variadic. We always pass `"%s"` and the message.
pub type fmi2CallbackLogger = Option<
    unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        ...
    ),
>;

/// `fmi2CallbackFunctions` (FMI 2.0 §2.1.5).
#[repr(C)]
pub struct fmi2CallbackFunctions {
    pub logger: fmi2CallbackLogger,
    pub allocateMemory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub freeMemory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub stepFinished: Option<unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2Status)>,
    pub componentEnvironment: fmi2ComponentEnvironment,
}

/// Log categories declared in the XML and accepted by `fmi2SetDebugLogging`.
pub const LOG_CATEGORIES: [(&str, &str); 4] = [
    ("logStatusWarning", "Warnings"),
    (
        "logStatusError",
        "Errors: rejected calls, bad arguments, failed steps",
    ),
    (
        "logStatusFatal",
        "Fatal: internal errors, the instance must be freed",
    ),
    ("logCalls", "Debug: instantiation and calls"),
];

/// What an instance pointer handed to the importer points at.
pub struct Component<M: CoSimModel> {
    inst: Instance<M>,
    /// FMU states handed out by `fmi2GetFMUstate` and not yet freed.
    states: StateRegistry<M>,
}

/// Live instance addresses of every model in this library (FMI 2 and FMI 3), with the type of
/// the instance object, so that a stale or foreign pointer is refused instead of dereferenced.
static LIVE: Mutex<Option<HashMap<usize, TypeId>>> = Mutex::new(None);

pub(crate) fn registry_insert<M: 'static>(addr: usize) {
    let mut g = LIVE.lock().unwrap_or_else(|p| p.into_inner());
    g.get_or_insert_with(HashMap::new)
        .insert(addr, TypeId::of::<M>());
}

pub(crate) fn registry_remove<M: 'static>(addr: usize) -> bool {
    let mut g = LIVE.lock().unwrap_or_else(|p| p.into_inner());
    let map = g.get_or_insert_with(HashMap::new);
    if map.get(&addr) == Some(&TypeId::of::<M>()) {
        map.remove(&addr);
        true
    } else {
        false
    }
}

pub(crate) fn registry_contains<M: 'static>(addr: usize) -> bool {
    let g = LIVE.lock().unwrap_or_else(|p| p.into_inner());
    g.as_ref()
        .is_some_and(|m| m.get(&addr) == Some(&TypeId::of::<M>()))
}

/// Copies the importer's logger so that the callbacks struct need not outlive the call.
struct Logger {
    callback: fmi2CallbackLogger,
    env: fmi2ComponentEnvironment,
    name: CString,
}

impl Logger {
    fn log(&self, status: Status, category: &str, msg: &str) {
        let Some(cb) = self.callback else { return };
        let cat = CString::new(category).unwrap_or_default();
        let msg = CString::new(msg.replace('\0', " ")).unwrap_or_default();
        // SAFETY: `cb` is the importer's logger (non-null, checked by Option); every string
        // argument is a valid NUL-terminated C string that lives until the call returns, and
        // the format "%s" consumes exactly the one variadic `char*` argument passed.
        unsafe {
            cb(
                self.env,
                self.name.as_ptr(),
                status as fmi2Status,
                cat.as_ptr(),
                c"%s".as_ptr(),
                msg.as_ptr(),
            );
        }
    }
}

fn sink(logger: Logger) -> LogSink {
    Box::new(move |s, cat, msg| logger.log(s, cat, msg))
}

/// Reads a C string argument; `None` if null or not UTF-8.
///
/// # Safety
/// `p` is null or points to a NUL-terminated string valid for the duration of the call.
pub(crate) unsafe fn c_str<'a>(p: fmi2String) -> Option<&'a str> {
    if p.is_null() {
        return None;
    }
    // SAFETY: non-null and NUL-terminated by the FMI contract (see the function's contract).
    unsafe { CStr::from_ptr(p) }.to_str().ok()
}

/// Looks `c` up in the registry and returns the component.
///
/// # Safety
/// The importer does not use the same component from two threads at once (FMI 2.0 §2.1.3).
unsafe fn component<'a, M: CoSimModel>(c: fmi2Component) -> Option<&'a mut Component<M>> {
    if c.is_null() || !registry_contains::<Component<M>>(c as usize) {
        return None;
    }
    // SAFETY: the address is registered for type `M`, so it came from `Box::into_raw` of a
    // `Component<M>` in `instantiate` and has not been freed (free removes it first).
    Some(unsafe { &mut *(c as *mut Component<M>) })
}

/// Runs `f` on the component with panic protection.
///
/// # Safety
/// As [`component`].
unsafe fn with<M: CoSimModel>(
    c: fmi2Component,
    call: &'static str,
    f: impl FnOnce(&mut Component<M>) -> Status,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    let Some(comp) = (unsafe { component::<M>(c) }) else {
        return fmi2Error;
    };
    match catch_unwind(AssertUnwindSafe(|| f(&mut *comp))) {
        Ok(s) => s as fmi2Status,
        Err(_) => {
            let _ = catch_unwind(AssertUnwindSafe(|| comp.inst.poison(call)));
            fmi2Fatal
        }
    }
}

/// Builds a slice from an importer array, refusing null with `n > 0`.
///
/// # Safety
/// If non-null, `p` points to `n` initialised elements valid for the call.
pub(crate) unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: non-null, `n` elements by the FMI contract.
        Some(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// Mutable variant of [`slice`].
///
/// # Safety
/// If non-null, `p` points to `n` writable elements valid for the call.
pub(crate) unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        // SAFETY: non-null, `n` writable elements by the FMI contract.
        Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

pub fn get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

pub fn get_version() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// Arguments as in FMI 2.0 `fmi2Instantiate`.
pub unsafe fn instantiate<M: CoSimModel>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-null; the struct is valid for the duration of the call (FMI 2.0).
        let f = unsafe { &*functions };
        // SAFETY: importer strings are NUL-terminated or null.
        let name = unsafe { c_str(instance_name) };
        let logger = Logger {
            callback: f.logger,
            env: f.componentEnvironment,
            name: CString::new(name.unwrap_or("?")).unwrap_or_default(),
        };
        let Some(name) = name else {
            logger.log(
                Status::Error,
                "logStatusError",
                "fmi2Instantiate: instanceName is null",
            );
            return std::ptr::null_mut();
        };
        if fmu_type != fmi2CoSimulation {
            logger.log(
                Status::Error,
                "logStatusError",
                &format!(
                    "fmi2Instantiate: {} supports Co-Simulation only (fmuType {fmu_type})",
                    M::INFO.model_identifier
                ),
            );
            return std::ptr::null_mut();
        }
        // SAFETY: as above.
        let g = unsafe { c_str(guid) };
        if g != Some(M::INFO.guid) {
            logger.log(
                Status::Error,
                "logStatusError",
                &format!(
                    "fmi2Instantiate: GUID {:?} does not match {} of this binary",
                    g.unwrap_or("(null)"),
                    M::INFO.guid
                ),
            );
            return std::ptr::null_mut();
        }
        // SAFETY: as above.
        let res = match unsafe { c_str(resource_location) } {
            None | Some("") => None,
            Some(uri) => match resource_path_from_uri(uri) {
                Ok(p) => Some(p),
                Err(e) => {
                    logger.log(
                        Status::Error,
                        "logStatusError",
                        &format!("fmi2Instantiate: {e}"),
                    );
                    return std::ptr::null_mut();
                }
            },
        };
        match Instance::<M>::new(name, res.as_deref(), logging_on != 0, sink(logger)) {
            Ok(inst) => {
                let b = Box::new(Component {
                    inst,
                    states: StateRegistry::new(FMI2_CALLS),
                });
                let p = Box::into_raw(b);
                registry_insert::<Component<M>>(p as usize);
                p as fmi2Component
            }
            Err(_) => std::ptr::null_mut(), // already logged
        }
    }));
    r.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// `c` is null or a value returned by `instantiate` (a stale one is refused).
pub unsafe fn free_instance<M: CoSimModel>(c: fmi2Component) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if c.is_null() || !registry_remove::<Component<M>>(c as usize) {
            return;
        }
        // SAFETY: the address was registered (so it is a live `Box<Component<M>>`) and is now
        // removed from the registry, so no later call can reach it.
        // Dropping it drops the states still registered with it.
        drop(unsafe { Box::from_raw(c as *mut Component<M>) });
    }));
}

/// # Safety
/// FMI 2.0 `fmi2SetDebugLogging` arguments.
pub unsafe fn set_debug_logging<M: CoSimModel>(
    c: fmi2Component,
    logging_on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi2SetDebugLogging", |comp| {
            // SAFETY: `n` category strings by the FMI contract.
            let Some(cats) = slice(categories, n) else {
                return comp.inst.error("fmi2SetDebugLogging: categories is null");
            };
            for &cat in cats {
                // SAFETY: each entry is a C string or null.
                match c_str(cat) {
                    Some(s) if LOG_CATEGORIES.iter().any(|(k, _)| *k == s) => {}
                    other => {
                        return comp.inst.error(&format!(
                            "fmi2SetDebugLogging: unknown category {other:?} (known: {})",
                            LOG_CATEGORIES.map(|c| c.0).join(", ")
                        ));
                    }
                }
            }
            comp.inst.set_debug_logging(logging_on != 0);
            Status::Ok
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn setup_experiment<M: CoSimModel>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start_time: fmi2Real,
    stop_time_defined: fmi2Boolean,
    stop_time: fmi2Real,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi2SetupExperiment", |comp| {
            let stop = (stop_time_defined != 0).then_some(stop_time);
            comp.inst.setup_experiment(start_time, stop)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn enter_initialization_mode<M: CoSimModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi2EnterInitializationMode", |comp| {
            comp.inst.enter_initialization_mode()
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn exit_initialization_mode<M: CoSimModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi2ExitInitializationMode", |comp| {
            comp.inst.exit_initialization_mode()
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn terminate<M: CoSimModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe { with::<M>(c, "fmi2Terminate", |comp| comp.inst.terminate()) }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn reset<M: CoSimModel>(c: fmi2Component) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe { with::<M>(c, "fmi2Reset", |comp| comp.inst.reset()) }
}

macro_rules! getter {
    ($fn:ident, $cty:ty, $inst:ident, $rty:ty, $conv:expr, $init:expr, $call:literal) => {
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` point to `nvr` elements.
        pub unsafe fn $fn<M: CoSimModel>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *mut $cty,
        ) -> fmi2Status {
            // SAFETY: FMI contract on `c`.
            unsafe {
                with::<M>(c, $call, |comp| {
                    // SAFETY: `nvr` elements each, by the FMI contract.
                    let (Some(vrs), Some(out)) = (slice(vr, nvr), slice_mut(value, nvr)) else {
                        return comp.inst.error(concat!($call, ": null array with nvr > 0"));
                    };
                    let mut tmp: Vec<$rty> = vec![$init; nvr];
                    let s = comp.inst.$inst(vrs, &mut tmp);
                    if s == Status::Ok {
                        for (o, x) in out.iter_mut().zip(tmp) {
                            *o = $conv(x);
                        }
                    }
                    s
                })
            }
        }
    };
}

macro_rules! setter {
    ($fn:ident, $cty:ty, $inst:ident, $conv:expr, $call:literal) => {
        /// # Safety
        /// FMI 2.0 arguments: `vr` and `value` point to `nvr` elements.
        pub unsafe fn $fn<M: CoSimModel>(
            c: fmi2Component,
            vr: *const fmi2ValueReference,
            nvr: usize,
            value: *const $cty,
        ) -> fmi2Status {
            // SAFETY: FMI contract on `c`.
            unsafe {
                with::<M>(c, $call, |comp| {
                    // SAFETY: `nvr` elements each, by the FMI contract.
                    let (Some(vrs), Some(vals)) = (slice(vr, nvr), slice(value, nvr)) else {
                        return comp.inst.error(concat!($call, ": null array with nvr > 0"));
                    };
                    let conv: Vec<_> = vals.iter().map(|&x| $conv(x)).collect();
                    comp.inst.$inst(vrs, &conv)
                })
            }
        }
    };
}

getter!(get_real, fmi2Real, get_real, f64, |x| x, 0.0, "fmi2GetReal");
getter!(
    get_integer,
    fmi2Integer,
    get_integer,
    i32,
    |x| x,
    0,
    "fmi2GetInteger"
);
getter!(
    get_boolean,
    fmi2Boolean,
    get_boolean,
    bool,
    |x: bool| if x { fmi2True } else { fmi2False },
    false,
    "fmi2GetBoolean"
);
setter!(set_real, fmi2Real, set_real, |x| x, "fmi2SetReal");
setter!(
    set_integer,
    fmi2Integer,
    set_integer,
    |x| x,
    "fmi2SetInteger"
);
setter!(
    set_boolean,
    fmi2Boolean,
    set_boolean,
    |x: fmi2Boolean| x != 0,
    "fmi2SetBoolean"
);

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_string<M: CoSimModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *mut fmi2String,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi2GetString", |comp| match slice(vr, nvr) {
            Some(vrs) => comp.inst.get_or_set_string("fmi2GetString", vrs),
            None => comp.inst.error("fmi2GetString: null array with nvr > 0"),
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set_string<M: CoSimModel>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *const fmi2String,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi2SetString", |comp| match slice(vr, nvr) {
            Some(vrs) => comp.inst.get_or_set_string("fmi2SetString", vrs),
            None => comp.inst.error("fmi2SetString: null array with nvr > 0"),
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_fmu_state<M: CoSimModel>(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`; `state` is null or a writable slot (FMI contract).
    unsafe {
        with::<M>(c, "fmi2GetFMUstate", |comp| {
            comp.states.save(&mut comp.inst, state)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn set_fmu_state<M: CoSimModel>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi2SetFMUstate", |comp| {
            comp.states.restore(&mut comp.inst, state)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn serialized_fmu_state_size<M: CoSimModel>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`; `size` is null or writable (FMI contract).
    unsafe {
        with::<M>(c, "fmi2SerializedFMUstateSize", |comp| {
            comp.states
                .serialized_size(&mut comp.inst, FMI2_SERIALIZE_CALLS, state, size)
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn serialize_fmu_state<M: CoSimModel>(
    c: fmi2Component,
    state: fmi2FMUstate,
    buf: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`; `buf` is null or `size` writable bytes (FMI contract).
    unsafe {
        with::<M>(c, "fmi2SerializeFMUstate", |comp| {
            comp.states.serialize(
                &mut comp.inst,
                FMI2_SERIALIZE_CALLS,
                state,
                buf as *mut u8,
                size,
            )
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn deserialize_fmu_state<M: CoSimModel>(
    c: fmi2Component,
    buf: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`; `buf` is null or `size` readable bytes, `state` null or
    // a writable slot (FMI contract).
    unsafe {
        with::<M>(c, "fmi2DeSerializeFMUstate", |comp| {
            comp.states.deserialize(
                &mut comp.inst,
                FMI2_SERIALIZE_CALLS,
                buf as *const u8,
                size,
                state,
            )
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn free_fmu_state<M: CoSimModel>(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`; `state` is null or a writable slot (FMI contract).
    unsafe {
        with::<M>(c, "fmi2FreeFMUstate", |comp| {
            comp.states.free(&mut comp.inst, state)
        })
    }
}

/// Calls that the capability flags declare unsupported: log and refuse.
///
/// # Safety
/// FMI contract on `c`.
pub unsafe fn unsupported<M: CoSimModel>(c: fmi2Component, call: &'static str) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, call, |comp| {
            comp.inst.error(&format!(
                "{call} is not supported by {} (see the capability flags in modelDescription.xml)",
                M::INFO.model_identifier
            ))
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn do_step<M: CoSimModel>(
    c: fmi2Component,
    t: fmi2Real,
    h: fmi2Real,
    _no_set_prior: fmi2Boolean,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe { with::<M>(c, "fmi2DoStep", |comp| comp.inst.do_step(t, h)) }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_real_status<M: CoSimModel>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi2GetRealStatus", |comp| {
            if value.is_null() {
                return comp.inst.error("fmi2GetRealStatus: value is null");
            }
            if kind != fmi2LastSuccessfulTime {
                return comp.inst.error(&format!(
                    "fmi2GetRealStatus: status kind {kind} not available"
                ));
            }
            // SAFETY: non-null, writable (FMI contract).
            *value = comp.inst.time_s();
            Status::Ok
        })
    }
}

/// # Safety
/// FMI 2.0 arguments.
pub unsafe fn get_boolean_status<M: CoSimModel>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi2GetBooleanStatus", |comp| {
            if value.is_null() {
                return comp.inst.error("fmi2GetBooleanStatus: value is null");
            }
            if kind != fmi2Terminated {
                return comp.inst.error(&format!(
                    "fmi2GetBooleanStatus: status kind {kind} not available"
                ));
            }
            // SAFETY: non-null, writable (FMI contract). The slave never asks to terminate.
            *value = fmi2False;
            Status::Ok
        })
    }
}

/// Exports the 34 FMI 2.0 Co-Simulation functions for model type `$m` from a cdylib.
#[macro_export]
macro_rules! export_fmi2 {
    ($m:ty) => {
        mod __fmi2_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc)]
            use super::*;
            use std::ffi::{c_char, c_void};
            use $crate::fmi2 as f;
            use $crate::fmi2::{
                fmi2Boolean, fmi2Byte, fmi2CallbackFunctions, fmi2Component, fmi2FMUstate,
                fmi2Integer, fmi2Real, fmi2Status, fmi2StatusKind, fmi2String, fmi2Type,
                fmi2ValueReference,
            };
            type M = $m;

            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                f::get_types_platform()
            }
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                f::get_version()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: fmi2Component,
                on: fmi2Boolean,
                n: usize,
                cats: *const fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::set_debug_logging::<M>(c, on, n, cats) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: fmi2String,
                ty: fmi2Type,
                guid: fmi2String,
                res: fmi2String,
                cb: *const fmi2CallbackFunctions,
                visible: fmi2Boolean,
                logging: fmi2Boolean,
            ) -> fmi2Component {
                // SAFETY: forwarded FMI contract.
                unsafe { f::instantiate::<M>(name, ty, guid, res, cb, visible, logging) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
                // SAFETY: forwarded FMI contract.
                unsafe { f::free_instance::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: fmi2Component,
                tol_def: fmi2Boolean,
                tol: fmi2Real,
                start: fmi2Real,
                stop_def: fmi2Boolean,
                stop: fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::setup_experiment::<M>(c, tol_def, tol, start, stop_def, stop) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::enter_initialization_mode::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::exit_initialization_mode::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::terminate::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::reset::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::get_real::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::get_integer::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::get_boolean::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *mut fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::get_string::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetReal(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::set_real::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::set_integer::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::set_boolean::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetString(
                c: fmi2Component,
                vr: *const fmi2ValueReference,
                n: usize,
                v: *const fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::set_string::<M>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::get_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::set_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: fmi2Component,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::free_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: fmi2Component,
                s: fmi2FMUstate,
                size: *mut usize,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::serialized_fmu_state_size::<M>(c, s, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: fmi2Component,
                s: fmi2FMUstate,
                b: *mut fmi2Byte,
                n: usize,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::serialize_fmu_state::<M>(c, s, b, n) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: fmi2Component,
                b: *const fmi2Byte,
                n: usize,
                s: *mut fmi2FMUstate,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::deserialize_fmu_state::<M>(c, b, n, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: fmi2Component,
                _u: *const fmi2ValueReference,
                _nu: usize,
                _z: *const fmi2ValueReference,
                _nz: usize,
                _dv: *const fmi2Real,
                _dz: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::unsupported::<M>(c, "fmi2GetDirectionalDerivative") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _order: *const fmi2Integer,
                _v: *const fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::unsupported::<M>(c, "fmi2SetRealInputDerivatives") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: fmi2Component,
                _vr: *const fmi2ValueReference,
                _n: usize,
                _order: *const fmi2Integer,
                _v: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::unsupported::<M>(c, "fmi2GetRealOutputDerivatives") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DoStep(
                c: fmi2Component,
                t: fmi2Real,
                h: fmi2Real,
                no_prior: fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::do_step::<M>(c, t, h, no_prior) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::unsupported::<M>(c, "fmi2CancelStep") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: fmi2Component,
                _k: fmi2StatusKind,
                _v: *mut fmi2Status,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::unsupported::<M>(c, "fmi2GetStatus") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Real,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::get_real_status::<M>(c, k, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: fmi2Component,
                _k: fmi2StatusKind,
                _v: *mut fmi2Integer,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::unsupported::<M>(c, "fmi2GetIntegerStatus") }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: fmi2Component,
                k: fmi2StatusKind,
                v: *mut fmi2Boolean,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::get_boolean_status::<M>(c, k, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: fmi2Component,
                _k: fmi2StatusKind,
                _v: *mut fmi2String,
            ) -> fmi2Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::unsupported::<M>(c, "fmi2GetStringStatus") }
            }
            // Keep the c_void import used even if no function above needs it directly.
            #[allow(dead_code)]
            type _Unused = *mut c_void;
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::load_surrogate::vr;
    use crate::models::{DriveModel, LoadSurrogate};

    fn callbacks() -> fmi2CallbackFunctions {
        fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        }
    }

    fn guid() -> CString {
        CString::new(LoadSurrogate::INFO.guid).unwrap()
    }

    // SAFETY (whole test module): every pointer passed is either null (which the layer must
    // refuse) or points to live local data for the duration of the call.

    #[test]
    fn instantiate_refuses_bad_arguments() {
        let cb = callbacks();
        let (name, g, bad) = (c"i", guid(), c"{not-the-guid}");
        unsafe {
            let n = std::ptr::null();
            assert!(
                instantiate::<LoadSurrogate>(
                    name.as_ptr(),
                    1,
                    g.as_ptr(),
                    n,
                    std::ptr::null(),
                    0,
                    0
                )
                .is_null()
            );
            assert!(
                instantiate::<LoadSurrogate>(name.as_ptr(), 1, bad.as_ptr(), n, &cb, 0, 0)
                    .is_null()
            );
            assert!(
                instantiate::<LoadSurrogate>(name.as_ptr(), 0, g.as_ptr(), n, &cb, 0, 0).is_null()
            );
            assert!(instantiate::<LoadSurrogate>(n, 1, g.as_ptr(), n, &cb, 0, 0).is_null());
            assert!(
                instantiate::<LoadSurrogate>(
                    name.as_ptr(),
                    1,
                    g.as_ptr(),
                    c"http://x".as_ptr(),
                    &cb,
                    0,
                    0
                )
                .is_null()
            );
            let c = instantiate::<LoadSurrogate>(name.as_ptr(), 1, g.as_ptr(), n, &cb, 0, 0);
            assert!(!c.is_null());
            free_instance::<LoadSurrogate>(c);
        }
    }

    #[test]
    fn pointers_are_checked() {
        let cb = callbacks();
        let g = guid();
        unsafe {
            let c = instantiate::<LoadSurrogate>(
                c"i".as_ptr(),
                1,
                g.as_ptr(),
                std::ptr::null(),
                &cb,
                0,
                0,
            );
            assert_eq!(
                do_step::<LoadSurrogate>(c, 0.0, 0.1, 1),
                fmi2Error,
                "before init"
            );
            assert_eq!(
                setup_experiment::<LoadSurrogate>(c, 0, 0.0, 0.0, 0, 0.0),
                fmi2OK
            );
            assert_eq!(enter_initialization_mode::<LoadSurrogate>(c), fmi2OK);
            assert_eq!(exit_initialization_mode::<LoadSurrogate>(c), fmi2OK);
            let vrs = [vr::SHEAR_FORCE];
            let mut out = [0.0];
            assert_eq!(
                get_real::<LoadSurrogate>(c, std::ptr::null(), 1, out.as_mut_ptr()),
                fmi2Error
            );
            assert_eq!(
                get_real::<LoadSurrogate>(c, vrs.as_ptr(), 1, std::ptr::null_mut()),
                fmi2Error
            );
            assert_eq!(
                get_real::<LoadSurrogate>(c, std::ptr::null(), 0, std::ptr::null_mut()),
                fmi2OK
            );
            assert_eq!(
                get_real::<LoadSurrogate>(c, vrs.as_ptr(), 1, out.as_mut_ptr()),
                fmi2OK
            );
            // at rest (speed start 0): the shipped table's standstill force
            let standstill = crate::models::load_surrogate::shipped::raw().standstill_n();
            assert!((out[0] - standstill).abs() <= 1e-9 * standstill);
            // the component of another model type is refused, not reinterpreted
            assert_eq!(do_step::<DriveModel>(c, 0.0, 0.1, 1), fmi2Error);
            // FMU state
            let mut s: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(get_fmu_state::<LoadSurrogate>(c, &mut s), fmi2OK);
            assert!(!s.is_null());
            assert_eq!(
                set_fmu_state::<LoadSurrogate>(c, 0x10 as fmi2FMUstate),
                fmi2Error
            );
            assert_eq!(set_fmu_state::<LoadSurrogate>(c, s), fmi2OK);
            assert_eq!(free_fmu_state::<LoadSurrogate>(c, &mut s), fmi2OK);
            assert!(s.is_null());
            assert_eq!(
                get_fmu_state::<LoadSurrogate>(c, std::ptr::null_mut()),
                fmi2Error
            );
            // a state left allocated is freed with the instance
            let mut s2: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(get_fmu_state::<LoadSurrogate>(c, &mut s2), fmi2OK);
            free_instance::<LoadSurrogate>(c);
            // after free: refused, and a second free is harmless
            assert_eq!(do_step::<LoadSurrogate>(c, 0.0, 0.1, 1), fmi2Error);
            assert_eq!(reset::<LoadSurrogate>(c), fmi2Error);
            free_instance::<LoadSurrogate>(c);
            assert_eq!(terminate::<LoadSurrogate>(std::ptr::null_mut()), fmi2Error);
        }
    }
}
