//! The FMU-state registry of one instance, shared by the FMI 2.0 and FMI 3.0 layers
//! (`fmi2GetFMUstate` / `fmi3GetFMUState` and their set / free): each saved state is a
//! `Box<SavedState<M>>` handed to the importer as an opaque pointer and remembered here, so a
//! pointer that was never handed out, was freed already or belongs to another instance is
//! refused with an error instead of being dereferenced. States still allocated when the
//! instance is freed are dropped with the registry.

use std::collections::HashSet;
use std::ffi::c_void;
use std::marker::PhantomData;

use crate::instance::{Instance, SavedState, Status};
use crate::model::CoSimModel;

/// The exported function names used in error messages (FMI 2 and FMI 3 spell them
/// differently).
#[derive(Debug, Clone, Copy)]
pub struct StateCalls {
    /// `fmi2GetFMUstate` / `fmi3GetFMUState`.
    pub get: &'static str,
    /// `fmi2SetFMUstate` / `fmi3SetFMUState`.
    pub set: &'static str,
    /// `fmi2FreeFMUstate` / `fmi3FreeFMUState`.
    pub free: &'static str,
    /// The type name in messages (`FMUstate` / `FMUState`).
    pub noun: &'static str,
}

/// FMI 2.0 names.
pub const FMI2_CALLS: StateCalls = StateCalls {
    get: "fmi2GetFMUstate",
    set: "fmi2SetFMUstate",
    free: "fmi2FreeFMUstate",
    noun: "FMUstate",
};

/// FMI 3.0 names.
pub const FMI3_CALLS: StateCalls = StateCalls {
    get: "fmi3GetFMUState",
    set: "fmi3SetFMUState",
    free: "fmi3FreeFMUState",
    noun: "FMUState",
};

/// The live FMU states of one instance of model `M`.
pub struct StateRegistry<M: CoSimModel> {
    live: HashSet<usize>,
    calls: StateCalls,
    _model: PhantomData<fn() -> M>,
}

impl<M: CoSimModel> StateRegistry<M> {
    /// An empty registry whose messages name the functions of `calls`.
    pub fn new(calls: StateCalls) -> Self {
        StateRegistry {
            live: HashSet::new(),
            calls,
            _model: PhantomData,
        }
    }

    /// Number of states handed out and not freed.
    pub fn len(&self) -> usize {
        self.live.len()
    }

    /// True when no state is allocated.
    pub fn is_empty(&self) -> bool {
        self.live.is_empty()
    }

    /// The saved state behind `p` if it is one of ours.
    pub fn get(&self, p: *const c_void) -> Option<&SavedState<M>> {
        if p.is_null() || !self.live.contains(&(p as usize)) {
            return None;
        }
        // SAFETY: `p` is registered, so it came from `Box::into_raw` of a `SavedState<M>` in
        // `insert` and has not been freed (free unregisters first); the shared borrow of
        // `self` keeps it alive for the returned lifetime.
        Some(unsafe { &*(p as *const SavedState<M>) })
    }

    /// Registers a new state and returns its opaque pointer.
    pub fn insert(&mut self, s: SavedState<M>) -> *mut c_void {
        let p = Box::into_raw(Box::new(s));
        self.live.insert(p as usize);
        p as *mut c_void
    }

    /// Writes `saved` into `*slot`: a state of ours there is overwritten in place, anything
    /// else (null, foreign) gets a newly registered state.
    ///
    /// # Safety
    /// `slot` is non-null and valid for reads and writes.
    unsafe fn put(&mut self, slot: *mut *mut c_void, saved: SavedState<M>) {
        // SAFETY: valid for reads (function contract).
        let old = unsafe { *slot };
        if !old.is_null() && self.live.contains(&(old as usize)) {
            // SAFETY: registered, so a live `Box<SavedState<M>>` owned by this registry, and
            // `&mut self` excludes any other borrow of it.
            unsafe { *(old as *mut SavedState<M>) = saved };
        } else {
            let p = self.insert(saved);
            // SAFETY: valid for writes (function contract).
            unsafe { *slot = p };
        }
    }

    fn not_ours(&self, inst: &mut Instance<M>, call: &str) -> Status {
        let msg = format!(
            "{call}: not a state returned by {} for this instance",
            self.calls.get
        );
        inst.error(&msg)
    }

    /// `GetFMUstate`: saves the instance into the state `*slot` if it holds one of ours,
    /// else into a new state written to `*slot` (a null or unknown value is never
    /// dereferenced).
    ///
    /// # Safety
    /// `slot` is null or points to a writable state pointer (FMI contract).
    pub unsafe fn save(&mut self, inst: &mut Instance<M>, slot: *mut *mut c_void) -> Status {
        if slot.is_null() {
            let msg = format!("{}: {} pointer is null", self.calls.get, self.calls.noun);
            return inst.error(&msg);
        }
        let saved = match inst.save_state() {
            Ok(s) => s,
            Err(s) => return s,
        };
        // SAFETY: `slot` is non-null and valid for reads and writes (function contract).
        unsafe { self.put(slot, saved) };
        Status::Ok
    }

    /// `SetFMUstate`: restores the instance from one of our states.
    pub fn restore(&self, inst: &mut Instance<M>, p: *mut c_void) -> Status {
        match self.get(p) {
            Some(s) => inst.restore_state(s),
            None => self.not_ours(inst, self.calls.set),
        }
    }

