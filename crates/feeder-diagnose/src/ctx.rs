//! The fitting context: the recording's channels with their per-sample σ, the residual
//! rows, the model runs (cached) and their resampling like the instrument, and the layout
//! of a fit vector `[switch-on, free machine parameters…, effect parameters…]`.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use feeder_model::recording::{Averaging, Channel, LoadMode};

use super::evidence::Rows;
use super::fit::{FitResult, Param, fit_map};
use super::model::{ActiveEffect, EffectInfo, Run, StartModel};
use super::signal;

/// Timing uncertainty of a sample, s: the recorder's clock and the model's output interval.
/// Where the signal changes fast (inrush, end of run-up) this, not the noise, bounds how
/// well any model can match a sample.
pub const TIMING_S: f64 = 1e-3;

/// Per-channel weighting: relative model accuracy and an absolute floor (besides the
/// measured noise and the timing term). The relative term is what a model fitted to a data
/// sheet can promise at best (1 % of a current, a power or a force — the accuracy class of
/// a good clamp meter too); speeds and voltage are modelled closer than that.
pub fn model_floor(ch: Channel) -> (f64, f64) {
    match ch {
        Channel::IMotorA => (0.01, 0.0),
        Channel::VLineV => (0.002, 0.0),
        Channel::NMotorRpm => (0.0005, 0.5),
        Channel::VBeltMps => (0.01, 0.003),
        Channel::PKw => (0.01, 0.3),
        Channel::FShearKn => (0.01, 0.5),
    }
}

/// Smallest measurement noise assumed for a channel (its typical resolution).
fn noise_floor(ch: Channel) -> f64 {
    match ch {
        Channel::IMotorA => 0.05,
        Channel::VLineV => 0.1,
        Channel::NMotorRpm => 0.1,
        Channel::VBeltMps => 5e-4,
        Channel::PKw => 0.02,
        Channel::FShearKn => 0.05,
    }
}

/// One recorded channel as fitted.
#[derive(Debug, Clone)]
pub struct ChannelData {
    /// Which channel.
    pub ch: Channel,
    /// Recorded values.
    pub y: Vec<f64>,
    /// Per-sample σ: noise, model floor and timing.
    pub sig: Vec<f64>,
    /// Samples used as residual rows.
    pub idx: Vec<usize>,
    /// Measured white noise σ (second differences).
    pub noise: f64,
    /// How the instrument forms a sample of this channel.
    pub averaging: Averaging,
}

impl ChannelData {
    /// Build from data: noise from the second differences, σ per sample.
    pub fn new(ch: Channel, t: &[f64], y: &[f64], averaging: Averaging) -> ChannelData {
        let noise = signal::noise_sigma(y).max(noise_floor(ch));
        let (rel, abs) = model_floor(ch);
        let n = y.len();
        let sig = (0..n)
            .map(|k| {
                let a = k.saturating_sub(1);
                let b = (k + 1).min(n - 1);
                let slope = if b > a {
                    (y[b] - y[a]) / (t[b] - t[a])
                } else {
                    0.0
                };
                (noise * noise + (rel * y[k]).powi(2) + abs * abs + (TIMING_S * slope).powi(2))
                    .sqrt()
            })
            .collect();
        // an RMS current or voltage is an interval RMS; the other quantities are averaged
        let averaging = match (ch, averaging) {
            (Channel::IMotorA | Channel::VLineV, a) => a,
            (_, Averaging::Rms) => Averaging::Mean,
            (_, a) => a,
        };
        ChannelData {
            ch,
            y: y.to_vec(),
            sig,
            idx: (0..n).collect(),
            noise,
            averaging,
        }
    }
}

/// Which machine parameters are free and which effects are on.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Indices into the machine parameter list.
    pub free: Vec<usize>,
    /// Indices into the catalogue.
    pub effects: Vec<usize>,
}

