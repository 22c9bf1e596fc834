//! Comparing explanations honestly: a noise model that respects the autocorrelation of a
//! residual time series, the Laplace approximation of each model's evidence, and a
//! cross-validation on held-out contiguous time blocks.
//!
//! # Noise model
//! Residuals of a start-up recording are autocorrelated (instrument averaging, model
//! discrepancy that varies smoothly). Each channel's weighted residual is modelled as an
//! AR(1) process with lag-1 coefficient ρ and innovation variance s²; both are estimated
//! from the residual of the *reference* model — the best-fitting one of those compared — and
//! then used for every model, so that all likelihoods are of the same noise model.
//! Prewhitening `e_k = (r_k − ρ r_{k−1}) / (s √(1 − ρ²))` (and the same on the Jacobian)
//! turns the likelihood into a sum of independent squares: a smooth misfit `d` over `m`
//! samples then counts `m·d²·(1 − ρ)/(1 + ρ)`, i.e. over the effective sample size
//! `m (1 − ρ)/(1 + ρ)`, not over `m`. `s²` is floored at 1: the noise is never taken to be
//! smaller than the measured noise and model floor that weighted the residuals.
//!
//! # Evidence
//! `Z = ∫ L(θ) π(θ) dθ` by the Laplace approximation at the MAP estimate θ̂, with the
//! Gauss–Newton Hessian `A = J̃ᵀJ̃ + P` (J̃ the prewhitened Jacobian in the fit coordinates g,
//! P the prior precisions; a uniform prior of width W enters P as 12/W², its variance):
//! ```text
//! −2 ln Z = χ̃²(θ̂) + Σ_gauss [z_j² + ln(2π σ_j²)] + Σ_uniform 2 ln W_j − k ln 2π + ln det A
//! ```
//! up to a constant common to every model of the same data. `2 ln B₁₀ = (−2 ln Z₀) −
//! (−2 ln Z₁)` is the log Bayes factor of model 1 over model 0 on the scale of Kass &
//! Raftery (1995): > 6 strong, > 10 very strong evidence. It is the quantity the BIC
//! approximates, with the actual prior widths and posterior curvature instead of `k ln n`.
//!
//! # Held-out blocks
//! The recording is cut into contiguous time blocks (≥ 1 s). For each block the model is
//! refitted without it by one Gauss–Newton step from θ̂ (the leave-block-out estimate to
//! first order) and predicts the held-out block; the score is the sum over blocks of the
//! held-out data's −2 log predictive density (the prewhitened prediction error weighted by
//! the predictive covariance, which is wide where only the held-out block determined a
//! parameter). Interleaved odd/even samples of a smooth signal are near copies of each
//! other and would not test anything.

use nalgebra::{DMatrix, DVector};

use super::fit::{FitResult, Param, PriorG};

/// What each residual row is: its channel, time and noise segment.
#[derive(Debug, Clone, Default)]
pub struct Rows {
    /// Channel index of each row (rows of one channel are consecutive and in time order).
    pub channel: Vec<usize>,
    /// Recording time of each row, s.
    pub t_s: Vec<f64>,
    /// Number of channels.
    pub n_channels: usize,
    /// Noise segment of each row: a channel in one stretch of the start-up (the residual's
    /// level and correlation differ between the run-up and steady running).
    pub segment: Vec<usize>,
    /// Channel of each segment.
    pub segment_channel: Vec<usize>,
}

impl Rows {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.channel.len()
    }
    /// True if there are no rows.
    pub fn is_empty(&self) -> bool {
        self.channel.is_empty()
    }

    /// Cut every channel into noise segments at the given times (ascending): rows before
    /// the first bound, between bounds, after the last.
    pub fn set_segments(&mut self, bounds_s: &[f64]) {
        let per = bounds_s.len() + 1;
        self.segment = self
            .channel
            .iter()
            .zip(&self.t_s)
            .map(|(&c, &t)| c * per + bounds_s.partition_point(|&b| b <= t))
            .collect();
        self.segment_channel = (0..self.n_channels * per).map(|s| s / per).collect();
    }

    /// One segment per channel.
    pub fn whole_channels(&mut self) {
        self.segment = self.channel.clone();
        self.segment_channel = (0..self.n_channels).collect();
    }
}

