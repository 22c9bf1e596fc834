//! Bounded nonlinear least squares on a model closure, with a numerical Jacobian,
//! parameter uncertainty and the Bayesian information criterion.
//!
//! The closure maps a parameter vector (physical units) to a residual vector (already
//! weighted, e.g. divided by the noise σ). Levenberg–Marquardt (`levenberg-marquardt`
//! 0.15) works on unbounded internal variables `u`, mapped to each parameter's interval
//! `[lo, hi]` by the logistic transform `p = lo + (hi − lo)/(1 + e^(−u))`, so every
//! evaluated parameter vector respects the physical bounds. The Jacobian is by forward
//! differences in `u` (step 1e-3·(1 + |u|) — the model is a time-stepped simulation whose
//! output is smooth only to ~1e-7 relative, so smaller steps amplify its round-off).

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};

/// A parameter to fit: name, unit, bounds and starting value (physical units).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    /// Name as reported (e.g. `tau_s`).
    pub name: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Starting value, strictly inside the bounds.
    pub start: f64,
}

/// The result of a bounded fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitResult {
    /// Fitted parameters, physical units.
    pub params: Vec<f64>,
    /// One-sigma uncertainty of each parameter from `(JᵀJ)⁻¹·s²` at the optimum with the
    /// Jacobian taken in physical units and `s² = SSE/(n − k)`; infinite where not determined.
    pub sigma: Vec<f64>,
    /// Sum of squared (weighted) residuals at the optimum.
    pub sse: f64,
    /// Number of residuals.
    pub n: usize,
    /// Number of model evaluations used.
    pub evaluations: usize,
    /// The residuals at the optimum.
    pub residuals: Vec<f64>,
}

fn to_p(spec: &ParamSpec, u: f64) -> f64 {
    spec.lo + (spec.hi - spec.lo) / (1.0 + (-u).exp())
}

fn to_u(spec: &ParamSpec, p: f64) -> f64 {
    let w = spec.hi - spec.lo;
    let x = ((p - spec.lo) / w).clamp(1e-6, 1.0 - 1e-6);
    (x / (1.0 - x)).ln()
}

struct Problem<'a, F: Fn(&[f64]) -> Option<Vec<f64>>> {
    f: &'a F,
    specs: &'a [ParamSpec],
    u: DVector<f64>,
    evals: std::cell::Cell<usize>,
    cache: std::cell::RefCell<Option<(DVector<f64>, Vec<f64>)>>,
}

impl<F: Fn(&[f64]) -> Option<Vec<f64>>> Problem<'_, F> {
    fn phys(&self, u: &DVector<f64>) -> Vec<f64> {
        self.specs
            .iter()
            .zip(u.iter())
            .map(|(s, &u)| to_p(s, u))
            .collect()
    }
    fn eval(&self, u: &DVector<f64>) -> Option<Vec<f64>> {
        if let Some((cu, r)) = self.cache.borrow().as_ref()
            && cu == u
        {
            return Some(r.clone());
        }
        self.evals.set(self.evals.get() + 1);
        let r = (self.f)(&self.phys(u))?;
        if r.iter().any(|v| !v.is_finite()) {
            return None;
        }
        *self.cache.borrow_mut() = Some((u.clone(), r.clone()));
        Some(r)
    }
}

impl<F: Fn(&[f64]) -> Option<Vec<f64>>> LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_, F> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.u.copy_from(x);
    }
    fn params(&self) -> DVector<f64> {
        self.u.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        self.eval(&self.u).map(DVector::from_vec)
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let r0 = self.eval(&self.u)?;
        let k = self.u.len();
        let mut j = DMatrix::zeros(r0.len(), k);
        for c in 0..k {
            let h = 1e-3 * (1.0 + self.u[c].abs());
            let mut u = self.u.clone();
            u[c] += h;
            self.evals.set(self.evals.get() + 1);
            let r = (self.f)(&self.phys(&u))?;
            if r.len() != r0.len() {
                return None;
            }
            for i in 0..r0.len() {
                j[(i, c)] = (r[i] - r0[i]) / h;
            }
        }
        Some(j)
    }
}

/// Numerical Jacobian in physical units at `p` (central differences, step 1e-3 of the
/// bound width), for the uncertainty.
fn jacobian_phys<F: Fn(&[f64]) -> Option<Vec<f64>>>(
    f: &F,
    specs: &[ParamSpec],
    p: &[f64],
    r0: &[f64],
) -> Option<DMatrix<f64>> {
    let mut j = DMatrix::zeros(r0.len(), p.len());
    for c in 0..p.len() {
        let h = 1e-3 * (specs[c].hi - specs[c].lo);
        let mut pp = p.to_vec();
        let mut pm = p.to_vec();
        pp[c] = (p[c] + h).min(specs[c].hi);
        pm[c] = (p[c] - h).max(specs[c].lo);
        let rp = f(&pp)?;
        let rm = f(&pm)?;
        let d = pp[c] - pm[c];
        if d <= 0.0 || rp.len() != r0.len() || rm.len() != r0.len() {
            return None;
        }
        for i in 0..r0.len() {
            j[(i, c)] = (rp[i] - rm[i]) / d;
        }
    }
    Some(j)
}

