//! What a diagnosis takes and gives: its options, its error, and the result — the
//! calibrated machine, the findings, ambiguities and unexplained windows, and the traces —
//! with the start-up phases the report names.

use std::collections::BTreeMap;

use feeder_model::recording::{Averaging, Channel, LoadMode};
use serde::Serialize;

use super::explain::Thresholds;
use super::model::Run;
use super::signal;

/// Options of a diagnosis; `None` fields come from the recording's metadata or the data.
#[derive(Debug, Clone)]
pub struct Options {
    /// Loaded or empty (overrides the sidecar and the detection).
    pub mode: Option<LoadMode>,
    /// Switch-on time on the recording clock, s (overrides sidecar and estimation).
    pub switch_on_s: Option<f64>,
    /// How samples were formed (overrides the sidecar).
    pub averaging: Option<Averaging>,
    /// Averaging window of a sample, s (overrides the sidecar).
    pub window_s: Option<f64>,
    /// Also fit pairs of effects (default true).
    pub pairs: bool,
    /// Decision thresholds.
    pub thresholds: Thresholds,
    /// Length of a held-out block, s (at least 5 samples are used).
    pub block_s: f64,
    /// Levenberg–Marquardt iterations allowed per fit (each costs one model run per
    /// parameter).
    pub max_iter: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            mode: None,
            switch_on_s: None,
            averaging: None,
            window_s: None,
            pairs: true,
            thresholds: Thresholds::default(),
            block_s: 1.0,
            max_iter: 40,
        }
    }
}

/// An error of the diagnosis: the recording cannot be compared with the model.
#[derive(Debug, thiserror::Error)]
pub enum DiagnoseError {
    /// No current column.
    #[error("{0}: the recording has no `i_motor_a` column; diagnosis compares the motor current")]
    NoCurrent(String),
    /// The drive model failed.
    #[error("drive model: {0}")]
    Model(String),
    /// The data hold nothing a diagnosis can use (too short, no start, a flat line).
    #[error("nothing can be said: {0}")]
    NothingToSay(String),
    /// The recording is of another machine (or another kind of start).
    #[error("not this machine: {0}")]
    WrongMachine(String),
}

/// A start-up phase of the calibrated model, in recording time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Phase {
    /// `inrush`, `run_up`, `breakaway`, `acceleration` or `steady`.
    pub name: &'static str,
    /// [start, end], recording time, s.
    pub window_s: [f64; 2],
}

/// A residual window larger than the noise, in the calibrated model's current residual.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResidualWindow {
    /// [start, end], recording time, s.
    pub window_s: [f64; 2],
    /// RMS of the current residual in the window, A.
    pub rms_a: f64,
    /// Phases of the start the window overlaps.
    pub phases: Vec<&'static str>,
}

/// One calibrated machine parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibratedParam {
    /// Name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Prior centre (median or mean).
    pub prior: f64,
    /// Central 95 % interval of the prior.
    pub prior_95: [f64; 2],
    /// Posterior (MAP) value.
    pub posterior: f64,
    /// Posterior one-σ, physical units (autocorrelation-aware).
    pub posterior_sigma: f64,
    /// Shift of the posterior from the prior centre, in prior σ.
    pub shift_sigma: f64,
    /// At a hard bound 3 prior σ or more from the centre (see `Param::pinned`).
    pub pinned: bool,
    /// Where the prior comes from.
    pub source: String,
}

/// A named effect that explains part of the residual.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// Catalogue name.
    pub effect: String,
    /// What physics it is.
    pub description: String,
    /// Which law of it fitted best (empty if it has one), e.g. `RC detector`.
    pub variant: String,
    /// Where it acts on the current, recording time, s.
    pub window_s: [f64; 2],
    /// Fitted parameters.
    pub params: BTreeMap<String, f64>,
    /// One-σ of each (autocorrelation-aware posterior).
    pub params_sigma: BTreeMap<String, f64>,
    /// RMS of the current residual in the window with the calibrated machine, A.
    pub rms_before_a: f64,
    /// RMS of the current residual in the window with the improved model, A.
    pub rms_after_a: f64,
    /// 2 ln B of the model with this effect over the model without it.
    pub evidence_2lnb: f64,
    /// Held-out χ² of the model without it minus with it (positive: it predicts better).
    pub heldout_gain: f64,
    /// For an effect that takes over machine parameters: how far beyond their prior the
    /// recording needs them, in prior σ (name → shift).
    pub beyond_prior_sigma: BTreeMap<String, f64>,
    /// For a single effect named by the calibrated machine's own reading
    /// ([`super::explain::machine_reading`]: a prior–data conflict, or a pin the effect reads
    /// past): that parameter and its shift in prior σ (empty otherwise).
    pub machine_conflict_sigma: BTreeMap<String, f64>,
    /// The machine parameters it trades off against most (|posterior correlation|), all
    /// refitted with it.
    pub tested_against: Vec<(String, f64)>,
}