/// Fewest rows a noise segment needs for its own estimate (else its channel's is used).
const MIN_SEGMENT_ROWS: usize = 20;

/// The AR(1) noise model of each noise segment (see [`Rows::segment`]).
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseModel {
    /// Lag-1 autocorrelation per segment, in [0, 0.98].
    pub rho: Vec<f64>,
    /// Innovation variance per segment (≥ 1, in units of the weighting σ²).
    pub s2: Vec<f64>,
}

impl NoiseModel {
    /// White noise at the weighting σ (ρ = 0, s² = 1).
    pub fn white(n_segments: usize) -> NoiseModel {
        NoiseModel {
            rho: vec![0.0; n_segments],
            s2: vec![1.0; n_segments],
        }
    }

    /// Estimate ρ and s² per segment from the residual of a reference model; a segment with
    /// fewer than 20 rows takes its channel's estimate.
    pub fn estimate(r: &[f64], rows: &Rows) -> NoiseModel {
        let ns = rows.segment_channel.len();
        let nc = rows.n_channels;
        // lag-1 sums per segment and per channel
        let (mut s00, mut s01, mut n) = (vec![0.0; ns], vec![0.0; ns], vec![0usize; ns]);
        let (mut c00, mut c01) = (vec![0.0; nc], vec![0.0; nc]);
        for k in 0..r.len() {
            let (g, c) = (rows.segment[k], rows.channel[k]);
            s00[g] += r[k] * r[k];
            c00[c] += r[k] * r[k];
            n[g] += 1;
            if k > 0 && rows.channel[k - 1] == c {
                s01[g] += r[k] * r[k - 1];
                c01[c] += r[k] * r[k - 1];
            }
        }
        let ratio = |a: f64, b: f64| {
            if b > 0.0 {
                (a / b).clamp(0.0, 0.98)
            } else {
                0.0
            }
        };
        let rho_c: Vec<f64> = (0..nc).map(|c| ratio(c01[c], c00[c])).collect();
        let rho: Vec<f64> = (0..ns)
            .map(|g| {
                if n[g] >= MIN_SEGMENT_ROWS {
                    ratio(s01[g], s00[g])
                } else {
                    rho_c[rows.segment_channel[g]]
                }
            })
            .collect();
        let mut m = NoiseModel {
            rho,
            s2: vec![1.0; ns],
        };
        let e = m.whiten(r, rows);
        let (mut ee, mut ec, mut nch) = (vec![0.0; ns], vec![0.0; nc], vec![0usize; nc]);
        for k in 0..e.len() {
            ee[rows.segment[k]] += e[k] * e[k];
            ec[rows.channel[k]] += e[k] * e[k];
            nch[rows.channel[k]] += 1;
        }
        for g in 0..ns {
            let c = rows.segment_channel[g];
            let v = if n[g] >= MIN_SEGMENT_ROWS {
                ee[g] / n[g] as f64
            } else if nch[c] > 0 {
                ec[c] / nch[c] as f64
            } else {
                1.0
            };
            m.s2[g] = v.max(1.0);
        }
        m
    }

    fn coeffs(&self, rows: &Rows, k: usize) -> (f64, f64) {
        let c = rows.channel[k];
        let g = rows.segment[k];
        let first = k == 0 || rows.channel[k - 1] != c;
        let s = self.s2[g].sqrt();
        if first {
            (1.0 / s, 0.0)
        } else {
            let rho = self.rho[g];
            let d = s * (1.0 - rho * rho).sqrt();
            (1.0 / d, rho / d)
        }
    }

