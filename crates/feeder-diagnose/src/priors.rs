//! Priors of the machine parameters that diagnosis calibrates (`models/diagnose_priors.toml`).
//!
//! A site never knows its drive exactly: the motor's equivalent circuit is a fit to a data
//! sheet with tolerances, inertias and the coupling's fill law are catalogue estimates, the
//! supply voltage, the conveyor resistance and the hopper shear change from start to start.
//! Each such parameter gets a prior — log-normal for positive quantities, normal otherwise —
//! with hard physical bounds and the source of its numbers. Calibration is then a maximum a
//! posteriori (MAP) fit, and a shift of many prior σ is itself a finding.

use std::collections::BTreeMap;

use serde::Deserialize;

use feeder_model::recording::LoadMode;

use super::fit::{Param, PriorG, Transform};

/// The priors compiled in.
pub const BUILTIN_TOML: &str = include_str!("../../../models/diagnose_priors.toml");

/// The shape of a prior.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PriorKind {
    /// `ln θ ~ N(ln median, sigma_ln²)`.
    LogNormal {
        /// Median, in the parameter's unit.
        median: f64,
        /// Standard deviation of ln θ.
        sigma_ln: f64,
    },
    /// `θ ~ N(mean, sigma²)`.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        sigma: f64,
    },
}

/// The prior of one machine parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    /// Parameter name (e.g. `j_motor_kgm2`).
    pub name: String,
    /// Unit.
    pub unit: String,
    /// Distribution.
    pub kind: PriorKind,
    /// Hard lower bound of the fit.
    pub lo: f64,
    /// Hard upper bound of the fit.
    pub hi: f64,
    /// Modes in which the parameter exists.
    pub modes: Vec<LoadMode>,
    /// Where the numbers come from.
    pub source: String,
}

impl Prior {
    /// The centre of the prior (median or mean), in the parameter's unit.
    pub fn centre(&self) -> f64 {
        match self.kind {
            PriorKind::LogNormal { median, .. } => median,
            PriorKind::Normal { mean, .. } => mean,
        }
    }

    /// σ of the prior in its own coordinate (ln θ or θ).
    pub fn sigma_g(&self) -> f64 {
        match self.kind {
            PriorKind::LogNormal { sigma_ln, .. } => sigma_ln,
            PriorKind::Normal { sigma, .. } => sigma,
        }
    }

    /// The central 95 % interval, in the parameter's unit.
    pub fn interval_95(&self) -> (f64, f64) {
        match self.kind {
            PriorKind::LogNormal { median, sigma_ln } => (
                median * (-1.96 * sigma_ln).exp(),
                median * (1.96 * sigma_ln).exp(),
            ),
            PriorKind::Normal { mean, sigma } => (mean - 1.96 * sigma, mean + 1.96 * sigma),
        }
    }

    /// The fit parameter (bounds, transform, Gaussian prior in the fit coordinate).
    pub fn param(&self) -> Param {
        let (transform, mu) = match self.kind {
            PriorKind::LogNormal { median, .. } => (Transform::Log, median.ln()),
            PriorKind::Normal { mean, .. } => (Transform::Linear, mean),
        };
        Param {
            name: self.name.clone(),
            lo: self.lo,
            hi: self.hi,
            start: self.centre(),
            transform,
            prior: PriorG::Gauss {
                mu,
                sigma: self.sigma_g(),
            },
        }
    }

    /// Shift of `value` from the prior's centre in prior σ (in its own coordinate).
    pub fn shift_sigma(&self, value: f64) -> f64 {
        self.param().prior_z(value).unwrap_or(0.0)
    }
}

/// The prior table.
#[derive(Debug, Clone, PartialEq)]
pub struct Priors {
    /// Entries in file order.
    pub entries: Vec<Prior>,
}

/// An error in a priors file; the message names the entry and field.
#[derive(Debug, thiserror::Error)]
#[error("priors `{origin}`: {message}")]
pub struct PriorError {
    /// File (or "built-in").
    pub origin: String,
    /// What is wrong.
    pub message: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPrior {
    unit: String,
    kind: String,
    #[serde(default)]
    median: Option<f64>,
    #[serde(default)]
    sigma_ln: Option<f64>,
    #[serde(default)]
    mean: Option<f64>,
    #[serde(default)]
    sigma: Option<f64>,
    lo: f64,
    hi: f64,
    #[serde(default)]
    modes: Option<Vec<LoadMode>>,
    source: String,
}

impl Priors {
    /// The built-in table (`models/diagnose_priors.toml`).
    pub fn builtin() -> Priors {
        // the file is compiled in and covered by a test; a failure here is a build defect
        Priors::parse(BUILTIN_TOML, "built-in models/diagnose_priors.toml")
            .unwrap_or_else(|e| panic!("{e}"))
    }

