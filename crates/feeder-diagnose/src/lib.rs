//! `feeder diagnose`: find where a recording and the model differ, name the physics the
//! model leaves out, model it, and show the fit improve.
//!
//! Method (`docs/diagnose.md` gives it in full):
//! 1. **Check** — a flat line, a motor already running, or levels no 110 kW feeder drive
//!    shows are refused with the reason ([`checks`]).
//! 2. **Align** — tell loaded from empty (shear force column, else running current) and
//!    find the switch-on on the recorder's clock with the nominal machine resampled like the
//!    instrument (interval RMS or mean, [`signal::resample`]).
//! 3. **Calibrate the machine** — every parameter a site does not know exactly (motor
//!    circuit scales, inertias, belt and load mass, the coupling's fill law and λ scale,
//!    supply voltage and impedance, belt strand, resistance, shear, the contactor's closing
//!    angle) is fitted by MAP least squares against its documented prior
//!    ([`priors`], `models/diagnose_priors.toml`), on every recorded channel.
//! 4. **Explain what remains** — each catalogue effect is fitted together with the machine
//!    ([`explain`]); it is named only if it beats the calibrated machine by 2 ln B ≥ 10
//!    (Laplace evidence under an AR(1) noise model of the residual, [`evidence`]) and
//!    predicts held-out contiguous time blocks better. An effect that acts on a machine
//!    parameter (fill law, supply impedance, X_m, belt strand) takes that parameter beyond
//!    its prior, so it has to be needed beyond what the prior allows: by the evidence, or
//!    by a prior–data conflict of |z| ≥ 3 ([`explain::conflict`]). Pairs are fitted for
//!    what one effect leaves, and every effect of a pair has to be needed. An effect whose
//!    signature is a mode above the samples' Nyquist frequency (a belt swinging at 1 Hz in
//!    1 s means) is not named: the recording cannot show it ([`explain::resolves`]).
//! 5. **Ambiguity is an answer** — explanations closer than 2 ln B = 6 are reported as
//!    ambiguous, with the channel and sampling rate that would separate them.
//! 6. **Unexplained** — what is still above the noise is characterised (periodic with its
//!    frequency, step, drift) and never forced onto a catalogue name.
#![warn(missing_docs)]

pub mod assemble;
pub mod checks;
pub mod ctx;
pub mod diagnosis;
pub mod drive;
pub mod evidence;
pub mod explain;
pub mod fit;
pub mod generate;
pub mod method;
pub mod model;
pub mod output;
pub mod priors;
pub mod signal;
pub mod site;

pub use method::{
    Ambiguity, CalibratedParam, CandidateReport, DiagnoseError, Diagnosis, Finding, Options, Phase,
    ResidualWindow, Traces, Unexplained, Unresolvable, diagnose,
};
pub use model::{ActiveEffect, EffectInfo, Run, StartModel};
