//! The variable table: one list per model from which both `modelDescription.xml` and the
//! get/set dispatch of the C interface are generated.

use std::fmt;
use std::sync::Arc;

/// FMI `causality` of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set by the user or the importer before (fixed) or during (tunable) the simulation.
    Parameter,
    /// Computed from parameters (not used by the models yet, kept for completeness).
    CalculatedParameter,
    /// Set by the importer at every communication point.
    Input,
    /// Computed by the FMU, read by the importer.
    Output,
    /// Internal value, exposed for inspection only.
    Local,
}

impl Causality {
    /// The attribute value in the XML.
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

/// FMI `variability` of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// Never changes.
    Constant,
    /// Can only be changed before the end of initialization.
    Fixed,
    /// Can be changed between communication points (parameters only).
    Tunable,
    /// Changes only at events / communication points (integers, booleans).
    Discrete,
    /// Changes continuously in time (reals).
    Continuous,
}

impl Variability {
    /// The attribute value in the XML.
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// Getter of a variable.
pub type Getter<M, T> = Arc<dyn Fn(&M) -> T + Send + Sync>;

/// Setter of a variable: writes the value or explains why it is refused.
pub type Setter<M, T> = Arc<dyn Fn(&mut M, T) -> Result<(), String> + Send + Sync>;

/// Accessors of one variable, typed. Getters never fail; setters may reject a value with a
/// message (the layer has already checked finiteness and min/max).
pub enum Access<M> {
    /// A `Real` (FMI 2) / `Float64` (FMI 3) variable.
    Real {
        /// Reads the current value.
        get: Getter<M, f64>,
        /// Writes a value; `None` for outputs and locals.
        set: Option<Setter<M, f64>>,
        /// Start value (`None` for calculated outputs).
        start: Option<f64>,
        /// Unit symbol, SI (`"N"`, `"m/s"`, `"A"` …); empty for dimensionless.
        unit: &'static str,
        /// Lower bound (inclusive) enforced on set.
        min: Option<f64>,
        /// Upper bound (inclusive) enforced on set.
        max: Option<f64>,
    },
    /// An `Integer` (FMI 2) / `Int32` (FMI 3) variable.
    Integer {
        /// Reads the current value.
        get: Getter<M, i32>,
        /// Writes a value; `None` for outputs and locals.
        set: Option<Setter<M, i32>>,
        /// Start value.
        start: Option<i32>,
        /// Lower bound (inclusive).
        min: Option<i32>,
        /// Upper bound (inclusive).
        max: Option<i32>,
    },
    /// A `Boolean` variable (effect switches).
    Boolean {
        /// Reads the current value.
        get: Getter<M, bool>,
        /// Writes a value; `None` for outputs and locals.
        set: Option<Setter<M, bool>>,
        /// Start value.
        start: Option<bool>,
    },
}

// Manual impl: the derive would require M: Clone.
impl<M> Clone for Access<M> {
    fn clone(&self) -> Self {
        match self {
            Access::Real {
                get,
                set,
                start,
                unit,
                min,
                max,
            } => Access::Real {
                get: get.clone(),
                set: set.clone(),
                start: *start,
                unit,
                min: *min,
                max: *max,
            },
            Access::Integer {
                get,
                set,
                start,
                min,
                max,
            } => Access::Integer {
                get: get.clone(),
                set: set.clone(),
                start: *start,
                min: *min,
                max: *max,
            },
            Access::Boolean { get, set, start } => Access::Boolean {
                get: get.clone(),
                set: set.clone(),
                start: *start,
            },
        }
    }
}

/// Type tag of a variable, for error messages and XML element names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    /// Real / Float64.
    Real,
    /// Integer / Int32.
    Integer,
    /// Boolean.
    Boolean,
}

impl fmt::Display for VarType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
        })
    }
}

/// One row of the variable table.
pub struct Variable<M> {
    /// Structured name (`motor.rated_power_w`).
    pub name: &'static str,
    /// Value reference, unique within the model.
    pub vr: u32,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Human-readable description including where the start value comes from.
    pub description: String,
    /// Typed accessors, start, unit and bounds.
    pub access: Access<M>,
    /// For outputs: value references of the inputs it depends on *instantaneously* (direct
    /// feedthrough). Empty = depends only on the state (no algebraic loop for importers).
    pub depends_on: Vec<u32>,
}

impl<M> Clone for Variable<M> {
    fn clone(&self) -> Self {
        Variable {
            name: self.name,
            vr: self.vr,
            causality: self.causality,
            variability: self.variability,
            description: self.description.clone(),
            access: self.access.clone(),
            depends_on: self.depends_on.clone(),
        }
    }
}

impl<M> Variable<M> {
    /// The type tag.
    pub fn var_type(&self) -> VarType {
        match self.access {
            Access::Real { .. } => VarType::Real,
            Access::Integer { .. } => VarType::Integer,
            Access::Boolean { .. } => VarType::Boolean,
        }
    }

    /// True when the variable has a start value (parameters and inputs).
    pub fn has_start(&self) -> bool {
        match self.access {
            Access::Real { start, .. } => start.is_some(),
            Access::Integer { start, .. } => start.is_some(),
            Access::Boolean { start, .. } => start.is_some(),
        }
    }