/// Explanations the recording cannot tell apart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ambiguity {
    /// The effects (or effect sets, joined by `+`) that fit equally well.
    pub effects: Vec<String>,
    /// 2 ln B of each over the model without it.
    pub evidence_2lnb: Vec<f64>,
    /// What measurement would separate them.
    pub separate_by: String,
}

/// A residual no catalogue effect explains.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Unexplained {
    /// [start, end], recording time, s.
    pub window_s: [f64; 2],
    /// `periodic`, `step`, `drift`, `offset` or `irregular`.
    pub kind: String,
    /// Frequency of a periodic residual, Hz.
    pub freq_hz: Option<f64>,
    /// RMS of the current residual in the window, A.
    pub rms_a: f64,
    /// Fraction of the window's residual the kind describes.
    pub explained: f64,
}

/// An effect the recording's sampling cannot show: the mode it adds lies above the
/// samples' Nyquist frequency ([`super::explain::resolves`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Unresolvable {
    /// Effect name.
    pub effect: String,
    /// Frequency of its mode with the fitted values, Hz.
    pub mode_hz: f64,
    /// Highest frequency the samples resolve, Hz.
    pub nyquist_hz: f64,
    /// What recording would test it.
    pub needs: String,
}

/// One candidate explanation that was fitted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateReport {
    /// Effect names.
    pub effects: Vec<String>,
    /// 2 ln B over the calibrated machine.
    pub evidence_2lnb: f64,
    /// Held-out χ² gain over the calibrated machine.
    pub heldout_gain: f64,
    /// Fitted effect parameters.
    pub params: BTreeMap<String, f64>,
    /// Share of what the calibrated machine leaves above the noise that it removes
    /// ([`super::explain::share`]).
    pub share_removed: f64,
    /// Prior–data conflict of the machine parameters its effects stand for, in σ
    /// ([`super::explain::conflicts`]).
    pub beyond_prior_sigma: BTreeMap<String, f64>,
    /// The machine parameters its fit needs at a hard bound far from their prior
    /// ([`super::explain::Candidate::pins`]): an explanation that needs one asks for another
    /// machine.
    pub pinned: Vec<String>,
    /// Per recorded channel: Σ ((recorded − model)/σ_noise)² over its samples, and their
    /// number ([`super::evidence::Score::noise_chi2`]).
    pub noise_chi2: BTreeMap<String, (f64, usize)>,
    /// Whether it passed the tests.
    pub accepted: bool,
    /// The frequency of a mode it adds that the sampling cannot resolve, Hz.
    pub unresolved_mode_hz: Option<f64>,
}

/// Traces for the plot, on the recording's samples.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Traces {
    /// Recording time, s.
    pub t_s: Vec<f64>,
    /// Recorded current, A.
    pub recorded_a: Vec<f64>,
    /// Nominal model (prior centres), A.
    pub nominal_a: Vec<f64>,
    /// Calibrated machine, A.
    pub calibrated_a: Vec<f64>,
    /// Improved model (calibrated + findings), A.
    pub improved_a: Vec<f64>,
}