/// A fitted model: its parameters, values and the fit.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// Layout of the fit vector.
    pub layout: Layout,
    /// The fit vector's parameters (switch-on, free machine, effects).
    pub params: Vec<Param>,
    /// The fit.
    pub fit: FitResult,
    /// Switch-on time on the recording clock, s.
    pub offset: f64,
    /// Every machine value (fixed ones included).
    pub machine: Vec<f64>,
    /// The effects with their values.
    pub effects: Vec<ActiveEffect>,
}

impl Fitted {
    /// Number of effect parameters before effect `j` of the layout, offset into the vector.
    pub fn effect_offset(&self, cat: &[EffectInfo], j: usize) -> usize {
        1 + self.layout.free.len()
            + self.layout.effects[..j]
                .iter()
                .map(|&e| cat[e].params.len())
                .sum::<usize>()
    }
}

/// Everything fixed while fitting.
pub struct Ctx<'a, M: StartModel + ?Sized> {
    /// The model.
    pub model: &'a M,
    /// Loaded or empty.
    pub mode: LoadMode,
    /// Recording time.
    pub t: &'a [f64],
    /// Recorded channels (the current first).
    pub chans: Vec<ChannelData>,
    /// Residual rows.
    pub rows: Rows,
    /// Averaging window of a sample, s (`None`: the sample interval).
    pub window_s: Option<f64>,
    /// Simulated duration, s.
    pub t_sim_s: f64,
    /// Machine parameters of the mode.
    pub machine: Vec<Param>,
    /// The catalogue.
    pub catalogue: Vec<EffectInfo>,
    sims: AtomicUsize,
    cache: Mutex<VecDeque<(Vec<u64>, Arc<Run>)>>,
}

impl<'a, M: StartModel + ?Sized> Ctx<'a, M> {
    /// A context; rows are built from the channels' `idx`.
    pub fn new(
        model: &'a M,
        mode: LoadMode,
        t: &'a [f64],
        chans: Vec<ChannelData>,
        window_s: Option<f64>,
        t_sim_s: f64,
    ) -> Self {
        let mut c = Ctx {
            model,
            mode,
            t,
            chans,
            rows: Rows::default(),
            window_s,
            t_sim_s,
            machine: model.machine(mode),
            catalogue: model.catalogue(),
            sims: AtomicUsize::new(0),
            cache: Mutex::new(VecDeque::new()),
        };
        c.rebuild_rows();
        c
    }

    /// Mean interval of the recording's samples, s.
    pub fn mean_interval_s(&self) -> f64 {
        let t = self.t;
        (t[t.len() - 1] - t[0]) / (t.len().max(2) - 1) as f64
    }

    /// Set the mode (machine list, cache).
    pub fn set_mode(&mut self, mode: LoadMode) {
        self.mode = mode;
        self.machine = self.model.machine(mode);
        if let Ok(mut c) = self.cache.lock() {
            c.clear();
        }
    }

    /// Rebuild the rows from the channels' `idx`.
    pub fn rebuild_rows(&mut self) {
        let mut rows = Rows {
            n_channels: self.chans.len(),
            ..Rows::default()
        };
        for (c, ch) in self.chans.iter().enumerate() {
            for &k in &ch.idx {
                rows.channel.push(c);
                rows.t_s.push(self.t[k]);
            }
        }
        rows.whole_channels();
        self.rows = rows;
    }

    /// Model simulations so far.
    pub fn simulations(&self) -> usize {
        self.sims.load(Ordering::Relaxed)
    }

    /// The machine's prior centres.
    pub fn nominal_machine(&self) -> Vec<f64> {
        self.machine.iter().map(|p| p.start).collect()
    }

