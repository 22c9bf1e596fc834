//! Bounded maximum a posteriori (MAP) least squares on a model closure.
//!
//! The closure maps a parameter vector (physical units) to the data residuals, already
//! weighted (divided by each sample's σ). Every parameter lives in a *fit coordinate*
//! `g` — `ln θ` for positive quantities that span a range of scales, `θ` otherwise — and
//! has either a Gaussian prior `g ~ N(μ, σ²)` or a uniform one over its bounds. The Gaussian
//! priors are appended as extra residuals `(g − μ)/σ`, so Levenberg–Marquardt minimises
//! `χ²_data + Σ z²`: the MAP estimate.
//!
//! Levenberg–Marquardt works on unbounded internal variables `u`, mapped to each
//! parameter's `[g(lo), g(hi)]` by the logistic function, so every evaluated vector respects
//! the physical bounds. Its Jacobian is by forward differences in `u`, one simulation per
//! column, computed in parallel (rayon). Each evaluation is a whole simulated start, so the
//! loop is written for that cost: a hard limit on iterations, Broyden rank-one updates of
//! the Jacobian between fresh ones (every third accepted step), Nielsen's damping update,
//! and convergence when a step from a fresh Jacobian gains less than a fixed amount of χ²
//! (0.05 — far below any evidence threshold), not a relative tolerance that a χ² of 10⁴
//! would never meet. At the optimum the Jacobian is taken once more in the fit coordinate
//! `g`, for the posterior covariance and the evidence (see [`super::evidence`]).

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// How a parameter maps to its fit coordinate `g`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transform {
    /// `g = θ`.
    Linear,
    /// `g = ln θ` (θ > 0).
    Log,
}

/// The prior of a parameter in its fit coordinate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PriorG {
    /// `g ~ N(mu, sigma²)`.
    Gauss {
        /// Mean of g.
        mu: f64,
        /// Standard deviation of g.
        sigma: f64,
    },
    /// Uniform over `[g(lo), g(hi)]`.
    Uniform,
}

/// A parameter to fit: name, bounds, start (physical units), coordinate and prior.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    /// Name as reported (e.g. `tau_s`).
    pub name: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Starting value, inside the bounds.
    pub start: f64,
    /// Fit coordinate.
    pub transform: Transform,
    /// Prior.
    pub prior: PriorG,
}

impl Param {
    /// A parameter with a uniform prior over its bounds; log coordinate when the bounds are
    /// positive and span a decade or more.
    pub fn uniform(name: &str, lo: f64, hi: f64, start: f64) -> Param {
        let transform = if lo > 0.0 && hi / lo >= 10.0 {
            Transform::Log
        } else {
            Transform::Linear
        };
        Param {
            name: name.to_string(),
            lo,
            hi,
            start,
            transform,
            prior: PriorG::Uniform,
        }
    }

    /// Fit coordinate of a physical value.
    pub fn g(&self, p: f64) -> f64 {
        match self.transform {
            Transform::Linear => p,
            Transform::Log => p.max(1e-300).ln(),
        }
    }

    /// Physical value of a fit coordinate.
    pub fn p(&self, g: f64) -> f64 {
        match self.transform {
            Transform::Linear => g,
            Transform::Log => g.exp(),
        }
    }

    /// `[g(lo), g(hi)]`.
    pub fn g_bounds(&self) -> (f64, f64) {
        (self.g(self.lo), self.g(self.hi))
    }

    /// Width of the bounds in the fit coordinate.
    pub fn g_width(&self) -> f64 {
        let (a, b) = self.g_bounds();
        b - a
    }

    /// `(g(p) − μ)/σ` for a Gaussian prior.
    pub fn prior_z(&self, p: f64) -> Option<f64> {
        match self.prior {
            PriorG::Gauss { mu, sigma } => Some((self.g(p) - mu) / sigma),
            PriorG::Uniform => None,
        }
    }

