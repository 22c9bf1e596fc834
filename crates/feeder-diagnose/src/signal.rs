//! Signal tools for comparing a model trace with a recording: instrument-like resampling,
//! switch-on estimation, noise level, residual windows, change points and the character of
//! a residual. Pure functions on slices; times in seconds.

use rustfft::{FftPlanner, num_complex::Complex};
use serde::Serialize;

use feeder_model::recording::Averaging;

/// A model trace sampled uniformly from the switch-on: `values[i]` holds on
/// `[i·dt_s, (i+1)·dt_s)` (model time, switch-on at 0). Before 0 the value is `before`
/// (0 A for a current: the motor is off); after the end the last value holds.
#[derive(Debug, Clone)]
pub struct UniformTrace<'a> {
    /// Sample interval, s.
    pub dt_s: f64,
    /// Values, one per interval.
    pub values: &'a [f64],
    /// Value before switch-on.
    pub before: f64,
}

/// Cumulative integrals of `x` and `x²` of a piecewise-constant trace, for O(1) window means.
struct Prefix {
    s1: Vec<f64>,
    s2: Vec<f64>,
}

impl Prefix {
    fn new(v: &[f64]) -> Prefix {
        let mut s1 = Vec::with_capacity(v.len() + 1);
        let mut s2 = Vec::with_capacity(v.len() + 1);
        let (mut a, mut b) = (0.0, 0.0);
        s1.push(0.0);
        s2.push(0.0);
        for &x in v {
            a += x;
            b += x * x;
            s1.push(a);
            s2.push(b);
        }
        Prefix { s1, s2 }
    }
}

impl UniformTrace<'_> {
    /// Value at model time `t` (piecewise constant).
    pub fn at(&self, t: f64) -> f64 {
        if t < 0.0 || self.values.is_empty() {
            return self.before;
        }
        let i = ((t / self.dt_s) as usize).min(self.values.len() - 1);
        self.values[i]
    }

    /// ∫₀ᵗ x dt and ∫₀ᵗ x² dt for t ≥ 0, exact for the piecewise-constant trace.
    fn integrals(&self, p: &Prefix, t: f64) -> (f64, f64) {
        let n = self.values.len();
        let t_end = n as f64 * self.dt_s;
        if t <= 0.0 {
            return (0.0, 0.0);
        }
        if t >= t_end {
            let last = self.values[n - 1];
            let extra = t - t_end;
            return (
                p.s1[n] * self.dt_s + last * extra,
                p.s2[n] * self.dt_s + last * last * extra,
            );
        }
        let i = (t / self.dt_s) as usize;
        let frac = t - i as f64 * self.dt_s;
        let v = self.values[i];
        (
            p.s1[i] * self.dt_s + v * frac,
            p.s2[i] * self.dt_s + v * v * frac,
        )
    }

    /// (∫x, ∫x²) over [a, b] in model time, including the part before switch-on.
    fn window(&self, p: &Prefix, a: f64, b: f64) -> (f64, f64) {
        let pre = (0.0f64.min(b) - a).max(0.0);
        let (a1, a2) = self.integrals(p, a.max(0.0));
        let (b1, b2) = self.integrals(p, b.max(0.0));
        (
            b1 - a1 + self.before * pre,
            b2 - a2 + self.before * self.before * pre,
        )
    }
}

/// The averaging window of sample `k`: the instrument's `window_s`, else the interval
/// since the previous sample (the first sample takes the next interval; a single sample
/// `fallback_s`).
fn sample_window(t_rec_s: &[f64], k: usize, window_s: Option<f64>, fallback_s: f64) -> f64 {
    window_s.unwrap_or_else(|| {
        if k > 0 {
            t_rec_s[k] - t_rec_s[k - 1]
        } else if t_rec_s.len() > 1 {
            t_rec_s[1] - t_rec_s[0]
        } else {
            fallback_s
        }
    })
}