    /// Simulate (cached on the exact parameter values).
    pub fn run(&self, machine: &[f64], effects: &[ActiveEffect]) -> Result<Arc<Run>, String> {
        let mut key: Vec<u64> = machine.iter().map(|v| v.to_bits()).collect();
        for e in effects {
            key.push(e.index as u64 + 0xE000);
            key.extend(e.params.iter().map(|v| v.to_bits()));
        }
        if let Ok(c) = self.cache.lock()
            && let Some((_, r)) = c.iter().find(|(k, _)| *k == key)
        {
            return Ok(r.clone());
        }
        self.sims.fetch_add(1, Ordering::Relaxed);
        let run = Arc::new(
            self.model
                .simulate(self.mode, machine, effects, self.t_sim_s)?,
        );
        if run
            .current()
            .is_none_or(|c| c.values.iter().any(|v| !v.is_finite()))
        {
            return Err("the model produced a non-finite current".into());
        }
        if let Ok(mut c) = self.cache.lock() {
            c.push_front((key, run.clone()));
            c.truncate(8);
        }
        Ok(run)
    }

    /// A run's channel resampled like the instrument at every recording sample.
    pub fn predict(
        &self,
        run: &Run,
        machine: &[f64],
        offset: f64,
        ch: Channel,
        avg: Averaging,
    ) -> Vec<f64> {
        let Some(series) = run.channels.get(&ch) else {
            return vec![f64::NAN; self.t.len()];
        };
        let before = self.model.before_switch_on(ch, machine, self.mode);
        let before = if before.is_finite() {
            before
        } else {
            series.values.first().copied().unwrap_or(0.0)
        };
        signal::resample_pw(
            &series.ends_s,
            &series.values,
            before,
            self.t,
            offset,
            self.window_s,
            avg,
        )
    }

    /// Weighted residuals (model − data)/σ on the rows.
    pub fn residuals(&self, run: &Run, machine: &[f64], offset: f64) -> Vec<f64> {
        let mut r = Vec::with_capacity(self.rows.len());
        for c in &self.chans {
            let m = self.predict(run, machine, offset, c.ch, c.averaging);
            r.extend(c.idx.iter().map(|&k| (m[k] - c.y[k]) / c.sig[k]));
        }
        r
    }

    /// The fit parameters of a layout: switch-on (uniform over ± `halfwidth`), the free
    /// machine parameters (starting at `base`), the effects' (starting at `starts`).
    pub fn params_of(
        &self,
        layout: &Layout,
        base: &[f64],
        starts: &[Vec<f64>],
        offset: f64,
        halfwidth: f64,
    ) -> Vec<Param> {
        let mut v = vec![Param::uniform(
            "switch_on_s",
            offset - halfwidth,
            offset + halfwidth,
            offset,
        )];
        for &i in &layout.free {
            v.push(Param {
                start: base[i],
                ..self.machine[i].clone()
            });
        }
        for (j, &e) in layout.effects.iter().enumerate() {
            for (k, p) in self.catalogue[e].params.iter().enumerate() {
                v.push(Param {
                    name: format!("{}.{}", self.catalogue[e].name, p.name),
                    start: starts
                        .get(j)
                        .and_then(|s| s.get(k))
                        .copied()
                        .unwrap_or(p.start),
                    ..p.clone()
                });
            }
        }
        v
    }

    /// The machine parameters that an effect set leaves free (all but the replaced ones).
    pub fn free_for(&self, effects: &[usize]) -> Vec<usize> {
        (0..self.machine.len())
            .filter(|&i| {
                !effects
                    .iter()
                    .any(|&e| self.catalogue[e].replaces.contains(&self.machine[i].name))
            })
            .collect()
    }

    /// Split a fit vector into switch-on, the whole machine vector and the active effects.
    /// Replaced machine parameters sit at their prior centre.
    pub fn split(
        &self,
        layout: &Layout,
        base: &[f64],
        p: &[f64],
    ) -> (f64, Vec<f64>, Vec<ActiveEffect>) {
        let mut machine = base.to_vec();
        for (i, m) in self.machine.iter().enumerate() {
            if !layout.free.contains(&i)
                && layout
                    .effects
                    .iter()
                    .any(|&e| self.catalogue[e].replaces.contains(&m.name))
            {
                machine[i] = m.start;
            }
        }
        let mut k = 1;
        for &i in &layout.free {
            machine[i] = p[k];
            k += 1;
        }
        let mut eff = Vec::new();
        for &e in &layout.effects {
            let n = self.catalogue[e].params.len();
            eff.push(ActiveEffect {
                index: e,
                params: p[k..k + n].to_vec(),
            });
            k += n;
        }
        (p[0], machine, eff)
    }

