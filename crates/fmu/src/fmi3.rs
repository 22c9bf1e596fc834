//! FMI 3.0 Co-Simulation C interface, generic over a [`CoSimModel`] — the same
//! [`Instance`] state machine as FMI 2.0, with FMI 3 types (`fmi3Boolean` is a C `bool`,
//! the logger is not variadic, the resource location is a plain path) and the
//! independent variable `time` at value reference [`TIME_VR`].
//!
//! Only Co-Simulation is provided: Model Exchange and Scheduled Execution instantiation
//! return null with a logged message, and every function of those interfaces (and of the
//! optional capabilities declared false) returns `fmi3Error`. As in [`crate::fmi2`], every
//! body checks the instance pointer against the registry, checks array pointers, and runs
//! inside `catch_unwind`.
//!
//! The file is long because the standard's C API is wide: one body per `fmi3*` function of
//! FMI 3.0 Co-Simulation, each a few checked lines; splitting them would scatter one interface.
#![allow(
    non_camel_case_types,
    non_snake_case,
    non_upper_case_globals,
    missing_docs
)]

use std::ffi::{CString, c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

use crate::fmi2::{
    LOG_CATEGORIES, c_str, registry_contains, registry_insert, registry_remove, slice, slice_mut,
};
use crate::instance::{Instance, LogSink, Status};
use crate::model::CoSimModel;
use crate::state::{FMI3_CALLS, FMI3_SERIALIZE_CALLS, StateRegistry};
use crate::xml::TIME_VR;

pub type fmi3Instance = *mut c_void;
pub type fmi3InstanceEnvironment = *mut c_void;
pub type fmi3FMUState = *mut c_void;
pub type fmi3ValueReference = u32;
pub type fmi3Float64 = f64;
pub type fmi3Float32 = f32;
pub type fmi3Int32 = i32;
pub type fmi3Boolean = bool;
pub type fmi3String = *const c_char;
pub type fmi3Byte = u8;
pub type fmi3Binary = *const u8;
pub type fmi3Clock = bool;
pub type fmi3Status = c_int;
pub type fmi3IntervalQualifier = c_int;
pub type fmi3DependencyKind = c_int;

pub const fmi3OK: fmi3Status = 0;
pub const fmi3Error: fmi3Status = 3;
pub const fmi3Fatal: fmi3Status = 4;

/// `fmi3LogMessageCallback` (not variadic in FMI 3).
pub type fmi3LogMessageCallback =
    Option<unsafe extern "C" fn(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String)>;

/// What an `fmi3Instance` points at.
pub struct Component3<M: CoSimModel> {
    inst: Instance<M>,
    states: StateRegistry<M>,
}

struct Logger3 {
    callback: fmi3LogMessageCallback,
    env: fmi3InstanceEnvironment,
}

impl Logger3 {
    fn log(&self, status: Status, category: &str, msg: &str) {
        let Some(cb) = self.callback else { return };
        let cat = CString::new(category).unwrap_or_default();
        let msg = CString::new(msg.replace('\0', " ")).unwrap_or_default();
        // SAFETY: `cb` is the importer's non-null callback; both strings are valid
        // NUL-terminated C strings alive until the call returns.
        unsafe { cb(self.env, status as fmi3Status, cat.as_ptr(), msg.as_ptr()) }
    }
}

/// # Safety
/// The importer does not use one instance from two threads at once.
unsafe fn component<'a, M: CoSimModel>(c: fmi3Instance) -> Option<&'a mut Component3<M>> {
    if c.is_null() || !registry_contains::<Component3<M>>(c as usize) {
        return None;
    }
    // SAFETY: registered for this type, so a live `Box<Component3<M>>` (freeing removes it
    // from the registry first).
    Some(unsafe { &mut *(c as *mut Component3<M>) })
}

/// # Safety
/// As [`component`].
unsafe fn with<M: CoSimModel>(
    c: fmi3Instance,
    call: &'static str,
    f: impl FnOnce(&mut Component3<M>) -> Status,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    let Some(comp) = (unsafe { component::<M>(c) }) else {
        return fmi3Error;
    };
    match catch_unwind(AssertUnwindSafe(|| f(&mut *comp))) {
        Ok(s) => s as fmi3Status,
        Err(_) => {
            let _ = catch_unwind(AssertUnwindSafe(|| comp.inst.poison(call)));
            fmi3Fatal
        }
    }
}

pub fn get_version() -> *const c_char {
    c"3.0".as_ptr()
}

/// # Safety
/// FMI 3.0 `fmi3InstantiateCoSimulation` arguments.
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate_cs<M: CoSimModel>(
    instance_name: fmi3String,
    token: fmi3String,
    resource_path: fmi3String,
    _visible: fmi3Boolean,
    logging_on: fmi3Boolean,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
) -> fmi3Instance {
    let r = catch_unwind(AssertUnwindSafe(|| {
        let logger = Logger3 { callback: log, env };
        // SAFETY: importer strings are NUL-terminated or null.
        let Some(name) = (unsafe { c_str(instance_name) }) else {
            logger.log(
                Status::Error,
                "logStatusError",
                "fmi3InstantiateCoSimulation: instanceName is null",
            );
            return std::ptr::null_mut();
        };
        // SAFETY: as above.
        let tok = unsafe { c_str(token) };
        if tok != Some(M::INFO.guid) {
            logger.log(
                Status::Error,
                "logStatusError",
                &format!(
                    "fmi3InstantiateCoSimulation: instantiationToken {:?} does not match {} of this binary",
                    tok.unwrap_or("(null)"),
                    M::INFO.guid
                ),
            );
            return std::ptr::null_mut();
        }
        // SAFETY: as above.
        let res = match unsafe { c_str(resource_path) } {
            None | Some("") => None,
            Some(p) => Some(PathBuf::from(p)),
        };
        let sink: LogSink = Box::new(move |s, cat, msg| logger.log(s, cat, msg));
        match Instance::<M>::new(name, res.as_deref(), logging_on, sink) {
            Ok(mut inst) => {
                inst.expose_time(TIME_VR);
                let p = Box::into_raw(Box::new(Component3 {
                    inst,
                    states: StateRegistry::new(FMI3_CALLS),
                }));
                registry_insert::<Component3<M>>(p as usize);
                p as fmi3Instance
            }
            Err(_) => std::ptr::null_mut(),
        }
    }));
    r.unwrap_or(std::ptr::null_mut())
}

/// Model Exchange / Scheduled Execution: not provided.
pub fn instantiate_unsupported<M: CoSimModel>(
    kind: &str,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
) -> fmi3Instance {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        Logger3 { callback: log, env }.log(
            Status::Error,
            "logStatusError",
            &format!(
                "{} provides Co-Simulation only, not {kind}",
                M::INFO.model_identifier
            ),
        )
    }));
    std::ptr::null_mut()
}