/// Resample a model trace to the recording's sample instants like the instrument does.
///
/// Sample `k` at recording time `t_k` covers the model window `[t_k − w_k, t_k] − switch_on_s`
/// with `w_k = window_s` or, if `None`, the interval to the previous sample (the first sample
/// uses the next interval). `Rms`: √(mean x²); `Mean`: mean x; `Instant`: x(t_k).
pub fn resample(
    trace: &UniformTrace<'_>,
    t_rec_s: &[f64],
    switch_on_s: f64,
    window_s: Option<f64>,
    averaging: Averaging,
) -> Vec<f64> {
    let p = Prefix::new(trace.values);
    let n = t_rec_s.len();
    (0..n)
        .map(|k| {
            let t = t_rec_s[k] - switch_on_s;
            if averaging == Averaging::Instant {
                return trace.at(t);
            }
            let w = sample_window(t_rec_s, k, window_s, trace.dt_s);
            if w <= 0.5 * trace.dt_s {
                return trace.at(t - 0.5 * w);
            }
            let (s1, s2) = trace.window(&p, t - w, t);
            match averaging {
                Averaging::Rms => (s2 / w).max(0.0).sqrt(),
                _ => s1 / w,
            }
        })
        .collect()
}

/// [`resample`] of a piecewise-constant trace with intervals of any length: `values[k]` on
/// `[ends[k−1], ends[k])` from model time 0, `before` before it, the last value after the
/// end.
pub fn resample_pw(
    ends: &[f64],
    values: &[f64],
    before: f64,
    t_rec_s: &[f64],
    switch_on_s: f64,
    window_s: Option<f64>,
    averaging: Averaging,
) -> Vec<f64> {
    let m = values.len().min(ends.len());
    let mut s1 = Vec::with_capacity(m + 1);
    let mut s2 = Vec::with_capacity(m + 1);
    let (mut a, mut b, mut t0) = (0.0, 0.0, 0.0);
    s1.push(0.0);
    s2.push(0.0);
    for k in 0..m {
        let w = ends[k] - t0;
        a += values[k] * w;
        b += values[k] * values[k] * w;
        s1.push(a);
        s2.push(b);
        t0 = ends[k];
    }
    let last = if m > 0 { values[m - 1] } else { before };
    let t_end = if m > 0 { ends[m - 1] } else { 0.0 };
    // ∫₀ᵗ x and ∫₀ᵗ x² (t ≥ 0)
    let integ = |t: f64| -> (f64, f64) {
        if t <= 0.0 || m == 0 {
            return (0.0, 0.0);
        }
        if t >= t_end {
            let e = t - t_end;
            return (s1[m] + last * e, s2[m] + last * last * e);
        }
        let k = ends[..m].partition_point(|&x| x <= t);
        let start = if k == 0 { 0.0 } else { ends[k - 1] };
        let v = values[k];
        (s1[k] + v * (t - start), s2[k] + v * v * (t - start))
    };
    let at = |t: f64| -> f64 {
        if t < 0.0 || m == 0 {
            before
        } else {
            values[ends[..m].partition_point(|&x| x <= t).min(m - 1)]
        }
    };
    let n = t_rec_s.len();
    (0..n)
        .map(|k| {
            let t = t_rec_s[k] - switch_on_s;
            if averaging == Averaging::Instant {
                return at(t);
            }
            let w = window_s.unwrap_or_else(|| {
                if k > 0 {
                    t_rec_s[k] - t_rec_s[k - 1]
                } else if n > 1 {
                    t_rec_s[1] - t_rec_s[0]
                } else {
                    1e-3
                }
            });
            if w <= 1e-6 {
                return at(t);
            }
            let (a0, b0) = (t - w, t);
            let pre = (0.0f64.min(b0) - a0).max(0.0);
            let (x1, x2) = integ(b0.max(0.0));
            let (y1, y2) = integ(a0.max(0.0));
            let (i1, i2) = (x1 - y1 + before * pre, x2 - y2 + before * before * pre);
            match averaging {
                Averaging::Rms => (i2 / w).max(0.0).sqrt(),
                _ => i1 / w,
            }
        })
        .collect()
}