    /// Parse a priors TOML; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Priors, PriorError> {
        let err = |message: String| PriorError {
            origin: origin.to_string(),
            message,
        };
        let table: toml::Table = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        let mut entries = Vec::new();
        for (name, v) in table {
            let raw: RawPrior = v
                .try_into()
                .map_err(|e: toml::de::Error| err(format!("[{name}]: {e}")))?;
            let fin = |field: &str, x: f64| -> Result<f64, PriorError> {
                if x.is_finite() {
                    Ok(x)
                } else {
                    Err(err(format!(
                        "[{name}].{field} = {x} is not a finite number"
                    )))
                }
            };
            let need = |field: &str, x: Option<f64>| -> Result<f64, PriorError> {
                let x = x.ok_or_else(|| {
                    err(format!("[{name}]: kind = \"{}\" needs `{field}`", raw.kind))
                })?;
                fin(field, x)
            };
            let kind = match raw.kind.as_str() {
                "lognormal" => PriorKind::LogNormal {
                    median: need("median", raw.median)?,
                    sigma_ln: need("sigma_ln", raw.sigma_ln)?,
                },
                "normal" => PriorKind::Normal {
                    mean: need("mean", raw.mean)?,
                    sigma: need("sigma", raw.sigma)?,
                },
                k => {
                    return Err(err(format!(
                        "[{name}].kind = \"{k}\" is not one of lognormal, normal"
                    )));
                }
            };
            let (lo, hi) = (fin("lo", raw.lo)?, fin("hi", raw.hi)?);
            let p = Prior {
                name: name.clone(),
                unit: raw.unit,
                kind,
                lo,
                hi,
                modes: raw
                    .modes
                    .unwrap_or_else(|| vec![LoadMode::Loaded, LoadMode::Empty]),
                source: raw.source,
            };
            if p.sigma_g() <= 0.0 {
                return Err(err(format!("[{name}]: the prior's sigma must be > 0")));
            }
            if lo.is_nan() || hi.is_nan() || lo >= hi {
                return Err(err(format!("[{name}]: lo = {lo} must be below hi = {hi}")));
            }
            if matches!(kind, PriorKind::LogNormal { .. }) && lo <= 0.0 {
                return Err(err(format!(
                    "[{name}].lo = {lo}: a log-normal parameter needs lo > 0"
                )));
            }
            if !(lo < p.centre() && p.centre() < hi) {
                return Err(err(format!(
                    "[{name}]: the prior's centre {} is outside [lo, hi] = [{lo}, {hi}]",
                    p.centre()
                )));
            }
            entries.push(p);
        }
        Ok(Priors { entries })
    }

    /// Read a priors file.
    pub fn read(path: &std::path::Path) -> Result<Priors, PriorError> {
        let text = std::fs::read_to_string(path).map_err(|e| PriorError {
            origin: path.display().to_string(),
            message: format!("cannot read: {e}"),
        })?;
        Priors::parse(&text, &path.display().to_string())
    }

    /// The prior of `name`.
    pub fn get(&self, name: &str) -> Option<&Prior> {
        self.entries.iter().find(|p| p.name == name)
    }

    /// The names, for checks against what a model expects.
    pub fn names(&self) -> BTreeMap<&str, &Prior> {
        self.entries.iter().map(|p| (p.name.as_str(), p)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_priors_parse_and_contain_their_centre() {
        let p = Priors::builtin();
        assert!(p.entries.len() >= 15, "{}", p.entries.len());
        for e in &p.entries {
            let (a, b) = e.interval_95();
            assert!(a < e.centre() && e.centre() < b, "{}", e.name);
            assert!(!e.source.is_empty(), "{}: no source", e.name);
            assert!(e.shift_sigma(e.centre()).abs() < 1e-12);
        }
        // a log-normal shift is in ln units: twice the median of σ_ln = ln 2 is +1 σ
        let j = Prior {
            kind: PriorKind::LogNormal {
                median: 3.0,
                sigma_ln: 2f64.ln(),
            },
            ..p.get("j_motor_kgm2").unwrap().clone()
        };
        assert!((j.shift_sigma(6.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_prior_names_entry_and_field() {
        let e = Priors::parse(
            "[x]\nunit = \"s\"\nkind = \"lognormal\"\nmedian = 1.0\nlo = 0.5\nhi = 2.0\nsource = \"-\"\n",
            "t",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("[x]") && e.contains("sigma_ln"), "{e}");
        let e = Priors::parse(
            "[x]\nunit = \"s\"\nkind = \"normal\"\nmean = 5.0\nsigma = 1.0\nlo = 0.0\nhi = 2.0\nsource = \"-\"\n",
            "t",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("outside"), "{e}");
        let e = Priors::parse(
            "[x]\nunit = \"s\"\nkind = \"beta\"\nlo = 0.0\nhi = 2.0\nsource = \"-\"\n",
            "t",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("beta"), "{e}");
    }
}
