//! The fixed-step co-simulation master: drive ⇄ belt load, exchanging the belt speed
//! (drive → load) and the belt shear force (load → drive) at every macro step.

use super::CoSimError;
use super::drive::{DriveSide, DriveSignals};
use super::load::BeltLoad;

/// Default macro (communication) step [s]: 2 ms.
///
/// Why: (1) the reported current is a sliding RMS over one 50 Hz cycle (20 ms): 2 ms gives
/// 10 samples per window, so the inrush peak of the RMS is resolved to ≈ 1 %; (2) the
/// fastest belt-load dynamics are the breakaway — the surrogate drops from the static to
/// the dynamic shear within 0.02 m/s, i.e. ≈ 50–100 ms at the start-up acceleration
/// (0.2–0.4 m/s²) — and the belt's elastic mode (≈ 1.5 Hz, reference-data §8) lasts ≈ 0.7 s: 2 ms is
/// 25–50 steps across the breakaway and > 300 per belt period, so the one-step lag of an
/// explicit (zero-order hold) coupling is small; (3) a DEM belt load steps at 0.1–0.5 ms
/// (reference-data §6), so one macro step is 4–20 DEM steps. `--check-step` shows the change on
/// halving it (< 1 % is the acceptance).
pub const DEFAULT_MACRO_STEP_S: f64 = 2e-3;

/// Ordering of the two subsystems within a macro step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum Scheme {
    /// Drive first with the load's last force, then the load with the drive's new speed
    /// (`F_{k+1} = load(v_{k+1})`): one step less lag than Jacobi.
    #[default]
    GaussSeidel,
    /// Both from the values at the start of the step (`F_{k+1} = load(v_k)`): the two could
    /// run in parallel.
    Jacobi,
}

impl std::str::FromStr for Scheme {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().replace(['-', '_'], "").as_str() {
            "gaussseidel" | "gs" => Ok(Scheme::GaussSeidel),
            "jacobi" => Ok(Scheme::Jacobi),
            _ => Err(format!("unknown scheme {s:?} (gauss-seidel | jacobi)")),
        }
    }
}

/// What the drive receives as the force held over a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum Extrapolation {
    /// Zero-order hold of the load's last output.
    #[default]
    Hold,
    /// Linear extrapolation to the middle of the step, `F_k + (F_k − F_{k−1})/2` (second-order
    /// accurate average over the step for a smooth force), clamped at 0.
    Linear,
}

/// Master settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MasterOptions {
    /// Macro step [s].
    pub macro_step_s: f64,
    /// Simulated time after switch-on [s].
    pub t_end_s: f64,
    /// Ordering.
    pub scheme: Scheme,
    /// Force extrapolation.
    pub extrapolation: Extrapolation,
    /// Keep every n-th macro step in the samples (≥ 1; the first and last are always kept).
    pub keep_every: usize,
    /// Step rejection: a step across which the load's force changes by more than this [N]
    /// is undone (both sides' saved FMU states restored) and repeated as two half steps,
    /// down to the macro step / 2^[`MAX_HALVINGS`]; after an accepted step the step doubles
    /// back towards the macro step. The communication points of the samples stay on the
    /// macro-step grid. `None`: fixed macro step.
    pub reject_force_jump_n: Option<f64>,
}

/// Halvings of the macro step a rejected step may go down to (2 ms → 31 µs).
pub const MAX_HALVINGS: u32 = 6;

impl Default for MasterOptions {
    fn default() -> Self {
        MasterOptions {
            macro_step_s: DEFAULT_MACRO_STEP_S,
            t_end_s: 15.0,
            scheme: Scheme::GaussSeidel,
            extrapolation: Extrapolation::Hold,
            keep_every: 1,
            reject_force_jump_n: None,
        }
    }
}

impl MasterOptions {
    /// Checks the options (each error names its option); returns the number of macro steps.
    pub fn validate(&self) -> Result<usize, CoSimError> {
        let h = self.macro_step_s;
        if !(h.is_finite() && h > 0.0 && h <= 0.1) {
            return Err(CoSimError::Option(format!(
                "--macro-step must be in (0, 0.1] s, got {h}"
            )));
        }
        if !(self.t_end_s.is_finite() && self.t_end_s > 0.0 && self.t_end_s <= 3600.0) {
            return Err(CoSimError::Option(format!(
                "--t-end must be in (0, 3600] s, got {}",
                self.t_end_s
            )));
        }
        if let Some(j) = self.reject_force_jump_n
            && !(j.is_finite() && j > 0.0)
        {
            return Err(CoSimError::Option(format!(
                "step-rejection force jump (--check-rejection) must be > 0 N, got {j}"
            )));
        }
        let n = (self.t_end_s / h).round();
        if n > 1e8 {
            return Err(CoSimError::Option("too many macro steps (> 1e8)".into()));
        }
        Ok((n as usize).max(1))
    }
}

/// One communication point.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CoSimSample {
    /// Time after switch-on [s].
    pub t_s: f64,
    /// Drive signals at `t_s`.
    pub drive: DriveSignals,
    /// Load output at `t_s` [N].
    pub f_load_n: f64,
    /// Force the drive held over the step that ended at `t_s` [N].
    pub f_applied_n: f64,
    /// Belt speed the load was given for the step that ended at `t_s` [m/s].
    pub v_load_mps: f64,
    /// Work absorbed by the load as the load sees it, `∫ F_load · v_load dt` (trapezoid over
    /// the communication points) since t = 0 [J].
    pub e_load_j: f64,
}