/// [`resample`] of a trace that is `fine` (finer intervals) on model time `[0, t_split_s)`
/// and `coarse` from `t_split_s` on: each sample's window integral is the sum of the two
/// parts, so a window that straddles the split is exact. `fine.before` is used before 0.
pub fn resample_split(
    fine: &UniformTrace<'_>,
    t_split_s: f64,
    coarse: &UniformTrace<'_>,
    t_rec_s: &[f64],
    switch_on_s: f64,
    window_s: Option<f64>,
    averaging: Averaging,
) -> Vec<f64> {
    if fine.values.is_empty() || t_split_s <= 0.0 {
        return resample(coarse, t_rec_s, switch_on_s, window_s, averaging);
    }
    let pf = Prefix::new(fine.values);
    let pc = Prefix::new(coarse.values);
    let n = t_rec_s.len();
    let both = |a: f64, b: f64| -> (f64, f64) {
        let (f1, f2) = if a < t_split_s {
            fine.window(&pf, a, b.min(t_split_s))
        } else {
            (0.0, 0.0)
        };
        let (c1, c2) = if b > t_split_s {
            let (x1, x2) = coarse.integrals(&pc, b);
            let (y1, y2) = coarse.integrals(&pc, a.max(t_split_s));
            (x1 - y1, x2 - y2)
        } else {
            (0.0, 0.0)
        };
        (f1 + c1, f2 + c2)
    };
    (0..n)
        .map(|k| {
            let t = t_rec_s[k] - switch_on_s;
            let at = |t: f64| {
                if t < t_split_s {
                    fine.at(t)
                } else {
                    coarse.at(t)
                }
            };
            if averaging == Averaging::Instant {
                return at(t);
            }
            let w = sample_window(t_rec_s, k, window_s, coarse.dt_s);
            if w <= 0.5 * fine.dt_s {
                return at(t - 0.5 * w);
            }
            let (s1, s2) = both(t - w, t);
            match averaging {
                Averaging::Rms => (s2 / w).max(0.0).sqrt(),
                _ => s1 / w,
            }
        })
        .collect()
}

/// First recording time where `x` rises above `fraction` of its maximum (a coarse onset).
pub fn threshold_onset(t_s: &[f64], x: &[f64], fraction: f64) -> Option<f64> {
    let max = x.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if max.is_nan() || max <= 0.0 {
        return None;
    }
    x.iter()
        .position(|&v| v > fraction * max)
        .map(|k| if k > 0 { t_s[k - 1] } else { t_s[0] })
}

/// Estimate the switch-on time (recording clock) by least squares between the recording and
/// the resampled model over candidate offsets: a coarse grid of `step_s` in
/// `[lo_s, hi_s]`, then golden-section refinement around the best point. `sse(offset)` is
/// the caller's misfit. Returns (offset, sse).
pub fn estimate_offset(sse: impl Fn(f64) -> f64, lo_s: f64, hi_s: f64, step_s: f64) -> (f64, f64) {
    let n = (((hi_s - lo_s) / step_s).ceil() as usize).max(1);
    let mut best = (lo_s, f64::INFINITY);
    for i in 0..=n {
        let t = lo_s + (hi_s - lo_s) * i as f64 / n as f64;
        let e = sse(t);
        if e < best.1 {
            best = (t, e);
        }
    }
    // golden-section on [best - step, best + step]
    let (mut a, mut b) = (best.0 - step_s, best.0 + step_s);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (sse(c), sse(d));
    for _ in 0..25 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = sse(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = sse(d);
        }
    }
    let (t, e) = if fc < fd { (c, fc) } else { (d, fd) };
    if e < best.1 { (t, e) } else { best }
}

/// Lag (in samples) that maximises the cross-correlation of `a` and `b` shifted by the lag
/// (`b[k + lag] ≈ a[k]`), searched over `-max_lag..=max_lag`. Means are removed first.
pub fn xcorr_lag(a: &[f64], b: &[f64], max_lag: usize) -> isize {
    let ma = mean(a);
    let mb = mean(b);
    let mut best = (0isize, f64::NEG_INFINITY);
    let m = max_lag as isize;
    for lag in -m..=m {
        let mut s = 0.0;
        for (k, &x) in a.iter().enumerate() {
            let j = k as isize + lag;
            if j >= 0 && (j as usize) < b.len() {
                s += (x - ma) * (b[j as usize] - mb);
            }
        }
        if s > best.1 {
            best = (lag, s);
        }
    }
    best.0
}

/// Arithmetic mean (0 for an empty slice).
pub fn mean(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        x.iter().sum::<f64>() / x.len() as f64
    }
}

/// Root mean square (0 for an empty slice).
pub fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
    }
}