/// The result of a diagnosis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnosis {
    /// Recording file.
    pub recording: String,
    /// Model used.
    pub model: String,
    /// One line: what the diagnosis concludes.
    pub verdict: String,
    /// Switch-on time on the recording clock, s.
    pub switch_on_s: f64,
    /// How the switch-on was found.
    pub switch_on_source: String,
    /// `loaded` or `empty`.
    pub mode: LoadMode,
    /// How the mode was decided.
    pub mode_basis: String,
    /// Samples.
    pub samples: usize,
    /// Mean sample interval, s.
    pub interval_s: f64,
    /// Averaging assumed.
    pub averaging: Averaging,
    /// Columns used.
    pub channels: Vec<String>,
    /// Measured white noise of the current, A.
    pub noise_a: f64,
    /// Measured noise of every channel used.
    pub noise: BTreeMap<String, f64>,
    /// RMS current residual of the nominal model (prior centres, aligned), A.
    pub rms_before_a: f64,
    /// RMS current residual of the calibrated machine, A.
    pub rms_calibrated_a: f64,
    /// RMS current residual of the improved model, A.
    pub rms_after_a: f64,
    /// `rms_after_a / noise_a`.
    pub rms_after_over_noise: f64,
    /// Calibrated machine parameters (name → posterior).
    pub calibrated: BTreeMap<String, f64>,
    /// Their posterior σ.
    pub calibrated_sigma: BTreeMap<String, f64>,
    /// The calibration in full: prior, posterior, shift, pinned.
    pub calibration: Vec<CalibratedParam>,
    /// Lag-1 autocorrelation of each channel's residual in the noise model.
    pub residual_rho: BTreeMap<String, f64>,
    /// RMS of each channel's residual in units of its σ (noise, model floor and timing),
    /// by stretch of the start (`before`, `run_up`, `acceleration`, `steady`), final model.
    pub residual_sigma: BTreeMap<String, BTreeMap<String, f64>>,
    /// Start-up phases of the calibrated model, recording time.
    pub phases: Vec<Phase>,
    /// Residual windows of the calibrated machine above the noise.
    pub windows: Vec<ResidualWindow>,
    /// Named effects.
    pub findings: Vec<Finding>,
    /// Explanations that fit equally well.
    pub ambiguous: Vec<Ambiguity>,
    /// Residual nothing in the catalogue explains.
    pub unexplained: Vec<Unexplained>,
    /// Effects this recording's sampling cannot show, so not named whatever they fit.
    pub not_resolved: Vec<Unresolvable>,
    /// Every candidate tried, best first.
    pub candidates: Vec<CandidateReport>,
    /// Model simulations run.
    pub simulations: usize,
    /// Wall time of the diagnosis, s.
    pub runtime_s: f64,
    /// Traces for plotting (not in the JSON).
    #[serde(skip)]
    pub traces: Traces,
}

/// Start-up phases of a run (model time), from its current and belt speed.
pub fn phases_of(run: &Run) -> Vec<(&'static str, f64, f64)> {
    const DT: f64 = 0.005;
    let Some(cur) = run.current() else {
        return vec![];
    };
    let i = cur.uniform(DT);
    let n = i.len();
    if n < 4 {
        return vec![];
    }
    let t_end = n as f64 * DT;
    let steady = signal::median(&i[(n * 4 / 5)..]);
    let peak_k = (0..n.min((1.0 / DT) as usize + 1))
        .max_by(|&a, &b| i[a].total_cmp(&i[b]))
        .unwrap_or(0);
    let half = 0.5 * (i[peak_k] + steady);
    let t_inrush = (peak_k..n)
        .find(|&k| i[k] < half)
        .map(|k| k as f64 * DT)
        .unwrap_or(0.2);
    let t_runup = (0..n)
        .rev()
        .find(|&k| (i[k] - steady).abs() > 0.1 * steady.max(1.0))
        .map(|k| (k + 1) as f64 * DT)
        .unwrap_or(t_inrush)
        .max(t_inrush);
    let mut out = vec![("inrush", 0.0, t_inrush)];
    if let Some(vs) = run.channels.get(&Channel::VBeltMps) {
        let v = vs.uniform(DT);
        let vf = signal::median(&v[(v.len() * 4 / 5)..]);
        let t_of = |frac: f64| {
            v.iter()
                .position(|&x| x > frac * vf)
                .map(|k| k as f64 * DT)
                .unwrap_or(t_end)
        };
        let t_move = t_of(0.02).max(t_inrush);
        let t_break = t_of(0.10).max(t_move);
        let t_full = t_of(0.98).max(t_break);
        if t_move > t_inrush {
            out.push(("run_up", t_inrush, t_move));
        }
        out.push(("breakaway", t_move, t_break));
        out.push(("acceleration", t_break, t_full));
        out.push(("steady", t_full.max(t_runup), t_end));
    } else {
        out.push(("run_up", t_inrush, t_runup));
        out.push(("steady", t_runup, t_end));
    }
    out
}