/// Fit `f` (residuals of physical parameters) within the bounds of `specs`.
///
/// Returns `None` if the model fails at the starting point. `max_evals` bounds the work
/// (LM "patience" is set from it).
pub fn fit_bounded<F>(f: &F, specs: &[ParamSpec], max_evals: usize) -> Option<FitResult>
where
    F: Fn(&[f64]) -> Option<Vec<f64>>,
{
    let k = specs.len();
    let r_start = f(&specs.iter().map(|s| s.start).collect::<Vec<_>>())?;
    let n = r_start.len();
    if k == 0 {
        let sse = r_start.iter().map(|v| v * v).sum();
        return Some(FitResult {
            params: vec![],
            sigma: vec![],
            sse,
            n,
            evaluations: 1,
            residuals: r_start,
        });
    }
    let u0 = DVector::from_iterator(k, specs.iter().map(|s| to_u(s, s.start)));
    let problem = Problem {
        f,
        specs,
        u: u0,
        evals: std::cell::Cell::new(1),
        cache: std::cell::RefCell::new(None),
    };
    let patience = (max_evals / (k + 1)).max(2);
    let (problem, _report) = LevenbergMarquardt::new()
        .with_patience(patience)
        .with_ftol(1e-6)
        .with_xtol(1e-6)
        .minimize(problem);
    let mut evaluations = problem.evals.get();
    let p = problem.phys(&problem.u);
    let mut r = match f(&p) {
        Some(r) => r,
        None => r_start.clone(),
    };
    evaluations += 1;
    let mut params = p;
    let sse_fit: f64 = r.iter().map(|v| v * v).sum();
    let sse_start: f64 = r_start.iter().map(|v| v * v).sum();
    if sse_fit.is_nan() || sse_fit > sse_start {
        params = specs.iter().map(|s| s.start).collect();
        r = r_start;
    }
    let sse: f64 = r.iter().map(|v| v * v).sum();
    let dof = (n as f64 - k as f64).max(1.0);
    let s2 = sse / dof;
    let sigma = match jacobian_phys(f, specs, &params, &r) {
        Some(j) => {
            evaluations += 2 * k;
            let jtj = j.transpose() * &j;
            match jtj.try_inverse() {
                Some(c) => (0..k).map(|i| (c[(i, i)] * s2).max(0.0).sqrt()).collect(),
                None => vec![f64::INFINITY; k],
            }
        }
        None => vec![f64::INFINITY; k],
    };
    Some(FitResult {
        params,
        sigma,
        sse,
        n,
        evaluations,
        residuals: r,
    })
}

/// Bayesian information criterion of a Gaussian fit with residuals already divided by the
/// noise σ: `BIC = χ² + k·ln n` (up to a constant common to all models of the same data).
pub fn bic(chi2: f64, k: usize, n: usize) -> f64 {
    chi2 + k as f64 * (n.max(1) as f64).ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An exponential approach `y = a·(1 − e^(−t/τ))` is recovered within its bounds.
    #[test]
    fn recovers_exponential_parameters_with_uncertainty() {
        let t: Vec<f64> = (0..200).map(|k| k as f64 * 0.05).collect();
        let (a, tau) = (120.0, 1.7);
        let y: Vec<f64> = t
            .iter()
            .enumerate()
            .map(|(k, t)| a * (1.0 - (-t / tau).exp()) + if k % 2 == 0 { 0.3 } else { -0.3 })
            .collect();
        let f = |p: &[f64]| -> Option<Vec<f64>> {
            Some(
                t.iter()
                    .zip(&y)
                    .map(|(t, y)| (p[0] * (1.0 - (-t / p[1]).exp()) - y) / 0.3)
                    .collect(),
            )
        };
        let specs = vec![
            ParamSpec {
                name: "a".into(),
                lo: 10.0,
                hi: 500.0,
                start: 50.0,
            },
            ParamSpec {
                name: "tau_s".into(),
                lo: 0.1,
                hi: 10.0,
                start: 5.0,
            },
        ];
        let r = fit_bounded(&f, &specs, 400).unwrap();
        assert!((r.params[0] - a).abs() < 0.5, "{:?}", r.params);
        assert!((r.params[1] - tau).abs() < 0.02, "{:?}", r.params);
        assert!(r.sigma.iter().all(|s| s.is_finite() && *s > 0.0));
        // the chi² of the alternating ±σ error is ≈ n
        assert!((r.sse / r.n as f64 - 1.0).abs() < 0.1, "{}", r.sse);
    }

    /// A true value outside the bounds ends at the bound, never beyond.
    #[test]
    fn respects_bounds() {
        let f = |p: &[f64]| -> Option<Vec<f64>> { Some(vec![p[0] - 20.0, 0.5 * (p[0] - 20.0)]) };
        let specs = vec![ParamSpec {
            name: "x".into(),
            lo: 0.0,
            hi: 10.0,
            start: 5.0,
        }];
        let r = fit_bounded(&f, &specs, 200).unwrap();
        assert!(r.params[0] <= 10.0 && r.params[0] > 9.9, "{:?}", r.params);
    }

    #[test]
    fn bic_penalises_parameters() {
        assert!(bic(100.0, 2, 1000) > bic(100.0, 1, 1000));
        assert!((bic(0.0, 1, 100) - 100f64.ln()).abs() < 1e-12);
    }
}