/// Median (0 for an empty slice).
pub fn median(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Median absolute deviation from the median.
pub fn mad(x: &[f64]) -> f64 {
    let m = median(x);
    median(&x.iter().map(|v| (v - m).abs()).collect::<Vec<_>>())
}

/// White-noise standard deviation of `x` from its second differences, robustly:
/// `σ = MAD(Δ²x) / 0.6745 / √6` (Δ²x of white noise has variance 6σ², and the MAD of a
/// normal variable is 0.6745 σ). Smooth signal content (trends, slow oscillations) and a
/// few transient samples barely affect it.
pub fn noise_sigma(x: &[f64]) -> f64 {
    if x.len() < 4 {
        return 0.0;
    }
    let d2: Vec<f64> = x.windows(3).map(|w| w[2] - 2.0 * w[1] + w[0]).collect();
    mad(&d2) / 0.6745 / 6f64.sqrt()
}

/// A time window `[t0_s, t1_s]` of the recording with sample indices `[i0, i1)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Window {
    /// Start, recording time, s.
    pub t0_s: f64,
    /// End, recording time, s.
    pub t1_s: f64,
    /// First sample index.
    pub i0: usize,
    /// One past the last sample index.
    pub i1: usize,
}

impl Window {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.i1 - self.i0
    }
    /// True if the window holds no sample.
    pub fn is_empty(&self) -> bool {
        self.i1 <= self.i0
    }
    /// Overlap in samples with another window.
    pub fn overlap(&self, o: &Window) -> usize {
        self.i1.min(o.i1).saturating_sub(self.i0.max(o.i0))
    }
}

/// Windows where the residual is larger than the noise.
///
/// The residual is smoothed as a centred moving mean square over `half` samples either side
/// (`half` = the number of samples in `smooth_s`, at least 1). A sample is flagged when that
/// mean square exceeds `σ²·(1 + z·√(2/m))` (the mean square of `m` normal samples has
/// relative standard deviation √(2/m)) and also `(k_sigma·σ)²`. Flagged runs closer than
/// `merge_s` are merged; runs with fewer than `min_samples` are dropped.
pub fn excess_windows(
    t_s: &[f64],
    r: &[f64],
    sigma: f64,
    smooth_s: f64,
    merge_s: f64,
    min_samples: usize,
) -> Vec<Window> {
    let n = r.len();
    if n == 0 {
        return vec![];
    }
    let dt = (t_s[n - 1] - t_s[0]) / (n.max(2) - 1) as f64;
    let half = ((smooth_s / dt / 2.0).round() as usize).max(1);
    let sig2 = (sigma * sigma).max(1e-300);
    let z = 4.0;
    let k_sigma: f64 = 1.5;
    let mut pre = vec![0.0; n + 1];
    for k in 0..n {
        pre[k + 1] = pre[k] + r[k] * r[k];
    }
    let flag: Vec<bool> = (0..n)
        .map(|k| {
            let a = k.saturating_sub(half);
            let b = (k + half + 1).min(n);
            let m = (b - a) as f64;
            let ms = (pre[b] - pre[a]) / m;
            ms > sig2 * (1.0 + z * (2.0 / m).sqrt()) && ms > k_sigma * k_sigma * sig2
        })
        .collect();
    let mut out: Vec<Window> = Vec::new();
    let mut k = 0;
    while k < n {
        if !flag[k] {
            k += 1;
            continue;
        }
        let i0 = k;
        while k < n && flag[k] {
            k += 1;
        }
        let w = Window {
            t0_s: t_s[i0],
            t1_s: t_s[k - 1],
            i0,
            i1: k,
        };
        if let Some(last) = out.last_mut()
            && w.t0_s - last.t1_s <= merge_s
        {
            last.t1_s = w.t1_s;
            last.i1 = w.i1;
            continue;
        }
        out.push(w);
    }
    out.retain(|w| w.len() >= min_samples);
    out
}