    /// Fit a layout from `base` (machine) and effect `starts`.
    pub fn fit(
        &self,
        layout: &Layout,
        base: &[f64],
        starts: &[Vec<f64>],
        offset: f64,
        halfwidth: f64,
        max_iter: usize,
    ) -> Option<Fitted> {
        self.fit_rows(layout, base, starts, offset, halfwidth, max_iter, None)
    }

    /// [`Ctx::fit`] on the rows `keep` marks only (all rows if `None`).
    #[allow(clippy::too_many_arguments)]
    pub fn fit_rows(
        &self,
        layout: &Layout,
        base: &[f64],
        starts: &[Vec<f64>],
        offset: f64,
        halfwidth: f64,
        max_iter: usize,
        keep: Option<&[bool]>,
    ) -> Option<Fitted> {
        let params = self.params_of(layout, base, starts, offset, halfwidth);
        self.fit_params(layout, base, params, max_iter, keep)
    }

    /// Fit prepared parameters (from [`Ctx::params_of`], starts possibly moved) on the rows
    /// `keep` marks (all if `None`).
    pub fn fit_params(
        &self,
        layout: &Layout,
        base: &[f64],
        params: Vec<Param>,
        max_iter: usize,
        keep: Option<&[bool]>,
    ) -> Option<Fitted> {
        let f = |p: &[f64]| -> Option<Vec<f64>> {
            let (off, mach, eff) = self.split(layout, base, p);
            let run = self.run(&mach, &eff).ok()?;
            let r = self.residuals(&run, &mach, off);
            Some(match keep {
                Some(k) => r
                    .into_iter()
                    .zip(k)
                    .filter(|(_, k)| **k)
                    .map(|(v, _)| v)
                    .collect(),
                None => r,
            })
        };
        let fit = fit_map(&f, &params, max_iter)?;
        let (offset, machine, effects) = self.split(layout, base, &fit.params);
        Some(Fitted {
            layout: layout.clone(),
            params,
            fit,
            offset,
            machine,
            effects,
        })
    }

    /// Objective (data χ² + prior Σz²) of a fit vector, for scans.
    pub fn objective(
        &self,
        layout: &Layout,
        base: &[f64],
        params: &[Param],
        p: &[f64],
    ) -> Option<f64> {
        let (off, mach, eff) = self.split(layout, base, p);
        let run = self.run(&mach, &eff).ok()?;
        let r = self.residuals(&run, &mach, off);
        let prior: f64 = params
            .iter()
            .zip(p)
            .filter_map(|(s, &v)| s.prior_z(v))
            .map(|z| z * z)
            .sum();
        Some(r.iter().map(|v| v * v).sum::<f64>() + prior)
    }

    /// Per recorded channel, Σ ((recorded − model) / measured noise σ)² over its samples and
    /// their number ([`super::evidence::Score::noise_chi2`]).
    pub fn noise_chi2(&self, f: &Fitted) -> Option<Vec<(f64, usize)>> {
        let run = self.run(&f.machine, &f.effects).ok()?;
        self.chans
            .iter()
            .map(|c| {
                let m = self.predict(&run, &f.machine, f.offset, c.ch, c.averaging);
                (m.len() == c.y.len()).then(|| {
                    let chi2 = c.y.iter().zip(&m).map(|(y, m)| ((y - m) / c.noise).powi(2));
                    (chi2.sum(), m.len())
                })
            })
            .collect()
    }

    /// The current predicted by a fitted model at every sample.
    pub fn current_of(&self, f: &Fitted) -> Option<Vec<f64>> {
        let run = self.run(&f.machine, &f.effects).ok()?;
        let avg = self.chans[0].averaging;
        Some(self.predict(&run, &f.machine, f.offset, Channel::IMotorA, avg))
    }
}