    /// `FreeFMUstate`: frees the state `*slot` and nulls the slot (a null state is a no-op).
    ///
    /// # Safety
    /// `slot` is null or points to a writable state pointer (FMI contract).
    pub unsafe fn free(&mut self, inst: &mut Instance<M>, slot: *mut *mut c_void) -> Status {
        if slot.is_null() {
            let msg = format!("{}: {} pointer is null", self.calls.free, self.calls.noun);
            return inst.error(&msg);
        }
        // SAFETY: non-null and valid (function contract).
        let p = unsafe { *slot };
        if p.is_null() {
            return Status::Ok;
        }
        if !self.live.remove(&(p as usize)) {
            return self.not_ours(inst, self.calls.free);
        }
        // SAFETY: it was registered (a live box from `insert`) and is now unregistered, so
        // nothing can reach it again.
        drop(unsafe { Box::from_raw(p as *mut SavedState<M>) });
        // SAFETY: as above.
        unsafe { *slot = std::ptr::null_mut() };
        Status::Ok
    }
}

/// Names of the serialization functions in messages.
#[derive(Debug, Clone, Copy)]
pub struct SerializeCalls {
    /// `fmi2SerializedFMUstateSize`.
    pub size: &'static str,
    /// `fmi2SerializeFMUstate`.
    pub serialize: &'static str,
    /// `fmi2DeSerializeFMUstate`.
    pub deserialize: &'static str,
}

/// FMI 2.0 names.
pub const FMI2_SERIALIZE_CALLS: SerializeCalls = SerializeCalls {
    size: "fmi2SerializedFMUstateSize",
    serialize: "fmi2SerializeFMUstate",
    deserialize: "fmi2DeSerializeFMUstate",
};

/// FMI 3.0 names.
pub const FMI3_SERIALIZE_CALLS: SerializeCalls = SerializeCalls {
    size: "fmi3SerializedFMUStateSize",
    serialize: "fmi3SerializeFMUState",
    deserialize: "fmi3DeserializeFMUState",
};

impl<M: CoSimModel> StateRegistry<M> {
    fn bytes_of(
        &self,
        inst: &mut Instance<M>,
        call: &str,
        p: *mut c_void,
    ) -> Result<Vec<u8>, Status> {
        match self.get(p) {
            Some(s) => inst.serialize_state(call, s),
            None => Err(self.not_ours(inst, call)),
        }
    }

    /// `SerializedFMUstateSize` (FMI 2) / `SerializedFMUStateSize` (FMI 3): writes the byte count of the serialized state `p`.
    ///
    /// # Safety
    /// `size` is null or points to a writable `usize` (FMI contract).
    pub unsafe fn serialized_size(
        &self,
        inst: &mut Instance<M>,
        calls: SerializeCalls,
        p: *mut c_void,
        size: *mut usize,
    ) -> Status {
        if size.is_null() {
            return inst.error(&format!("{}: size pointer is null", calls.size));
        }
        match self.bytes_of(inst, calls.size, p) {
            Ok(b) => {
                // SAFETY: non-null and writable (function contract).
                unsafe { *size = b.len() };
                Status::Ok
            }
            Err(s) => s,
        }
    }

    /// `SerializeFMUstate`: writes the serialized state `p` into `buf` of `size` bytes (an
    /// error if it is too small).
    ///
    /// # Safety
    /// `buf` is null or points to `size` writable bytes (FMI contract).
    pub unsafe fn serialize(
        &self,
        inst: &mut Instance<M>,
        calls: SerializeCalls,
        p: *mut c_void,
        buf: *mut u8,
        size: usize,
    ) -> Status {
        if buf.is_null() {
            return inst.error(&format!("{}: buffer is null", calls.serialize));
        }
        match self.bytes_of(inst, calls.serialize, p) {
            Ok(b) if b.len() > size => inst.error(&format!(
                "{}: buffer of {size} bytes is too small for {} bytes (ask {} first)",
                calls.serialize,
                b.len(),
                calls.size
            )),
            Ok(b) => {
                // SAFETY: `buf` has `size` >= b.len() writable bytes (function contract) and
                // does not overlap the fresh vector `b`.
                unsafe { std::ptr::copy_nonoverlapping(b.as_ptr(), buf, b.len()) };
                Status::Ok
            }
            Err(s) => s,
        }
    }

    /// `DeSerializeFMUstate`: a state from `size` bytes at `buf`, written into `*slot` (one of
    /// ours is overwritten, anything else gets a new state).
    ///
    /// # Safety
    /// `buf` is null or points to `size` readable bytes; `slot` is null or a writable state
    /// pointer (FMI contract).
    pub unsafe fn deserialize(
        &mut self,
        inst: &mut Instance<M>,
        calls: SerializeCalls,
        buf: *const u8,
        size: usize,
        slot: *mut *mut c_void,
    ) -> Status {
        if slot.is_null() {
            let msg = format!("{}: {} pointer is null", calls.deserialize, self.calls.noun);
            return inst.error(&msg);
        }
        if buf.is_null() && size > 0 {
            return inst.error(&format!("{}: buffer is null", calls.deserialize));
        }
        let bytes: &[u8] = if size == 0 {
            &[]
        } else {
            // SAFETY: non-null with `size` readable bytes (function contract).
            unsafe { std::slice::from_raw_parts(buf, size) }
        };
        let saved = match inst.deserialize_state(calls.deserialize, bytes) {
            Ok(s) => s,
            Err(s) => return s,
        };
        // SAFETY: `slot` is non-null and valid for reads and writes (function contract).
        unsafe { self.put(slot, saved) };
        Status::Ok
    }
}

impl<M: CoSimModel> Drop for StateRegistry<M> {
    fn drop(&mut self) {
        for p in self.live.drain() {
            // SAFETY: every registered address is a live `Box<SavedState<M>>` from `insert`,
            // dropped exactly once here (drained from the set).
            drop(unsafe { Box::from_raw(p as *mut SavedState<M>) });
        }
    }
}