/// Result of a co-simulation run.
#[derive(Debug, Clone)]
pub struct CoSimRun {
    /// Samples (every `keep_every` macro steps, first and last included).
    pub samples: Vec<CoSimSample>,
    /// Settings used.
    pub options: MasterOptions,
    /// Drive description.
    pub drive: String,
    /// Load description.
    pub load: String,
    /// Number of macro steps.
    pub steps: usize,
    /// Steps actually taken (macro steps and the parts of split ones).
    pub sub_steps: usize,
    /// Steps undone and repeated shorter (step rejection).
    pub rejected: usize,
    /// Shortest step taken [s].
    pub smallest_step_s: f64,
}

impl CoSimRun {
    /// Last sample.
    pub fn last(&self) -> &CoSimSample {
        // a run has at least the t = 0 sample
        &self.samples[self.samples.len() - 1]
    }

    /// Interface energy balance: (work the belt did on the shear inside the drive − work the
    /// load absorbed) / work the load absorbed. `None` while nothing moved.
    pub fn interface_energy_error(&self) -> Option<f64> {
        let l = self.last();
        (l.e_load_j > 0.0).then(|| (l.drive.e_shear_j - l.e_load_j) / l.e_load_j)
    }
}

/// Progress report at each macro step: (simulated time [s], end time [s], signals).
pub type Progress<'a> = &'a mut dyn FnMut(f64, f64, &DriveSignals);

/// Runs the co-simulation from switch-on (t = 0) to `opts.t_end_s`.
pub fn run(
    drive: &mut dyn DriveSide,
    load: &mut dyn BeltLoad,
    opts: &MasterOptions,
    progress: Option<Progress<'_>>,
) -> Result<CoSimRun, CoSimError> {
    let n = opts.validate()?;
    let keep = opts.keep_every.max(1);
    let h = opts.macro_step_s;
    let mut progress = progress;
    let check_force = |f: f64, t: f64| -> Result<f64, CoSimError> {
        if f.is_finite() && f >= 0.0 {
            Ok(f)
        } else {
            Err(CoSimError::Load(format!(
                "shear force {f} N at t = {t} s: must be finite and >= 0"
            )))
        }
    };
    // t = 0: the drive at standstill, the load at v = 0
    let mut t = 0.0;
    let v0 = 0.0;
    let mut f_k = check_force(load.initialize(t, v0)?, t)?;
    drive.initialize(t, f_k)?;
    let mut sig = drive.signals()?;
    let mut f_prev = f_k;
    let mut p_load_prev = f_k * v0;
    let mut e_load = 0.0;
    let mut samples = Vec::with_capacity(n / keep + 2);
    samples.push(CoSimSample {
        t_s: t,
        drive: sig,
        f_load_n: f_k,
        f_applied_n: f_k,
        v_load_mps: v0,
        e_load_j: 0.0,
    });
    let (mut sub_steps, mut rejected, mut smallest) = (0usize, 0usize, h);
    let h_min = h / f64::from(1u32 << MAX_HALVINGS);
    for k in 0..n {
        // the macro step [t, t + h], split while the force jumps
        let mut left = h;
        let mut sub = h;
        let (mut f_hold, mut v_given) = (f_k, sig.v_belt_mps);
        while left > 0.0 {
            sub = sub.min(left);
            if opts.reject_force_jump_n.is_some() {
                drive.save_state()?;
                load.save_state()?;
            }
            f_hold = match opts.extrapolation {
                Extrapolation::Hold => f_k,
                Extrapolation::Linear => (f_k + 0.5 * (f_k - f_prev)).max(0.0),
            };
            let v_start = sig.v_belt_mps;
            drive.set_shear(f_hold)?;
            drive.step(t, sub)?;
            let sig_new = drive.signals()?;
            v_given = match opts.scheme {
                Scheme::GaussSeidel => sig_new.v_belt_mps,
                Scheme::Jacobi => v_start,
            };
            let f_new = check_force(load.step(t, sub, v_given)?, t + sub)?;
            if let Some(jump) = opts.reject_force_jump_n
                && (f_new - f_k).abs() > jump
                && sub > h_min * 1.5
            {
                drive.restore_state()?;
                load.restore_state()?;
                rejected += 1;
                sub *= 0.5;
                continue;
            }
            t += sub;
            left -= sub;
            sub_steps += 1;
            smallest = smallest.min(sub);
            let p_load = f_new * v_given;
            e_load += 0.5 * (p_load_prev + p_load) * sub;
            p_load_prev = p_load;
            f_prev = f_k;
            f_k = f_new;
            sig = sig_new;
            sub = (2.0 * sub).min(h);
        }
        if (k + 1) % keep == 0 || k + 1 == n {
            samples.push(CoSimSample {
                t_s: t,
                drive: sig,
                f_load_n: f_k,
                f_applied_n: f_hold,
                v_load_mps: v_given,
                e_load_j: e_load,
            });
        }
        if let Some(p) = progress.as_mut() {
            p(t, opts.t_end_s, &sig);
        }
    }
    Ok(CoSimRun {
        samples,
        options: *opts,
        drive: drive.describe(),
        load: load.describe(),
        steps: n,
        sub_steps,
        rejected,
        smallest_step_s: smallest,
    })
}