    /// Precision (1/variance) of the prior in g; a uniform prior counts with the variance of
    /// a uniform distribution, W²/12.
    pub fn prior_precision(&self) -> f64 {
        match self.prior {
            PriorG::Gauss { sigma, .. } => 1.0 / (sigma * sigma),
            PriorG::Uniform => 12.0 / self.g_width().powi(2).max(1e-300),
        }
    }

    /// Finite-difference step in g for the Jacobian at the optimum: 2 % of the prior σ, or
    /// 0.5 % of the bounds' width for a uniform prior.
    fn step_g(&self) -> f64 {
        match self.prior {
            PriorG::Gauss { sigma, .. } => 0.02 * sigma,
            PriorG::Uniform => 0.005 * self.g_width(),
        }
    }

    /// Whether `p` sits at a hard bound that lies 3 prior σ or more from the centre: the fit
    /// asked for more than the prior allows. A physical bound closer in (a share that
    /// cannot be negative) is an ordinary limit, not a sign of another machine.
    pub fn pinned(&self, p: f64) -> bool {
        self.bound_margin(p) < 0.005 && self.prior_z(p).is_some_and(|z| z.abs() >= 3.0)
    }

    /// Distance to the nearer bound as a fraction of the width in g.
    pub fn bound_margin(&self, p: f64) -> f64 {
        let (a, b) = self.g_bounds();
        let g = self.g(p);
        ((g - a).min(b - g) / (b - a)).max(0.0)
    }

    fn u_of(&self, p: f64) -> f64 {
        let (a, b) = self.g_bounds();
        let x = ((self.g(p) - a) / (b - a)).clamp(1e-6, 1.0 - 1e-6);
        (x / (1.0 - x)).ln()
    }

    fn p_of_u(&self, u: f64) -> f64 {
        let (a, b) = self.g_bounds();
        self.p(a + (b - a) / (1.0 + (-u).exp()))
            .clamp(self.lo, self.hi)
    }
}

/// The result of a MAP fit.
#[derive(Debug, Clone)]
pub struct FitResult {
    /// Fitted parameters, physical units.
    pub params: Vec<f64>,
    /// Data residuals (weighted) at the optimum.
    pub residuals: Vec<f64>,
    /// χ² of the data residuals.
    pub chi2: f64,
    /// Σ z² of the Gaussian priors at the optimum.
    pub prior_chi2: f64,
    /// ∂r/∂g of the data residuals at the optimum (rows × parameters).
    pub jac_g: DMatrix<f64>,
    /// Model evaluations used.
    pub evaluations: usize,
}

/// χ² gain below which an iteration counts as converged.
const GAIN_TOL: f64 = 0.05;
/// Accepted steps between fresh Jacobians (Broyden updates in between).
const REFRESH: usize = 3;

/// Largest |u| of a step: x ∈ [0.001, 0.999] of the bounds' width. Beyond it the
/// logistic map's slope x(1 − x) is so flat that a parameter driven there could not come
/// back; at the limit it still can, and it counts as at its bound.
const U_MAX: f64 = 6.9;

fn clamp_u(u: DVector<f64>) -> DVector<f64> {
    u.map(|v| v.clamp(-U_MAX, U_MAX))
}

struct Problem<'a, F> {
    f: &'a F,
    params: &'a [Param],
    evals: std::sync::atomic::AtomicUsize,
}

