//! The belt-load side: anything that turns the belt speed into the hopper's horizontal shear
//! force on the belt. Implementations: [`ConstantLoad`], [`SurrogateLoad`] (the
//! DEM-calibrated table `models/load_surrogate.toml`, in process), [`FmuSurrogateLoad`]
//! (the same table through `FeederLoadSurrogate.fmu`). The feeder DEM plugs in
//! here by implementing [`BeltLoad`].

use std::path::{Path, PathBuf};

use fmu::models::belt_load;
use fmu::models::load_surrogate::ShearTable;

use super::CoSimError;
use super::fmu_slave::FmuSlave;

/// A belt load stepped by the co-simulation master.
///
/// Contract (the same for an algebraic table and a DEM):
/// - [`BeltLoad::initialize`] is called once at `t0` with the belt speed there (0 at
///   switch-on; a DEM has filled and settled its hopper before, or restored a checkpoint)
///   and returns the shear force at `t0`;
/// - [`BeltLoad::step`] advances the load from `t_s` to `t_s + h_s` with the belt speed
///   `v_belt_mps` held over the step (Gauss–Seidel: the drive's speed at the end of the
///   step; Jacobi: at its start) and returns the shear force at `t_s + h_s` [N];
/// - the force is a magnitude ≥ 0 resisting the belt motion (the drive applies its
///   direction, and holds the belt by static friction while the force exceeds the drive
///   force: breakaway is the load's force at standstill).
pub trait BeltLoad {
    /// What this is (printed in the report).
    fn describe(&self) -> String;
    /// Start at `t0_s` with belt speed `v_belt_mps`; returns the shear force [N].
    fn initialize(&mut self, t0_s: f64, v_belt_mps: f64) -> Result<f64, CoSimError>;
    /// Advance by `h_s` with the belt speed held at `v_belt_mps`; returns the shear force at
    /// the end of the step [N].
    fn step(&mut self, t_s: f64, h_s: f64, v_belt_mps: f64) -> Result<f64, CoSimError>;
    /// Saves the whole state in one slot (a later save overwrites it), for a master that
    /// rejects and repeats a step. Default: not supported.
    fn save_state(&mut self) -> Result<(), CoSimError> {
        Err(CoSimError::no_state(&self.describe(), "save"))
    }
    /// Restores the state of the last [`BeltLoad::save_state`].
    fn restore_state(&mut self) -> Result<(), CoSimError> {
        Err(CoSimError::no_state(&self.describe(), "restore"))
    }
}

/// A constant shear force (the empty belt: 0 N; or a prescribed figure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantLoad {
    /// Shear force [N].
    pub force_n: f64,
}

impl BeltLoad for ConstantLoad {
    fn describe(&self) -> String {
        format!("constant shear {:.2} kN", self.force_n / 1e3)
    }
    fn initialize(&mut self, _t0_s: f64, _v: f64) -> Result<f64, CoSimError> {
        if !(self.force_n.is_finite() && self.force_n >= 0.0) {
            return Err(CoSimError::Option(format!(
                "constant shear force must be finite and >= 0, got {} N",
                self.force_n
            )));
        }
        Ok(self.force_n)
    }
    fn step(&mut self, _t_s: f64, _h_s: f64, _v: f64) -> Result<f64, CoSimError> {
        Ok(self.force_n)
    }
    fn save_state(&mut self) -> Result<(), CoSimError> {
        Ok(())
    }
    fn restore_state(&mut self) -> Result<(), CoSimError> {
        Ok(())
    }
}

/// The surrogate table in process: `F = scale · table(|v|, a)`, with the belt acceleration
/// `a` estimated exactly as `FeederLoadSurrogate.fmu` does (backward difference of the speed
/// inputs of successive steps, first-order lag `a += (a_raw − a)·Δt/(τ + Δt)`, τ = 0.02 s),
/// so the in-process and FMU paths agree to rounding.
#[derive(Debug, Clone)]
pub struct SurrogateLoad {
    table: ShearTable,
    /// Where the table came from.
    pub source: String,
    /// Acceleration filter time constant [s] (FMU default 0.02 s).
    pub accel_filter_time_s: f64,
    accel_mps2: f64,
    prev: Option<(f64, f64)>,
    saved: Option<(f64, Option<(f64, f64)>)>,
}

impl SurrogateLoad {
    /// On a parsed table.
    pub fn new(table: ShearTable, source: impl Into<String>) -> Self {
        SurrogateLoad {
            table,
            source: source.into(),
            accel_filter_time_s: 0.02,
            accel_mps2: 0.0,
            prev: None,
            saved: None,
        }
    }

