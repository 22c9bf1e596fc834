//! Statistics of replicate runs (fills) for the peer comparisons.

/// Mean, sample standard deviation and standard error of the mean of replicate values.
#[derive(Debug, Clone, Copy)]
pub struct Replicates {
    /// Number of values.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub sd: f64,
    /// Standard error of the mean, sd/√n.
    pub se: f64,
}

impl Replicates {
    /// From at least two values.
    pub fn of(x: &[f64]) -> Self {
        let n = x.len();
        assert!(n >= 2, "replicate statistics need at least two values");
        let mean = x.iter().sum::<f64>() / n as f64;
        let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        Self {
            n,
            mean,
            sd,
            se: sd / (n as f64).sqrt(),
        }
    }
}

/// Two-sided 95 % quantile t(0.975, ν) of Student's t, ν rounded down (conservative) and
/// at least 1.
pub fn t975(dof: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    StudentsT::new(0.0, 1.0, dof.floor().max(1.0))
        .map(|t| t.inverse_cdf(0.975))
        .unwrap_or(f64::INFINITY)
}

/// Welch's test of equal means at 95 %: the difference a − b, the tolerance
/// t(0.975, ν)·√(SEa² + SEb²) with the Welch–Satterthwaite ν, and ν.
pub fn welch_95(a: &Replicates, b: &Replicates) -> (f64, f64, f64) {
    let (va, vb) = (a.se * a.se, b.se * b.se);
    let se = (va + vb).sqrt();
    let dof = if va + vb > 0.0 {
        (va + vb).powi(2) / (va * va / (a.n - 1) as f64 + vb * vb / (b.n - 1) as f64)
    } else {
        (a.n + b.n - 2) as f64
    };
    (a.mean - b.mean, t975(dof) * se, dof)
}

/// Least-squares slope of y on x and its standard error.
pub fn slope(pts: &[(f64, f64)]) -> (f64, f64) {
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx = pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    let b = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx;
    let rss = pts
        .iter()
        .map(|p| (p.1 - my - b * (p.0 - mx)).powi(2))
        .sum::<f64>();
    (b, (rss / (n - 2.0) / sxx).sqrt())
}