impl<F: Fn(&[f64]) -> Option<Vec<f64>> + Sync> Problem<'_, F> {
    fn phys(&self, u: &DVector<f64>) -> Vec<f64> {
        self.params
            .iter()
            .zip(u.iter())
            .map(|(s, &u)| s.p_of_u(u))
            .collect()
    }
    /// Data residuals followed by the prior rows.
    fn full(&self, p: &[f64]) -> Option<Vec<f64>> {
        self.evals
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut r = (self.f)(p)?;
        if r.iter().any(|v| !v.is_finite()) {
            return None;
        }
        r.extend(self.params.iter().zip(p).filter_map(|(s, &v)| s.prior_z(v)));
        Some(r)
    }
    /// Forward-difference Jacobian in u, columns in parallel.
    fn jacobian(&self, u: &DVector<f64>, r0: &[f64]) -> Option<DMatrix<f64>> {
        let k = u.len();
        let cols: Vec<Option<Vec<f64>>> = (0..k)
            .into_par_iter()
            .map(|c| {
                let h = 1e-3 * (1.0 + u[c].abs());
                let mut uu = u.clone();
                uu[c] += h;
                let r = self.full(&self.phys(&uu))?;
                (r.len() == r0.len()).then(|| r.iter().zip(r0).map(|(a, b)| (a - b) / h).collect())
            })
            .collect();
        let mut j = DMatrix::zeros(r0.len(), k);
        for (c, col) in cols.into_iter().enumerate() {
            for (i, v) in col?.into_iter().enumerate() {
                j[(i, c)] = v;
            }
        }
        Some(j)
    }

    /// Levenberg–Marquardt from `u`, at most `max_iter` iterations. The Jacobian is
    /// computed afresh every [`REFRESH`] accepted steps and updated by Broyden's rank-one
    /// formula in between (each fresh one costs a model run per parameter, an update
    /// nothing); the loop ends when a step from a fresh Jacobian gains less than
    /// [`GAIN_TOL`] or none is accepted.
    fn minimise(
        &self,
        mut u: DVector<f64>,
        mut r: Vec<f64>,
        max_iter: usize,
    ) -> (DVector<f64>, Vec<f64>) {
        let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
        let mut c = cost(&r);
        let (mut lambda, mut nu) = (1e-3, 2.0);
        let Some(mut j) = self.jacobian(&u, &r) else {
            return (u, r);
        };
        let (mut fresh, mut since) = (true, 0);
        for _ in 0..max_iter {
            let rv = DVector::from_column_slice(&r);
            let g = j.transpose() * &rv;
            let a = j.transpose() * &j;
            let dmax = a.diagonal().max().max(1e-300);
            let mut step: Option<(DVector<f64>, Vec<f64>, f64)> = None;
            for _ in 0..8 {
                let mut m = a.clone();
                for i in 0..m.nrows() {
                    m[(i, i)] += lambda * a[(i, i)].max(1e-9 * dmax);
                }
                let Some(ch) = m.cholesky() else {
                    lambda *= nu;
                    nu *= 2.0;
                    continue;
                };
                let delta = clamp_u(&u - ch.solve(&g)) - &u;
                let pred = -(2.0 * g.dot(&delta) + (delta.transpose() * &a * &delta)[(0, 0)]);
                match self.full(&self.phys(&(&u + &delta))) {
                    Some(rn) if cost(&rn) < c => {
                        let cn = cost(&rn);
                        let rho = if pred > 0.0 { (c - cn) / pred } else { 0.0 };
                        lambda *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
                        nu = 2.0;
                        step = Some((delta, rn, cn));
                        break;
                    }
                    _ => {
                        lambda *= nu;
                        nu *= 2.0;
                    }
                }
            }
            match step {
                Some((delta, rn, cn)) => {
                    let gain = c - cn;
                    // Broyden: J ← J + (Δr − J δ) δᵀ / (δᵀδ)
                    let dr = DVector::from_column_slice(&rn) - &rv;
                    let dd = delta.norm_squared();
                    if dd > 0.0 {
                        let corr = (&dr - &j * &delta) / dd;
                        j += corr * delta.transpose();
                    }
                    u += &delta;
                    r = rn;
                    c = cn;
                    since += 1;
                    let was_fresh = fresh;
                    fresh = false;
                    if gain < GAIN_TOL && was_fresh {
                        break;
                    }
                    if gain < GAIN_TOL || since >= REFRESH {
                        match self.jacobian(&u, &r) {
                            Some(jn) => j = jn,
                            None => break,
                        }
                        fresh = true;
                        since = 0;
                        lambda = lambda.min(1e-2);
                    }
                }
                None if fresh => break,
                None => {
                    match self.jacobian(&u, &r) {
                        Some(jn) => j = jn,
                        None => break,
                    }
                    fresh = true;
                    since = 0;
                    lambda = 1e-3;
                    nu = 2.0;
                }
            }
        }
        (u, r)
    }
}

