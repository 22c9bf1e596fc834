//! `feeder diagnose`: find where a recording and the model differ, name the physics the
//! model leaves out, model it, and show the fit improve (issue 8).
//!
//! Method (a design a reviewer can follow):
//! 1. **Align** — estimate the switch-on instant on the recorder's clock by least squares
//!    of the nominal model resampled like the instrument (interval RMS or mean,
//!    [`signal::resample`]) over the offset; tell loaded from empty by the running current.
//! 2. **Calibrate** — fit the nominal unknowns (empty-belt resistance, shear level, supply
//!    voltage when a voltage column exists) within physical bounds on the steady running
//!    part; reported under `calibrated`, not as missing physics.
//! 3. **Locate** — residual windows above the noise (robust high-pass σ), with the start-up
//!    phases they fall in.
//! 4. **Explain** — fit each catalogue effect and pairs (bounded Levenberg–Marquardt on the
//!    even samples), rank by BIC, check on the odd samples (held out), require that the
//!    effect removes most of a window's excess χ²; keep the smallest set.
//! 5. **Unexplained** — what remains above the noise is characterised (periodic with its
//!    frequency, step, drift) and never forced onto a catalogue name.

pub mod cli;
pub mod drive;
pub mod fit;
pub mod generate;
pub mod method;
pub mod model;
pub mod output;
pub mod signal;
pub mod site;

pub use method::{
    Candidate, DiagnoseError, Diagnosis, Finding, Options, Phase, ResidualWindow, Traces,
    Unexplained, diagnose,
};
pub use model::{ActiveEffect, EffectInfo, Run, StartModel, Unknown};
