//! The crate's one error type.

/// Everything that can go wrong in the drivetrain crate. Each variant names the field or input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A parameter is out of its physical range (field path, value, reason).
    #[error("invalid parameter `{field}` = {value}: {reason}")]
    InvalidParameter {
        /// Dotted path of the field, e.g. `motor.datasheet.rated_power_w`.
        field: String,
        /// The offending value.
        value: f64,
        /// What is wrong with it.
        reason: String,
    },
    /// An input given to the stepping API is NaN, infinite or out of range.
    #[error("invalid input `{input}` = {value}: {reason}")]
    InvalidInput {
        /// Name of the input, e.g. `shear_force_n`.
        input: String,
        /// The offending value.
        value: f64,
        /// What is wrong with it.
        reason: String,
    },
    /// A table (λ(s), shear force against speed) is malformed.
    #[error("invalid table `{table}`: {reason}")]
    InvalidTable {
        /// Name of the table.
        table: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The equivalent-circuit fit did not converge to something usable.
    #[error("motor data-sheet fit failed: {0}")]
    FitFailed(String),
    /// The simulation state became non-finite (should not happen with valid parameters).
    #[error("simulation diverged at t = {t_s} s: {what}")]
    Diverged {
        /// Simulated time \[s\].
        t_s: f64,
        /// Which quantity became non-finite.
        what: String,
    },
    /// A state given to `restore` does not fit this drive (e.g. different effect list).
    #[error("state does not match this drive: {0}")]
    StateMismatch(String),
    /// No steady operating point exists (load above breakdown, coupling cannot transmit it).
    #[error("no steady operating point: {0}")]
    NoOperatingPoint(String),
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Check that `value` is finite and inside `[min, max]`; error names `field`.
pub(crate) fn check_range(field: &str, value: f64, min: f64, max: f64) -> Result<()> {
    if !value.is_finite() {
        return Err(Error::InvalidParameter {
            field: field.to_string(),
            value,
            reason: "must be finite".into(),
        });
    }
    if value < min || value > max {
        return Err(Error::InvalidParameter {
            field: field.to_string(),
            value,
            reason: format!("must be within [{min}, {max}]"),
        });
    }
    Ok(())
}

/// Check that an input is finite; error names `input`.
pub(crate) fn check_input(input: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::InvalidInput {
            input: input.to_string(),
            value,
            reason: "must be finite".into(),
        })
    }
}