/// ∂r/∂g of the data residuals at `p` (forward differences in g, backwards at an upper
/// bound), columns in parallel.
pub fn jacobian_g<F>(f: &F, params: &[Param], p: &[f64], r0: &[f64]) -> Option<DMatrix<f64>>
where
    F: Fn(&[f64]) -> Option<Vec<f64>> + Sync,
{
    let cols: Vec<Option<Vec<f64>>> = (0..p.len())
        .into_par_iter()
        .map(|c| {
            let s = &params[c];
            let g0 = s.g(p[c]);
            let (_, ghi) = s.g_bounds();
            let h = if g0 + s.step_g() <= ghi {
                s.step_g()
            } else {
                -s.step_g()
            };
            let mut pp = p.to_vec();
            pp[c] = s.p(g0 + h).clamp(s.lo, s.hi);
            let dg = s.g(pp[c]) - g0;
            if dg == 0.0 {
                return Some(vec![0.0; r0.len()]);
            }
            let r = f(&pp)?;
            (r.len() == r0.len()).then(|| r.iter().zip(r0).map(|(a, b)| (a - b) / dg).collect())
        })
        .collect();
    let mut j = DMatrix::zeros(r0.len(), p.len());
    for (c, col) in cols.into_iter().enumerate() {
        for (i, v) in col?.into_iter().enumerate() {
            j[(i, c)] = v;
        }
    }
    Some(j)
}