    /// Reads the table from `path`, or the copy compiled into the binary when `path` is
    /// `None` or does not exist and `builtin_fallback` is set.
    pub fn load(path: Option<&Path>, builtin_fallback: bool) -> Result<Self, CoSimError> {
        match path {
            Some(p) if p.exists() || !builtin_fallback => {
                let t = ShearTable::load(p).map_err(|e| CoSimError::Load(e.to_string()))?;
                Ok(Self::new(t, p.display().to_string()))
            }
            _ => {
                let t = ShearTable::builtin().map_err(|e| CoSimError::Load(e.to_string()))?;
                Ok(Self::new(t, "built-in models/load_surrogate.toml"))
            }
        }
    }

    /// The table.
    pub fn table(&self) -> &ShearTable {
        &self.table
    }

    fn force(&self, v: f64) -> f64 {
        self.table.force_n(v, self.accel_mps2)
    }
}

impl BeltLoad for SurrogateLoad {
    fn describe(&self) -> String {
        format!(
            "surrogate table {} in process ({})",
            self.source, self.table.label
        )
    }
    fn initialize(&mut self, t0_s: f64, v: f64) -> Result<f64, CoSimError> {
        self.accel_mps2 = 0.0;
        self.prev = Some((t0_s, v));
        Ok(self.force(v))
    }
    fn step(&mut self, t_s: f64, _h_s: f64, v: f64) -> Result<f64, CoSimError> {
        if !v.is_finite() {
            return Err(CoSimError::Load(format!("belt speed {v} is not finite")));
        }
        if let Some((t0, v0)) = self.prev {
            let dt = t_s - t0;
            if dt > 0.0 {
                let a_raw = (v - v0) / dt;
                let w = dt / (self.accel_filter_time_s + dt);
                self.accel_mps2 += (a_raw - self.accel_mps2) * w;
            }
        }
        self.prev = Some((t_s, v));
        Ok(self.force(v))
    }
    fn save_state(&mut self) -> Result<(), CoSimError> {
        self.saved = Some((self.accel_mps2, self.prev));
        Ok(())
    }
    fn restore_state(&mut self) -> Result<(), CoSimError> {
        let (a, prev) = self
            .saved
            .ok_or_else(|| CoSimError::Load("surrogate: no state saved".into()))?;
        self.accel_mps2 = a;
        self.prev = prev;
        Ok(())
    }
}

/// A belt-load FMU through the Rust `fmi` crate: input `belt_speed_mps`, output
/// `shear_force_n` — `FeederLoadSurrogate.fmu` (`feeder startup --load-fmu`) or
/// `FeederLoadDEM.fmu` (`feeder startup --fidelity dem --load-fmu`).
#[derive(Debug)]
pub struct FmuSurrogateLoad {
    slave: FmuSlave,
    vr_v: u32,
    vr_f: u32,
    /// The archive.
    pub path: PathBuf,
}

impl FmuSurrogateLoad {
    /// Opens and instantiates `path`.
    pub fn new(path: &Path) -> Result<Self, CoSimError> {
        let slave = FmuSlave::open(path, "load")?;
        Ok(FmuSurrogateLoad {
            vr_v: slave.vr(belt_load::BELT_SPEED)?,
            vr_f: slave.vr(belt_load::SHEAR_FORCE)?,
            slave,
            path: path.to_path_buf(),
        })
    }

    fn force(&mut self) -> Result<f64, CoSimError> {
        let mut f = [0.0];
        self.slave.get_reals_vr(&[self.vr_f], &mut f)?;
        Ok(f[0])
    }
}

impl BeltLoad for FmuSurrogateLoad {
    fn describe(&self) -> String {
        format!(
            "{} FMU ({}) via the Rust fmi crate",
            self.slave.model_name,
            self.path.display()
        )
    }
    fn initialize(&mut self, t0_s: f64, v: f64) -> Result<f64, CoSimError> {
        self.slave.set_reals_vr(&[self.vr_v], &[v])?;
        self.slave.initialize(t0_s)?;
        self.force()
    }
    fn step(&mut self, t_s: f64, h_s: f64, v: f64) -> Result<f64, CoSimError> {
        self.slave.set_reals_vr(&[self.vr_v], &[v])?;
        self.slave.do_step(t_s, h_s)?;
        self.force()
    }
    fn save_state(&mut self) -> Result<(), CoSimError> {
        self.slave.save_state()
    }
    fn restore_state(&mut self) -> Result<(), CoSimError> {
        self.slave.restore_state()
    }
}