    /// Prewhitened residuals.
    pub fn whiten(&self, r: &[f64], rows: &Rows) -> Vec<f64> {
        (0..r.len())
            .map(|k| {
                let (a, b) = self.coeffs(rows, k);
                a * r[k] - if b != 0.0 { b * r[k - 1] } else { 0.0 }
            })
            .collect()
    }

    /// Prewhitened Jacobian (row operation of [`NoiseModel::whiten`]).
    pub fn whiten_mat(&self, j: &DMatrix<f64>, rows: &Rows) -> DMatrix<f64> {
        let mut out = j.clone();
        for k in 0..j.nrows() {
            let (a, b) = self.coeffs(rows, k);
            for c in 0..j.ncols() {
                out[(k, c)] = a * j[(k, c)] - if b != 0.0 { b * j[(k - 1, c)] } else { 0.0 };
            }
        }
        out
    }

    /// Effective number of independent samples, Σ_rows (1 − ρ)/(1 + ρ).
    pub fn n_eff(&self, rows: &Rows) -> f64 {
        rows.segment
            .iter()
            .map(|&g| (1.0 - self.rho[g]) / (1.0 + self.rho[g]))
            .sum()
    }
}

/// The score of one fitted model under a noise model.
#[derive(Debug, Clone)]
pub struct Score {
    /// Prewhitened data χ².
    pub chi2: f64,
    /// Σ z² of the Gaussian priors.
    pub prior_chi2: f64,
    /// −2 ln (evidence), up to a constant shared by all models of the same data.
    pub m2lnz: f64,
    /// Cross-validation: Σ of the prewhitened χ² of each held-out block.
    pub cv: f64,
    /// Posterior covariance in the fit coordinates g.
    pub cov_g: DMatrix<f64>,
    /// Per recorded channel (in the order of [`super::ctx::Ctx::chans`]): Σ ((recorded −
    /// model) / measured noise σ)² over its samples and their number (empty until set:
    /// [`super::explain::score_all`]) — the misfit against the instrument's noise alone,
    /// without the model floor and discrepancy widening of the weights.
    pub noise_chi2: Vec<(f64, usize)>,
}

impl Score {
    /// Posterior σ of parameter `j` in physical units (delta method).
    pub fn sigma_phys(&self, params: &[Param], values: &[f64], j: usize) -> f64 {
        let sg = self.cov_g[(j, j)].max(0.0).sqrt();
        match params[j].transform {
            super::fit::Transform::Linear => sg,
            super::fit::Transform::Log => sg * values[j].abs(),
        }
    }

    /// Posterior σ of parameter `j` in its fit coordinate.
    pub fn sigma_g(&self, j: usize) -> f64 {
        self.cov_g[(j, j)].max(0.0).sqrt()
    }

    /// Posterior correlation of parameters `a` and `b`.
    pub fn correlation(&self, a: usize, b: usize) -> f64 {
        let d = (self.cov_g[(a, a)] * self.cov_g[(b, b)]).sqrt();
        if d > 0.0 { self.cov_g[(a, b)] / d } else { 0.0 }
    }
}

/// Contiguous blocks of rows by time: every `block_s` seconds from `t0_s`, at least
/// `min_rows_per_channel` rows of the densest channel per block.
pub fn time_blocks(rows: &Rows, t0_s: f64, block_s: f64) -> Vec<Vec<usize>> {
    if rows.is_empty() || block_s <= 0.0 {
        return vec![];
    }
    let t_end = rows.t_s.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let nb = (((t_end - t0_s) / block_s).ceil().max(1.0)) as usize;
    let mut blocks = vec![Vec::new(); nb];
    for (k, &t) in rows.t_s.iter().enumerate() {
        if t < t0_s {
            continue;
        }
        let b = (((t - t0_s) / block_s) as usize).min(nb - 1);
        blocks[b].push(k);
    }
    blocks.retain(|b| !b.is_empty());
    blocks
}