/// # Safety
/// `c` is null or an instance of this library (stale ones are refused).
pub unsafe fn free_instance<M: CoSimModel>(c: fmi3Instance) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if c.is_null() || !registry_remove::<Component3<M>>(c as usize) {
            return;
        }
        // SAFETY: it was registered (a live box) and is now unregistered.
        // Dropping it drops the states still registered with it.
        drop(unsafe { Box::from_raw(c as *mut Component3<M>) });
    }));
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn set_debug_logging<M: CoSimModel>(
    c: fmi3Instance,
    on: fmi3Boolean,
    n: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi3SetDebugLogging", |comp| {
            // SAFETY: `n` strings by the FMI contract.
            let Some(cats) = slice(categories, n) else {
                return comp.inst.error("fmi3SetDebugLogging: categories is null");
            };
            for &cat in cats {
                // SAFETY: C string or null.
                match c_str(cat) {
                    Some(s) if LOG_CATEGORIES.iter().any(|(k, _)| *k == s) => {}
                    other => {
                        return comp
                            .inst
                            .error(&format!("fmi3SetDebugLogging: unknown category {other:?}"));
                    }
                }
            }
            comp.inst.set_debug_logging(on);
            Status::Ok
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn enter_initialization_mode<M: CoSimModel>(
    c: fmi3Instance,
    _tol_defined: fmi3Boolean,
    _tol: f64,
    start: f64,
    stop_defined: fmi3Boolean,
    stop: f64,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi3EnterInitializationMode", |comp| {
            let s = comp
                .inst
                .setup_experiment(start, stop_defined.then_some(stop));
            if s != Status::Ok {
                return s;
            }
            comp.inst.enter_initialization_mode()
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn simple<M: CoSimModel>(
    c: fmi3Instance,
    call: &'static str,
    f: fn(&mut Instance<M>) -> Status,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`.
    unsafe { with::<M>(c, call, |comp| f(&mut comp.inst)) }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn unsupported<M: CoSimModel>(c: fmi3Instance, call: &'static str) -> fmi3Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, call, |comp| {
            comp.inst.error(&format!(
                "{call} is not supported by {} (Co-Simulation only; see the capability flags)",
                M::INFO.model_identifier
            ))
        })
    }
}

/// Getters/setters of types the models do not have: refuse any value reference.
///
/// # Safety
/// FMI 3.0 arguments: `vr` points to `nvr` value references.
pub unsafe fn no_such_type<M: CoSimModel>(
    c: fmi3Instance,
    call: &'static str,
    vr: *const fmi3ValueReference,
    nvr: usize,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, call, |comp| match slice(vr, nvr) {
            Some(vrs) => comp.inst.get_or_set_string(call, vrs),
            None => comp.inst.error(&format!("{call}: null array with nvr > 0")),
        })
    }
}

fn check_counts<M: CoSimModel>(
    inst: &mut Instance<M>,
    call: &str,
    nvr: usize,
    nv: usize,
) -> Option<Status> {
    (nvr != nv).then(|| {
        inst.error(&format!(
            "{call}: nValues = {nv} but nValueReferences = {nvr} (all variables are scalars)"
        ))
    })
}

macro_rules! getter3 {
    ($fn:ident, $t:ty, $inst:ident, $rt:ty, $init:expr, $call:literal) => {
        /// # Safety
        /// FMI 3.0 arguments.
        pub unsafe fn $fn<M: CoSimModel>(
            c: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            values: *mut $t,
            nv: usize,
        ) -> fmi3Status {
            // SAFETY: FMI contract on `c`.
            unsafe {
                with::<M>(c, $call, |comp| {
                    if let Some(s) = check_counts(&mut comp.inst, $call, nvr, nv) {
                        return s;
                    }
                    // SAFETY: `nvr` elements each by the FMI contract.
                    let (Some(vrs), Some(out)) = (slice(vr, nvr), slice_mut(values, nv)) else {
                        return comp.inst.error(concat!($call, ": null array with nvr > 0"));
                    };
                    let mut tmp: Vec<$rt> = vec![$init; nvr];
                    let s = comp.inst.$inst(vrs, &mut tmp);
                    if s == Status::Ok {
                        for (o, x) in out.iter_mut().zip(tmp) {
                            *o = x;
                        }
                    }
                    s
                })
            }
        }
    };
}

macro_rules! setter3 {
    ($fn:ident, $t:ty, $inst:ident, $call:literal) => {
        /// # Safety
        /// FMI 3.0 arguments.
        pub unsafe fn $fn<M: CoSimModel>(
            c: fmi3Instance,
            vr: *const fmi3ValueReference,
            nvr: usize,
            values: *const $t,
            nv: usize,
        ) -> fmi3Status {
            // SAFETY: FMI contract on `c`.
            unsafe {
                with::<M>(c, $call, |comp| {
                    if let Some(s) = check_counts(&mut comp.inst, $call, nvr, nv) {
                        return s;
                    }
                    // SAFETY: `nvr` elements each by the FMI contract.
                    let (Some(vrs), Some(vals)) = (slice(vr, nvr), slice(values, nv)) else {
                        return comp.inst.error(concat!($call, ": null array with nvr > 0"));
                    };
                    comp.inst.$inst(vrs, vals)
                })
            }
        }
    };
}

getter3!(
    get_float64,
    fmi3Float64,
    get_real,
    f64,
    0.0,
    "fmi3GetFloat64"
);
getter3!(get_int32, fmi3Int32, get_integer, i32, 0, "fmi3GetInt32");
setter3!(set_float64, fmi3Float64, set_real, "fmi3SetFloat64");
setter3!(set_int32, fmi3Int32, set_integer, "fmi3SetInt32");

/// # Safety
/// FMI 3.0 arguments. `fmi3Boolean` is a C `bool`: read as bytes so that a value other than
/// 0/1 from a foreign caller cannot be an invalid Rust `bool`.
pub unsafe fn get_boolean<M: CoSimModel>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *mut fmi3Boolean,
    nv: usize,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi3GetBoolean", |comp| {
            if let Some(s) = check_counts(&mut comp.inst, "fmi3GetBoolean", nvr, nv) {
                return s;
            }
            // SAFETY: `nv` writable one-byte elements by the FMI contract.
            let (Some(vrs), Some(out)) = (slice(vr, nvr), slice_mut(values as *mut u8, nv)) else {
                return comp.inst.error("fmi3GetBoolean: null array with nvr > 0");
            };
            let mut tmp = vec![false; nvr];
            let s = comp.inst.get_boolean(vrs, &mut tmp);
            if s == Status::Ok {
                for (o, x) in out.iter_mut().zip(tmp) {
                    *o = u8::from(x);
                }
            }
            s
        })
    }
}

/// # Safety
/// FMI 3.0 arguments (see [`get_boolean`] on `bool`).
pub unsafe fn set_boolean<M: CoSimModel>(
    c: fmi3Instance,
    vr: *const fmi3ValueReference,
    nvr: usize,
    values: *const fmi3Boolean,
    nv: usize,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi3SetBoolean", |comp| {
            if let Some(s) = check_counts(&mut comp.inst, "fmi3SetBoolean", nvr, nv) {
                return s;
            }
            // SAFETY: `nv` one-byte elements by the FMI contract.
            let (Some(vrs), Some(vals)) = (slice(vr, nvr), slice(values as *const u8, nv)) else {
                return comp.inst.error("fmi3SetBoolean: null array with nvr > 0");
            };
            let b: Vec<bool> = vals.iter().map(|&x| x != 0).collect();
            comp.inst.set_boolean(vrs, &b)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn get_fmu_state<M: CoSimModel>(
    c: fmi3Instance,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`; `state` is null or a writable slot (FMI contract).
    unsafe {
        with::<M>(c, "fmi3GetFMUState", |comp| {
            comp.states.save(&mut comp.inst, state)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn set_fmu_state<M: CoSimModel>(c: fmi3Instance, state: fmi3FMUState) -> fmi3Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi3SetFMUState", |comp| {
            comp.states.restore(&mut comp.inst, state)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn serialized_fmu_state_size<M: CoSimModel>(
    c: fmi3Instance,
    state: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`; `size` is null or writable (FMI contract).
    unsafe {
        with::<M>(c, "fmi3SerializedFMUStateSize", |comp| {
            comp.states
                .serialized_size(&mut comp.inst, FMI3_SERIALIZE_CALLS, state, size)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn serialize_fmu_state<M: CoSimModel>(
    c: fmi3Instance,
    state: fmi3FMUState,
    buf: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`; `buf` is null or `size` writable bytes (FMI contract).
    unsafe {
        with::<M>(c, "fmi3SerializeFMUState", |comp| {
            comp.states
                .serialize(&mut comp.inst, FMI3_SERIALIZE_CALLS, state, buf, size)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn deserialize_fmu_state<M: CoSimModel>(
    c: fmi3Instance,
    buf: *const fmi3Byte,
    size: usize,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`; `buf` is null or `size` readable bytes, `state` null or
    // a writable slot (FMI contract).
    unsafe {
        with::<M>(c, "fmi3DeserializeFMUState", |comp| {
            comp.states
                .deserialize(&mut comp.inst, FMI3_SERIALIZE_CALLS, buf, size, state)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments.
pub unsafe fn free_fmu_state<M: CoSimModel>(
    c: fmi3Instance,
    state: *mut fmi3FMUState,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`; `state` is null or a writable slot (FMI contract).
    unsafe {
        with::<M>(c, "fmi3FreeFMUState", |comp| {
            comp.states.free(&mut comp.inst, state)
        })
    }
}

/// # Safety
/// FMI 3.0 arguments; the four output pointers may be null (then not written).
#[allow(clippy::too_many_arguments)]
pub unsafe fn do_step<M: CoSimModel>(
    c: fmi3Instance,
    t: f64,
    h: f64,
    _no_set_prior: fmi3Boolean,
    event_handling_needed: *mut fmi3Boolean,
    terminate_simulation: *mut fmi3Boolean,
    early_return: *mut fmi3Boolean,
    last_successful_time: *mut f64,
) -> fmi3Status {
    // SAFETY: FMI contract on `c`.
    unsafe {
        with::<M>(c, "fmi3DoStep", |comp| {
            let s = comp.inst.do_step(t, h);
            // SAFETY: each pointer is null or points to a writable value (FMI contract);
            // booleans are written as bytes 0.
            for p in [event_handling_needed, terminate_simulation, early_return] {
                if !p.is_null() {
                    *(p as *mut u8) = 0;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = comp.inst.time_s();
            }
            s
        })
    }
}

/// Exports one FMI 3.0 function that the models do not provide (helper of `export_fmi3!`).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_refuse {
    ($m:ty, $name:ident ( $($a:ident : $t:ty),* )) => {
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(c: $crate::fmi3::fmi3Instance, $($a: $t),*) -> $crate::fmi3::fmi3Status {
            $(let _ = $a;)*
            // SAFETY: forwarded FMI contract.
            unsafe { $crate::fmi3::unsupported::<$m>(c, stringify!($name)) }
        }
    };
}

/// Exports one FMI 3.0 getter/setter of a type the models have no variable of (helper of
/// `export_fmi3!`).
#[doc(hidden)]
#[macro_export]
macro_rules! __fmi3_no_type {
    ($m:ty, $name:ident ( $($a:ident : $t:ty),* )) => {
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $name(
            c: $crate::fmi3::fmi3Instance,
            vr: *const $crate::fmi3::fmi3ValueReference,
            nvr: usize,
            $($a: $t),*
        ) -> $crate::fmi3::fmi3Status {
            $(let _ = $a;)*
            // SAFETY: forwarded FMI contract.
            unsafe { $crate::fmi3::no_such_type::<$m>(c, stringify!($name), vr, nvr) }
        }
    };
}

/// Exports the FMI 3.0 functions (Co-Simulation; the others refuse) for `$m`.
#[macro_export]
macro_rules! export_fmi3 {
    ($m:ty) => {
        mod __fmi3_exports {
            #![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]
            use super::*;
            use std::ffi::{c_char, c_void};
            use $crate::fmi3 as f;
            use $crate::fmi3::{
                fmi3Binary, fmi3Boolean, fmi3Byte, fmi3Clock, fmi3DependencyKind, fmi3FMUState,
                fmi3Float32, fmi3Float64, fmi3Instance, fmi3InstanceEnvironment, fmi3Int32,
                fmi3IntervalQualifier, fmi3LogMessageCallback, fmi3Status, fmi3String,
                fmi3ValueReference,
            };
            type M = $m;

            #[unsafe(no_mangle)]
            pub extern "C" fn fmi3GetVersion() -> *const c_char {
                f::get_version()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetDebugLogging(
                c: fmi3Instance,
                on: fmi3Boolean,
                n: usize,
                cats: *const fmi3String,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::set_debug_logging::<M>(c, on, n, cats) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
                name: fmi3String,
                token: fmi3String,
                res: fmi3String,
                visible: fmi3Boolean,
                logging: fmi3Boolean,
                _event_mode_used: fmi3Boolean,
                _early_return_allowed: fmi3Boolean,
                _required: *const fmi3ValueReference,
                _n_required: usize,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                _intermediate: *mut c_void,
            ) -> fmi3Instance {
                // SAFETY: forwarded FMI contract.
                unsafe { f::instantiate_cs::<M>(name, token, res, visible, logging, env, log) }
            }
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi3InstantiateModelExchange(
                _name: fmi3String,
                _token: fmi3String,
                _res: fmi3String,
                _visible: fmi3Boolean,
                _logging: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
            ) -> fmi3Instance {
                f::instantiate_unsupported::<M>("Model Exchange", env, log)
            }
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi3InstantiateScheduledExecution(
                _name: fmi3String,
                _token: fmi3String,
                _res: fmi3String,
                _visible: fmi3Boolean,
                _logging: fmi3Boolean,
                env: fmi3InstanceEnvironment,
                log: fmi3LogMessageCallback,
                _clock_update: *mut c_void,
                _lock: *mut c_void,
                _unlock: *mut c_void,
            ) -> fmi3Instance {
                f::instantiate_unsupported::<M>("Scheduled Execution", env, log)
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3FreeInstance(c: fmi3Instance) {
                // SAFETY: forwarded FMI contract.
                unsafe { f::free_instance::<M>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3EnterInitializationMode(
                c: fmi3Instance,
                tol_def: fmi3Boolean,
                tol: fmi3Float64,
                start: fmi3Float64,
                stop_def: fmi3Boolean,
                stop: fmi3Float64,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::enter_initialization_mode::<M>(c, tol_def, tol, start, stop_def, stop) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3ExitInitializationMode(c: fmi3Instance) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe {
                    f::simple::<M>(c, "fmi3ExitInitializationMode", |i| i.exit_initialization_mode())
                }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3Terminate(c: fmi3Instance) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::simple::<M>(c, "fmi3Terminate", |i| i.terminate()) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3Reset(c: fmi3Instance) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::simple::<M>(c, "fmi3Reset", |i| i.reset()) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *mut fmi3Float64,
                nv: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::get_float64::<M>(c, vr, nvr, v, nv) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetFloat64(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *const fmi3Float64,
                nv: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::set_float64::<M>(c, vr, nvr, v, nv) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *mut fmi3Int32,
                nv: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::get_int32::<M>(c, vr, nvr, v, nv) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetInt32(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *const fmi3Int32,
                nv: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::set_int32::<M>(c, vr, nvr, v, nv) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetBoolean(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *mut fmi3Boolean,
                nv: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::get_boolean::<M>(c, vr, nvr, v, nv) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetBoolean(
                c: fmi3Instance,
                vr: *const fmi3ValueReference,
                nvr: usize,
                v: *const fmi3Boolean,
                nv: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::set_boolean::<M>(c, vr, nvr, v, nv) }
            }
            $crate::__fmi3_no_type!(M, fmi3GetFloat32(v: *mut fmi3Float32, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3SetFloat32(v: *const fmi3Float32, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3GetInt8(v: *mut i8, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3SetInt8(v: *const i8, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3GetUInt8(v: *mut u8, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3SetUInt8(v: *const u8, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3GetInt16(v: *mut i16, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3SetInt16(v: *const i16, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3GetUInt16(v: *mut u16, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3SetUInt16(v: *const u16, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3GetUInt32(v: *mut u32, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3SetUInt32(v: *const u32, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3GetInt64(v: *mut i64, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3SetInt64(v: *const i64, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3GetUInt64(v: *mut u64, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3SetUInt64(v: *const u64, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3GetString(v: *mut fmi3String, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3SetString(v: *const fmi3String, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3GetBinary(sizes: *mut usize, v: *mut fmi3Binary, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3SetBinary(sizes: *const usize, v: *const fmi3Binary, nv: usize));
            $crate::__fmi3_no_type!(M, fmi3GetClock(v: *mut fmi3Clock));
            $crate::__fmi3_no_type!(M, fmi3SetClock(v: *const fmi3Clock));
            $crate::__fmi3_no_type!(M, fmi3GetIntervalDecimal(v: *mut fmi3Float64, q: *mut fmi3IntervalQualifier));
            $crate::__fmi3_no_type!(M, fmi3GetIntervalFraction(
                counters: *mut u64,
                res: *mut u64,
                q: *mut fmi3IntervalQualifier
            ));
            $crate::__fmi3_no_type!(M, fmi3GetShiftDecimal(v: *mut fmi3Float64));
            $crate::__fmi3_no_type!(M, fmi3GetShiftFraction(counters: *mut u64, res: *mut u64));
            $crate::__fmi3_no_type!(M, fmi3SetIntervalDecimal(v: *const fmi3Float64));
            $crate::__fmi3_no_type!(M, fmi3SetIntervalFraction(counters: *const u64, res: *const u64));
            $crate::__fmi3_no_type!(M, fmi3SetShiftDecimal(v: *const fmi3Float64));
            $crate::__fmi3_no_type!(M, fmi3SetShiftFraction(counters: *const u64, res: *const u64));
            $crate::__fmi3_no_type!(M, fmi3GetOutputDerivatives(
                orders: *const fmi3Int32,
                v: *mut fmi3Float64,
                nv: usize
            ));
            $crate::__fmi3_refuse!(M, fmi3GetNumberOfVariableDependencies(vr: fmi3ValueReference, n: *mut usize));
            $crate::__fmi3_refuse!(M, fmi3GetVariableDependencies(
                dependent: fmi3ValueReference,
                ei: *mut usize,
                ind: *mut fmi3ValueReference,
                eii: *mut usize,
                kinds: *mut fmi3DependencyKind,
                n: usize
            ));
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3GetFMUState(
                c: fmi3Instance,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::get_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SetFMUState(
                c: fmi3Instance,
                s: fmi3FMUState,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::set_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3FreeFMUState(
                c: fmi3Instance,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::free_fmu_state::<M>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
                c: fmi3Instance,
                s: fmi3FMUState,
                size: *mut usize,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::serialized_fmu_state_size::<M>(c, s, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3SerializeFMUState(
                c: fmi3Instance,
                s: fmi3FMUState,
                b: *mut fmi3Byte,
                size: usize,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::serialize_fmu_state::<M>(c, s, b, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3DeserializeFMUState(
                c: fmi3Instance,
                b: *const fmi3Byte,
                size: usize,
                s: *mut fmi3FMUState,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::deserialize_fmu_state::<M>(c, b, size, s) }
            }
            $crate::__fmi3_refuse!(M, fmi3GetDirectionalDerivative(
                u: *const fmi3ValueReference,
                nu: usize,
                k: *const fmi3ValueReference,
                nk: usize,
                seed: *const fmi3Float64,
                ns: usize,
                sens: *mut fmi3Float64,
                nsens: usize
            ));
            $crate::__fmi3_refuse!(M, fmi3GetAdjointDerivative(
                u: *const fmi3ValueReference,
                nu: usize,
                k: *const fmi3ValueReference,
                nk: usize,
                seed: *const fmi3Float64,
                ns: usize,
                sens: *mut fmi3Float64,
                nsens: usize
            ));
            $crate::__fmi3_refuse!(M, fmi3EnterConfigurationMode());
            $crate::__fmi3_refuse!(M, fmi3ExitConfigurationMode());
            $crate::__fmi3_refuse!(M, fmi3EnterEventMode());
            $crate::__fmi3_refuse!(M, fmi3EvaluateDiscreteStates());
            $crate::__fmi3_refuse!(M, fmi3UpdateDiscreteStates(
                a: *mut fmi3Boolean,
                b: *mut fmi3Boolean,
                c2: *mut fmi3Boolean,
                d: *mut fmi3Boolean,
                e: *mut fmi3Boolean,
                t: *mut fmi3Float64
            ));
            $crate::__fmi3_refuse!(M, fmi3EnterContinuousTimeMode());
            $crate::__fmi3_refuse!(M, fmi3CompletedIntegratorStep(
                no_prior: fmi3Boolean,
                enter_event: *mut fmi3Boolean,
                term: *mut fmi3Boolean
            ));
            $crate::__fmi3_refuse!(M, fmi3SetTime(t: fmi3Float64));
            $crate::__fmi3_refuse!(M, fmi3SetContinuousStates(x: *const fmi3Float64, n: usize));
            $crate::__fmi3_refuse!(M, fmi3GetContinuousStateDerivatives(x: *mut fmi3Float64, n: usize));
            $crate::__fmi3_refuse!(M, fmi3GetEventIndicators(x: *mut fmi3Float64, n: usize));
            $crate::__fmi3_refuse!(M, fmi3GetContinuousStates(x: *mut fmi3Float64, n: usize));
            $crate::__fmi3_refuse!(M, fmi3GetNominalsOfContinuousStates(x: *mut fmi3Float64, n: usize));
            $crate::__fmi3_refuse!(M, fmi3GetNumberOfEventIndicators(n: *mut usize));
            $crate::__fmi3_refuse!(M, fmi3GetNumberOfContinuousStates(n: *mut usize));
            $crate::__fmi3_refuse!(M, fmi3EnterStepMode());
            $crate::__fmi3_refuse!(M, fmi3ActivateModelPartition(clock: fmi3ValueReference, t: fmi3Float64));
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi3DoStep(
                c: fmi3Instance,
                t: fmi3Float64,
                h: fmi3Float64,
                no_prior: fmi3Boolean,
                event: *mut fmi3Boolean,
                term: *mut fmi3Boolean,
                early: *mut fmi3Boolean,
                last: *mut fmi3Float64,
            ) -> fmi3Status {
                // SAFETY: forwarded FMI contract.
                unsafe { f::do_step::<M>(c, t, h, no_prior, event, term, early, last) }
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::DriveModel;
    use crate::models::drive::vr;

    /// The logger's environment: the messages received.
    type Log = std::cell::RefCell<Vec<String>>;

    unsafe extern "C" fn log_to_vec(
        env: fmi3InstanceEnvironment,
        _status: fmi3Status,
        _category: fmi3String,
        msg: fmi3String,
    ) {
        // SAFETY: `env` is the `Log` the test passed at instantiation (alive for the test);
        // `msg` is a NUL-terminated string from `Logger3::log`.
        unsafe {
            let log = &*(env as *const Log);
            log.borrow_mut().push(c_str(msg).unwrap_or("").to_owned());
        }
    }

    // SAFETY (whole test module): every pointer passed is null (which the layer must refuse),
    // a deliberately foreign value that must not be dereferenced, or points to live local
    // data for the duration of the call.

    unsafe fn running_drive(log: &Log) -> fmi3Instance {
        let token = CString::new(DriveModel::INFO.guid).unwrap();
        unsafe {
            let c = instantiate_cs::<DriveModel>(
                c"d".as_ptr(),
                token.as_ptr(),
                std::ptr::null(),
                false,
                false,
                log as *const Log as fmi3InstanceEnvironment,
                Some(log_to_vec),
            );
            assert!(!c.is_null());
            assert_eq!(
                enter_initialization_mode::<DriveModel>(c, false, 0.0, 0.0, false, 0.0),
                fmi3OK
            );
            assert_eq!(
                simple::<DriveModel>(c, "exit", |i| i.exit_initialization_mode()),
                fmi3OK
            );
            c
        }
    }

    /// Steps `n` × 1 ms from `t` with a 30 kN shear; returns the current and motor speed
    /// after each step.
    unsafe fn run(c: fmi3Instance, t: &mut f64, n: usize) -> Vec<[f64; 2]> {
        let (vin, vout) = ([vr::SHEAR_FORCE], [vr::CURRENT_RMS, vr::MOTOR_SPEED]);
        (0..n)
            .map(|_| unsafe {
                assert_eq!(
                    set_float64::<DriveModel>(c, vin.as_ptr(), 1, &30e3, 1),
                    fmi3OK
                );
                let (n, nt) = (std::ptr::null_mut(), std::ptr::null_mut());
                assert_eq!(
                    do_step::<DriveModel>(c, *t, 1e-3, true, n, n, n, nt),
                    fmi3OK
                );
                *t += 1e-3;
                let mut y = [0.0; 2];
                assert_eq!(
                    get_float64::<DriveModel>(c, vout.as_ptr(), 2, y.as_mut_ptr(), 2),
                    fmi3OK
                );
                y
            })
            .collect()
    }

    #[test]
    fn serialized_state_round_trip_and_bad_input() {
        let log = Log::default();
        unsafe {
            let c = running_drive(&log);
            let mut t = 0.0;
            run(c, &mut t, 50);
            let t_saved = t;
            let mut s: fmi3FMUState = std::ptr::null_mut();
            assert_eq!(get_fmu_state::<DriveModel>(c, &mut s), fmi3OK);
            let mut n = 0usize;
            assert_eq!(
                serialized_fmu_state_size::<DriveModel>(c, s, &mut n),
                fmi3OK
            );
            let mut blob = vec![0u8; n];
            assert_eq!(
                serialize_fmu_state::<DriveModel>(c, s, blob.as_mut_ptr(), n),
                fmi3OK
            );
            assert_eq!(free_fmu_state::<DriveModel>(c, &mut s), fmi3OK);
            let reference = run(c, &mut t, 100);
            assert!(log.borrow().is_empty(), "{:?}", log.borrow());

            // bad arguments: fmi3Error, a message naming the call, nothing written
            let bad = |st: fmi3Status, call: &str| {
                assert_eq!(st, fmi3Error, "{call}");
                let last = log.borrow_mut().pop().unwrap_or_default();
                assert!(last.contains(call), "{call}: {last:?}");
            };
            let foreign = 0x10 as fmi3FMUState;
            let size_call = "fmi3SerializedFMUStateSize";
            bad(
                serialized_fmu_state_size::<DriveModel>(c, foreign, &mut n),
                size_call,
            );
            let mut s2: fmi3FMUState = std::ptr::null_mut();
            assert_eq!(get_fmu_state::<DriveModel>(c, &mut s2), fmi3OK);
            bad(
                serialized_fmu_state_size::<DriveModel>(c, s2, std::ptr::null_mut()),
                size_call,
            );
            let mut n2 = 0usize;
            assert_eq!(
                serialized_fmu_state_size::<DriveModel>(c, s2, &mut n2),
                fmi3OK
            );
            let mut small = vec![0u8; n2 - 1];
            let ser = "fmi3SerializeFMUState";
            bad(
                serialize_fmu_state::<DriveModel>(c, s2, small.as_mut_ptr(), n2 - 1),
                ser,
            );
            assert!(
                small.iter().all(|&b| b == 0),
                "a too small buffer stays untouched"
            );
            bad(
                serialize_fmu_state::<DriveModel>(c, s2, std::ptr::null_mut(), n),
                ser,
            );
            bad(
                serialize_fmu_state::<DriveModel>(c, foreign, blob.as_mut_ptr(), n),
                ser,
            );
            assert_eq!(free_fmu_state::<DriveModel>(c, &mut s2), fmi3OK);
            let de = "fmi3DeserializeFMUState";
            let mut junk: Vec<Vec<u8>> = vec![
                vec![],
                b"garbage".to_vec(),
                blob[..n / 2].to_vec(),
                blob[..n - 3].to_vec(),
            ];
            let mut magic = blob.clone();
            magic[0] ^= 0xff;
            junk.push(magic);
            for junk in &junk {
                let mut out: fmi3FMUState = std::ptr::null_mut();
                bad(
                    deserialize_fmu_state::<DriveModel>(c, junk.as_ptr(), junk.len(), &mut out),
                    de,
                );
                assert!(out.is_null(), "no state made from bad bytes");
            }
            let mut out: fmi3FMUState = std::ptr::null_mut();
            bad(
                deserialize_fmu_state::<DriveModel>(c, std::ptr::null(), n, &mut out),
                de,
            );
            bad(
                deserialize_fmu_state::<DriveModel>(c, blob.as_ptr(), n, std::ptr::null_mut()),
                de,
            );
            assert!(log.borrow().is_empty(), "one message per bad call");

            // the good bytes restore the instance: the same trajectory, bit for bit
            let mut s3: fmi3FMUState = std::ptr::null_mut();
            assert_eq!(
                deserialize_fmu_state::<DriveModel>(c, blob.as_ptr(), n, &mut s3),
                fmi3OK
            );
            assert_eq!(set_fmu_state::<DriveModel>(c, s3), fmi3OK);
            let mut t = t_saved;
            assert_eq!(run(c, &mut t, 100), reference);
            assert_eq!(free_fmu_state::<DriveModel>(c, &mut s3), fmi3OK);
            free_instance::<DriveModel>(c);
        }
    }

    #[test]
    fn a_state_with_an_input_out_of_range_is_refused() {
        let log = Log::default();
        unsafe {
            let c = running_drive(&log);
            let mut s: fmi3FMUState = std::ptr::null_mut();
            assert_eq!(get_fmu_state::<DriveModel>(c, &mut s), fmi3OK);
            let mut n = 0usize;
            assert_eq!(
                serialized_fmu_state_size::<DriveModel>(c, s, &mut n),
                fmi3OK
            );
            let mut blob = vec![0u8; n];
            assert_eq!(
                serialize_fmu_state::<DriveModel>(c, s, blob.as_mut_ptr(), n),
                fmi3OK
            );
            // well-formed bytes whose shear force input is negative (min 0)
            let text = String::from_utf8_lossy(&blob).into_owned();
            let key = "\"shear_force_n\":";
            let i = text.find(key).expect("the state names the shear force") + key.len();
            let j = i + text[i..].find(',').unwrap();
            let tampered = format!("{}-5.0{}", &text[..i], &text[j..]).into_bytes();
            let mut out: fmi3FMUState = std::ptr::null_mut();
            assert_eq!(
                deserialize_fmu_state::<DriveModel>(c, tampered.as_ptr(), tampered.len(), &mut out),
                fmi3Error
            );
            assert!(out.is_null());
            let last = log.borrow().last().cloned().unwrap_or_default();
            assert!(last.contains("belt_shear_force_n"), "{last:?}");
            assert_eq!(free_fmu_state::<DriveModel>(c, &mut s), fmi3OK);
            free_instance::<DriveModel>(c);
        }
    }
}