/// Change points in the mean of `x` by binary segmentation: split where the two-segment
/// least-squares cost drops by more than `penalty` (in units of `σ²`), recursively, segments
/// at least `min_len` long. Returns sorted split indices.
pub fn change_points(x: &[f64], sigma: f64, penalty: f64, min_len: usize) -> Vec<usize> {
    fn rec(x: &[f64], off: usize, s2: f64, pen: f64, min_len: usize, out: &mut Vec<usize>) {
        let n = x.len();
        if n < 2 * min_len.max(1) {
            return;
        }
        let total: f64 = x.iter().sum();
        let tot2: f64 = x.iter().map(|v| v * v).sum();
        let cost0 = tot2 - total * total / n as f64;
        let mut best = (0usize, cost0);
        let mut s = 0.0;
        let mut s_2 = 0.0;
        for k in 1..n {
            s += x[k - 1];
            s_2 += x[k - 1] * x[k - 1];
            if k < min_len || n - k < min_len {
                continue;
            }
            let c1 = s_2 - s * s / k as f64;
            let r = total - s;
            let c2 = (tot2 - s_2) - r * r / (n - k) as f64;
            if c1 + c2 < best.1 {
                best = (k, c1 + c2);
            }
        }
        if best.0 > 0 && (cost0 - best.1) / s2 > pen {
            rec(&x[..best.0], off, s2, pen, min_len, out);
            out.push(off + best.0);
            rec(&x[best.0..], off + best.0, s2, pen, min_len, out);
        }
    }
    let mut out = Vec::new();
    rec(
        x,
        0,
        (sigma * sigma).max(1e-300),
        penalty,
        min_len,
        &mut out,
    );
    out
}

/// The character of a residual no model effect explains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Character {
    /// `periodic`, `step`, `drift`, `offset` or `irregular`.
    pub kind: &'static str,
    /// Dominant frequency for `periodic`, Hz.
    pub freq_hz: Option<f64>,
    /// Fraction of the window's residual variance the kind explains (0…1).
    pub explained: f64,
    /// RMS of the residual in the window.
    pub rms: f64,
}

/// Fit `x ≈ a·cos(2πft) + b·sin(2πft) + c` by linear least squares; returns the residual SSE.
fn sinusoid_sse(t: &[f64], x: &[f64], f: f64) -> f64 {
    use nalgebra::{DMatrix, DVector};
    let n = x.len();
    let a = DMatrix::from_fn(n, 3, |i, j| {
        let w = 2.0 * std::f64::consts::PI * f * t[i];
        match j {
            0 => w.cos(),
            1 => w.sin(),
            _ => 1.0,
        }
    });
    let y = DVector::from_column_slice(x);
    let svd = a.clone().svd(true, true);
    match svd.solve(&y, 1e-12) {
        Ok(c) => (y - a * c).norm_squared(),
        Err(_) => f64::INFINITY,
    }
}

/// Dominant frequency of `x` (uniformly sampled at `dt_s`) from the periodogram of the
/// detrended, Hann-windowed, 8× zero-padded signal, refined by a sinusoid least-squares fit
/// around the peak. Ignores DC and frequencies whose period exceeds half the record.
pub fn dominant_frequency(t_s: &[f64], x: &[f64]) -> Option<f64> {
    let n = x.len();
    if n < 8 {
        return None;
    }
    let dur = t_s[n - 1] - t_s[0];
    let dt = dur / (n - 1) as f64;
    let (a, b) = linear_fit(t_s, x);
    let nfft = (n * 8).next_power_of_two();
    let mut buf: Vec<Complex<f64>> = (0..nfft)
        .map(|i| {
            if i < n {
                let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos();
                Complex::new((x[i] - a - b * t_s[i]) * w, 0.0)
            } else {
                Complex::new(0.0, 0.0)
            }
        })
        .collect();
    FftPlanner::new().plan_fft_forward(nfft).process(&mut buf);
    let df = 1.0 / (nfft as f64 * dt);
    let f_min = 2.0 / dur;
    let mut best = (0usize, 0.0);
    for (k, c) in buf.iter().enumerate().take(nfft / 2).skip(1) {
        let f = k as f64 * df;
        if f < f_min {
            continue;
        }
        let p = c.norm_sqr();
        if p > best.1 {
            best = (k, p);
        }
    }
    if best.0 == 0 {
        return None;
    }
    // refine: golden section of the sinusoid SSE over ±1 bin
    let f0 = best.0 as f64 * df;
    let (mut lo, mut hi) = (f0 - df, f0 + df);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = hi - g * (hi - lo);
    let mut d = lo + g * (hi - lo);
    let (mut fc, mut fd) = (sinusoid_sse(t_s, x, c), sinusoid_sse(t_s, x, d));
    for _ in 0..30 {
        if fc < fd {
            hi = d;
            d = c;
            fd = fc;
            c = hi - g * (hi - lo);
            fc = sinusoid_sse(t_s, x, c);
        } else {
            lo = c;
            c = d;
            fc = fd;
            d = lo + g * (hi - lo);
            fd = sinusoid_sse(t_s, x, d);
        }
    }
    Some(0.5 * (lo + hi))
}