    /// The FMI `initial` attribute to write, following the FMI 2.0 rules: parameters `exact`,
    /// outputs and locals without start `calculated`, inputs none.
    pub fn initial(&self) -> Option<&'static str> {
        match self.causality {
            Causality::Input => None,
            Causality::Parameter => Some("exact"),
            Causality::CalculatedParameter | Causality::Output | Causality::Local => {
                if self.has_start() {
                    Some("exact")
                } else {
                    Some("calculated")
                }
            }
        }
    }

    /// True if the importer may set this variable at all (in some state).
    pub fn is_settable(&self) -> bool {
        matches!(self.causality, Causality::Parameter | Causality::Input)
            && self.variability != Variability::Constant
    }
}

/// A real-valued parameter (fixed unless `tunable`).
#[allow(clippy::too_many_arguments)]
pub fn real_param<M: 'static>(
    name: &'static str,
    vr: u32,
    unit: &'static str,
    start: f64,
    min: Option<f64>,
    max: Option<f64>,
    description: impl Into<String>,
    get: impl Fn(&M) -> f64 + Send + Sync + 'static,
    set: impl Fn(&mut M, f64) -> Result<(), String> + Send + Sync + 'static,
) -> Variable<M> {
    Variable {
        name,
        vr,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        description: description.into(),
        access: Access::Real {
            get: Arc::new(get),
            set: Some(Arc::new(set)),
            start: Some(start),
            unit,
            min,
            max,
        },
        depends_on: Vec::new(),
    }
}

/// A boolean effect switch (fixed parameter).
pub fn bool_param<M: 'static>(
    name: &'static str,
    vr: u32,
    start: bool,
    description: impl Into<String>,
    get: impl Fn(&M) -> bool + Send + Sync + 'static,
    set: impl Fn(&mut M, bool) -> Result<(), String> + Send + Sync + 'static,
) -> Variable<M> {
    Variable {
        name,
        vr,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        description: description.into(),
        access: Access::Boolean {
            get: Arc::new(get),
            set: Some(Arc::new(set)),
            start: Some(start),
        },
        depends_on: Vec::new(),
    }
}

/// A continuous real input.
#[allow(clippy::too_many_arguments)]
pub fn real_input<M: 'static>(
    name: &'static str,
    vr: u32,
    unit: &'static str,
    start: f64,
    min: Option<f64>,
    max: Option<f64>,
    description: impl Into<String>,
    get: impl Fn(&M) -> f64 + Send + Sync + 'static,
    set: impl Fn(&mut M, f64) -> Result<(), String> + Send + Sync + 'static,
) -> Variable<M> {
    Variable {
        name,
        vr,
        causality: Causality::Input,
        variability: Variability::Continuous,
        description: description.into(),
        access: Access::Real {
            get: Arc::new(get),
            set: Some(Arc::new(set)),
            start: Some(start),
            unit,
            min,
            max,
        },
        depends_on: Vec::new(),
    }
}

/// A continuous real output (calculated, no start value).
pub fn real_output<M: 'static>(
    name: &'static str,
    vr: u32,
    unit: &'static str,
    description: impl Into<String>,
    get: impl Fn(&M) -> f64 + Send + Sync + 'static,
    depends_on: Vec<u32>,
) -> Variable<M> {
    Variable {
        name,
        vr,
        causality: Causality::Output,
        variability: Variability::Continuous,
        description: description.into(),
        access: Access::Real {
            get: Arc::new(get),
            set: None,
            start: None,
            unit,
            min: None,
            max: None,
        },
        depends_on,
    }
}

/// A boolean output (discrete, calculated).
pub fn bool_output<M: 'static>(
    name: &'static str,
    vr: u32,
    description: impl Into<String>,
    get: impl Fn(&M) -> bool + Send + Sync + 'static,
) -> Variable<M> {
    Variable {
        name,
        vr,
        causality: Causality::Output,
        variability: Variability::Discrete,
        description: description.into(),
        access: Access::Boolean {
            get: Arc::new(get),
            set: None,
            start: None,
        },
        depends_on: Vec::new(),
    }
}

/// An integer parameter (fixed).
#[allow(clippy::too_many_arguments)]
pub fn int_param<M: 'static>(
    name: &'static str,
    vr: u32,
    start: i32,
    min: Option<i32>,
    max: Option<i32>,
    description: impl Into<String>,
    get: impl Fn(&M) -> i32 + Send + Sync + 'static,
    set: impl Fn(&mut M, i32) -> Result<(), String> + Send + Sync + 'static,
) -> Variable<M> {
    Variable {
        name,
        vr,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        description: description.into(),
        access: Access::Integer {
            get: Arc::new(get),
            set: Some(Arc::new(set)),
            start: Some(start),
            min,
            max,
        },
        depends_on: Vec::new(),
    }
}

/// An integer output (discrete, calculated; no direct feedthrough).
pub fn int_output<M: 'static>(
    name: &'static str,
    vr: u32,
    description: impl Into<String>,
    get: impl Fn(&M) -> i32 + Send + Sync + 'static,
) -> Variable<M> {
    Variable {
        name,
        vr,
        causality: Causality::Output,
        variability: Variability::Discrete,
        description: description.into(),
        access: Access::Integer {
            get: Arc::new(get),
            set: None,
            start: None,
            min: None,
            max: None,
        },
        depends_on: Vec::new(),
    }
}