/// MAP fit of `f` within the bounds of `params`, from their `start` values, with at most
/// `max_iter` Levenberg–Marquardt iterations.
///
/// Returns `None` if the model fails at the start.
pub fn fit_map<F>(f: &F, params: &[Param], max_iter: usize) -> Option<FitResult>
where
    F: Fn(&[f64]) -> Option<Vec<f64>> + Sync,
{
    let k = params.len();
    let start: Vec<f64> = params.iter().map(|s| s.start.clamp(s.lo, s.hi)).collect();
    let problem = Problem {
        f,
        params,
        evals: Default::default(),
    };
    let u0 = clamp_u(DVector::from_iterator(
        k,
        params.iter().zip(&start).map(|(s, &v)| s.u_of(v)),
    ));
    let best_p = if k > 0 {
        let r_start = problem.full(&problem.phys(&u0))?;
        let (u, _) = problem.minimise(u0, r_start, max_iter);
        problem.phys(&u)
    } else {
        start
    };
    let residuals = f(&best_p)?;
    let chi2 = residuals.iter().map(|v| v * v).sum();
    let prior_chi2 = params
        .iter()
        .zip(&best_p)
        .filter_map(|(s, &v)| s.prior_z(v))
        .map(|z| z * z)
        .sum();
    let jac_g = jacobian_g(f, params, &best_p, &residuals)?;
    let evaluations = problem.evals.load(std::sync::atomic::Ordering::Relaxed) + 1 + k;
    Some(FitResult {
        params: best_p,
        residuals,
        chi2,
        prior_chi2,
        jac_g,
        evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp_data() -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.05).collect();
        let y = t
            .iter()
            .enumerate()
            .map(|(k, t)| 120.0 * (1.0 - (-t / 1.7f64).exp()) + if k % 2 == 0 { 0.3 } else { -0.3 })
            .collect();
        (t, y)
    }

    /// An exponential approach `y = a·(1 − e^(−t/τ))` is recovered within its bounds, and
    /// the χ² of the alternating ±σ error is ≈ n.
    #[test]
    fn recovers_exponential_parameters() {
        let (t, y) = exp_data();
        let f = |p: &[f64]| -> Option<Vec<f64>> {
            Some(
                t.iter()
                    .zip(&y)
                    .map(|(t, y)| (p[0] * (1.0 - (-t / p[1]).exp()) - y) / 0.3)
                    .collect(),
            )
        };
        let specs = vec![
            Param::uniform("a", 10.0, 500.0, 50.0),
            Param::uniform("tau_s", 0.1, 10.0, 5.0),
        ];
        let r = fit_map(&f, &specs, 100).unwrap();
        assert!((r.params[0] - 120.0).abs() < 0.5, "{:?}", r.params);
        assert!((r.params[1] - 1.7).abs() < 0.02, "{:?}", r.params);
        assert!((r.chi2 / 200.0 - 1.0).abs() < 0.1, "{}", r.chi2);
        // ∂r/∂ln τ at the optimum: analytic value a·(−t/τ)·e^(−t/τ)/0.3 at t = 1.7 s
        let k = 34;
        let want = -120.0 * (t[k] / 1.7) * (-t[k] / 1.7f64).exp() / 0.3;
        assert!(
            (r.jac_g[(k, 1)] / want - 1.0).abs() < 0.02,
            "{} vs {want}",
            r.jac_g[(k, 1)]
        );
    }

    /// A Gaussian prior pulls an unidentified parameter to its mean and a weakly identified
    /// one towards it by the ratio of precisions (the MAP of a linear-Gaussian problem).
    #[test]
    fn prior_pulls_by_the_ratio_of_precisions() {
        // one datum x = 4 with σ 1, prior N(0, 1): MAP 2
        let f = |p: &[f64]| -> Option<Vec<f64>> { Some(vec![p[0] - 4.0]) };
        let specs = vec![Param {
            name: "x".into(),
            lo: -50.0,
            hi: 50.0,
            start: 0.5,
            transform: Transform::Linear,
            prior: PriorG::Gauss {
                mu: 0.0,
                sigma: 1.0,
            },
        }];
        let r = fit_map(&f, &specs, 100).unwrap();
        assert!((r.params[0] - 2.0).abs() < 1e-3, "{:?}", r.params);
        assert!((r.prior_chi2 - 4.0).abs() < 1e-2, "{}", r.prior_chi2);
    }

    /// A true value outside the bounds ends at the bound, never beyond.
    #[test]
    fn respects_bounds() {
        let f = |p: &[f64]| -> Option<Vec<f64>> { Some(vec![p[0] - 20.0, 0.5 * (p[0] - 20.0)]) };
        let specs = vec![Param::uniform("x", 0.0, 10.0, 5.0)];
        let r = fit_map(&f, &specs, 100).unwrap();
        assert!(r.params[0] <= 10.0 && r.params[0] > 9.9, "{:?}", r.params);
        assert!(specs[0].bound_margin(r.params[0]) < 0.01);
    }

    fn gauss(lo: f64, hi: f64, mu: f64, sigma: f64, start: f64) -> Param {
        Param {
            name: "x".into(),
            lo,
            hi,
            start,
            transform: Transform::Linear,
            prior: PriorG::Gauss { mu, sigma },
        }
    }

    /// At a bound 5 σ out is pinned (more than the prior allows); at a physical bound 2 σ
    /// from the centre (a share that cannot be negative) is not; inside is never pinned.
    #[test]
    fn pinned_only_at_a_bound_beyond_three_sigma() {
        let far = gauss(-5.0, 5.0, 0.0, 1.0, 0.0);
        assert!(far.pinned(5.0) && far.pinned(-4.999));
        assert!(!far.pinned(4.0));
        let physical = gauss(0.0, 0.35, 0.1, 0.05, 0.1);
        assert!(!physical.pinned(0.0));
        assert!(physical.pinned(0.35)); // 5 σ above the centre
    }

    /// A start at a bound, with the optimum well inside, is not stuck there: the logistic
    /// coordinate of the start is clamped to where its slope still moves the parameter.
    #[test]
    fn start_at_a_bound_comes_back() {
        let f = |p: &[f64]| -> Option<Vec<f64>> { Some(vec![(p[0] - 3.0) / 0.1]) };
        let specs = vec![Param::uniform("x", 0.0, 10.0, 10.0)];
        let r = fit_map(&f, &specs, 100).unwrap();
        assert!((r.params[0] - 3.0).abs() < 1e-3, "{:?}", r.params);
    }
}