/// Least-squares line `x ≈ a + b·t`; returns (a, b).
pub fn linear_fit(t: &[f64], x: &[f64]) -> (f64, f64) {
    let n = t.len() as f64;
    let mt = mean(t);
    let mx = mean(x);
    let stt: f64 = t.iter().map(|v| (v - mt) * (v - mt)).sum();
    if n < 2.0 || stt <= 0.0 {
        return (mx, 0.0);
    }
    let stx: f64 = t.iter().zip(x).map(|(a, b)| (a - mt) * (b - mx)).sum();
    let b = stx / stt;
    (mx - b * mt, b)
}

/// Characterise a residual `x` at times `t_s` with white-noise level `sigma`: compare how
/// much of its energy (about zero) a constant offset, a linear drift, a single step and a
/// sinusoid (plus offset) explain, and name the simplest that explains most. A sinusoid
/// needs ≥ 1.5 periods in the window; a step must beat the drift by a clear margin.
pub fn characterise(t_s: &[f64], x: &[f64], sigma: f64) -> Character {
    let n = x.len();
    let e0: f64 = x.iter().map(|v| v * v).sum::<f64>().max(1e-300);
    let r = rms(x);
    let noise = sigma * sigma * n as f64;
    let frac = |sse: f64| ((e0 - sse) / (e0 - noise.min(0.9 * e0))).clamp(0.0, 1.0);
    if n < 4 {
        return Character {
            kind: "irregular",
            freq_hz: None,
            explained: 0.0,
            rms: r,
        };
    }
    let m = mean(x);
    let sse_off: f64 = x.iter().map(|v| (v - m) * (v - m)).sum();
    let (a, b) = linear_fit(t_s, x);
    let sse_drift: f64 = t_s
        .iter()
        .zip(x)
        .map(|(t, v)| (v - a - b * t).powi(2))
        .sum();
    let cps = change_points(x, sigma.max(1e-9), 0.0, 2);
    let sse_step = {
        // best single split
        let mut best = f64::INFINITY;
        let mut s = 0.0;
        let mut s2 = 0.0;
        let tot: f64 = x.iter().sum();
        let tot2: f64 = x.iter().map(|v| v * v).sum();
        for k in 2..n.saturating_sub(1) {
            s += x[k - 1];
            s2 += x[k - 1] * x[k - 1];
            if k == 1 {
                continue;
            }
            let c1 = s2 - s * s / k as f64;
            let rr = tot - s;
            let c2 = (tot2 - s2) - rr * rr / (n - k) as f64;
            best = best.min(c1 + c2);
        }
        let _ = cps;
        best
    };
    let dur = t_s[n - 1] - t_s[0];
    let (f, sse_sin) = match dominant_frequency(t_s, x) {
        Some(f) if f * dur >= 1.5 => (Some(f), sinusoid_sse(t_s, x, f)),
        _ => (None, f64::INFINITY),
    };
    let cands = [
        ("offset", frac(sse_off), None),
        ("drift", frac(sse_drift), None),
        ("step", frac(sse_step), None),
        ("periodic", frac(sse_sin), f),
    ];
    // prefer the simplest kind within 0.1 of the best
    let best = cands.iter().map(|c| c.1).fold(0.0, f64::max);
    let mut pick = cands
        .iter()
        .find(|c| c.1 >= best - 0.1 && c.1 > 0.5)
        .copied();
    // a step must clearly beat a drift (a ramp also splits well)
    if let Some(p) = pick
        && p.0 == "drift"
        && frac(sse_step) > frac(sse_drift) + 0.05
    {
        pick = Some(cands[2]);
    }
    if let Some(p) = pick
        && p.0 == "periodic"
        && f.is_none()
    {
        pick = None;
    }
    match pick {
        Some((kind, e, fr)) => Character {
            kind,
            freq_hz: fr,
            explained: e,
            rms: r,
        },
        None => Character {
            kind: "irregular",
            freq_hz: None,
            explained: 0.0,
            rms: r,
        },
    }
}

#[cfg(test)]
mod tests;