/// Score a fit: prewhitened χ², Laplace evidence, posterior covariance, block CV.
pub fn score(
    fit: &FitResult,
    params: &[Param],
    rows: &Rows,
    noise: &NoiseModel,
    blocks: &[Vec<usize>],
) -> Score {
    let k = params.len();
    let e = noise.whiten(&fit.residuals, rows);
    let jw = noise.whiten_mat(&fit.jac_g, rows);
    let chi2: f64 = e.iter().map(|v| v * v).sum();
    let mut prior_chi2 = 0.0;
    let mut occam = 0.0;
    let mut p_diag = DVector::zeros(k);
    let mut prior_grad = DVector::zeros(k);
    for (j, (s, &v)) in params.iter().zip(&fit.params).enumerate() {
        p_diag[j] = s.prior_precision();
        match s.prior {
            PriorG::Gauss { sigma, .. } => {
                let z = s.prior_z(v).unwrap_or(0.0);
                prior_chi2 += z * z;
                occam += (2.0 * std::f64::consts::PI * sigma * sigma).ln();
                prior_grad[j] = z / sigma;
            }
            PriorG::Uniform => occam += 2.0 * s.g_width().max(1e-300).ln(),
        }
    }
    let jtj = jw.transpose() * &jw;
    let a = &jtj + DMatrix::from_diagonal(&p_diag);
    let (log_det, cov_g) = match a.clone().cholesky() {
        Some(ch) => {
            let ld: f64 = ch.l().diagonal().iter().map(|d| 2.0 * d.ln()).sum();
            (ld, ch.inverse())
        }
        None => (f64::INFINITY, DMatrix::from_element(k, k, f64::NAN)),
    };
    let m2lnz = chi2 + prior_chi2 + occam - k as f64 * (2.0 * std::f64::consts::PI).ln() + log_det;
    // leave-block-out: the training fit by one Gauss–Newton step from θ̂, and the held-out
    // block's log predictive density of the linear-Gaussian model,
    //   −2 ln p(e_b | rest) = r_pᵀ S⁻¹ r_p + ln det S,   S = I + J_b A_t⁻¹ J_bᵀ,
    // by Woodbury (S⁻¹ = I − J_b A⁻¹ J_bᵀ) and the determinant lemma (det S = det A/det A_t):
    // a parameter that only the held-out block determines widens the prediction instead of
    // extrapolating it
    let ev = DVector::from_vec(e.clone());
    let grad_all = jw.transpose() * &ev + &prior_grad;
    let mut cv = 0.0;
    for b in blocks {
        let jb = DMatrix::from_fn(b.len(), k, |i, c| jw[(b[i], c)]);
        let eb = DVector::from_iterator(b.len(), b.iter().map(|&i| e[i]));
        let a_train = &a - jb.transpose() * &jb;
        let g_train = &grad_all - jb.transpose() * &eb;
        let Some(ch) = a_train.cholesky() else {
            cv += eb.norm_squared();
            continue;
        };
        let ld_train: f64 = ch.l().diagonal().iter().map(|d| 2.0 * d.ln()).sum();
        let delta = -ch.solve(&g_train);
        let pred = &eb + &jb * &delta;
        let u = jb.transpose() * &pred;
        let q = pred.norm_squared() - (u.transpose() * &cov_g * &u)[(0, 0)];
        cv += q + (log_det - ld_train);
    }
    Score {
        chi2,
        prior_chi2,
        m2lnz,
        cv,
        cov_g,
        noise_chi2: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows1(n: usize, dt: f64) -> Rows {
        let mut r = Rows {
            channel: vec![0; n],
            t_s: (0..n).map(|k| k as f64 * dt).collect(),
            n_channels: 1,
            ..Rows::default()
        };
        r.whole_channels();
        r
    }

    /// An AR(1) series with ρ = 0.7 gives ρ̂ ≈ 0.7 and, prewhitened, unit variance.
    #[test]
    fn ar1_is_estimated_and_whitened() {
        let n = 20000;
        let mut g = super::super::generate::Gauss::new(5);
        let rho = 0.7f64;
        let mut r = vec![0.0; n];
        for k in 1..n {
            r[k] = rho * r[k - 1] + (1.0 - rho * rho).sqrt() * 2.0 * g.sample();
        }
        let rows = rows1(n, 0.02);
        let m = NoiseModel::estimate(&r, &rows);
        // SE of ρ̂ ≈ √((1 − ρ²)/n) = 0.005
        assert!((m.rho[0] - rho).abs() < 0.02, "{:?}", m.rho);
        // marginal variance 4: innovation variance in weighting units ≈ 4
        assert!((m.s2[0] - 4.0).abs() < 0.2, "{:?}", m.s2);
        let e = m.whiten(&r, &rows);
        let var = e.iter().map(|v| v * v).sum::<f64>() / n as f64;
        assert!((var - 1.0).abs() < 0.05, "{var}");
        // effective sample size (1 − ρ)/(1 + ρ) of n
        assert!((m.n_eff(&rows) / (n as f64 * 0.3 / 1.7) - 1.0).abs() < 0.1);
    }

    /// The evidence prefers a true extra parameter and penalises a useless one; the
    /// held-out blocks agree.
    #[test]
    fn evidence_and_cv_tell_a_real_parameter_from_a_useless_one() {
        let n = 400;
        let rows = rows1(n, 0.05);
        let t = rows.t_s.clone();
        let mut g = super::super::generate::Gauss::new(9);
        let y: Vec<f64> = t.iter().map(|t| 1.0 + 0.5 * t + g.sample()).collect();
        let line = |p: &[f64]| -> Option<Vec<f64>> {
            Some(t.iter().zip(&y).map(|(t, y)| p[0] + p[1] * t - y).collect())
        };
        let flat = |p: &[f64]| -> Option<Vec<f64>> { Some(y.iter().map(|y| p[0] - y).collect()) };
        let useless = |p: &[f64]| -> Option<Vec<f64>> {
            Some(
                t.iter()
                    .zip(&y)
                    .map(|(t, y)| p[0] + p[1] * t + p[2] * (t * 37.0).sin() * 1e-3 - y)
                    .collect(),
            )
        };
        let pa = vec![Param::uniform("a", -10.0, 10.0, 0.0)];
        let pb = vec![pa[0].clone(), Param::uniform("b", -5.0, 5.0, 0.0)];
        let pc = vec![
            pb[0].clone(),
            pb[1].clone(),
            Param::uniform("c", -5.0, 5.0, 0.0),
        ];
        let fa = super::super::fit::fit_map(&flat, &pa, 200).unwrap();
        let fb = super::super::fit::fit_map(&line, &pb, 200).unwrap();
        let fc = super::super::fit::fit_map(&useless, &pc, 300).unwrap();
        let noise = NoiseModel::estimate(&fb.residuals, &rows);
        let blocks = time_blocks(&rows, 0.0, 2.0);
        assert_eq!(blocks.len(), 10);
        let sa = score(&fa, &pa, &rows, &noise, &blocks);
        let sb = score(&fb, &pb, &rows, &noise, &blocks);
        let sc = score(&fc, &pc, &rows, &noise, &blocks);
        assert!(sa.m2lnz - sb.m2lnz > 10.0, "{} {}", sa.m2lnz, sb.m2lnz);
        assert!(sc.m2lnz > sb.m2lnz, "useless parameter must cost evidence");
        assert!(sa.cv > sb.cv, "held-out: {} {}", sa.cv, sb.cv);
        // the slope's posterior σ: 1/√(Σ(t − t̄)²) for unit noise
        let tm = t.iter().sum::<f64>() / n as f64;
        let want = 1.0 / t.iter().map(|t| (t - tm).powi(2)).sum::<f64>().sqrt();
        assert!(
            (sb.sigma_g(1) / want - 1.0).abs() < 0.1,
            "{} {want}",
            sb.sigma_g(1)
        );
    }
}
