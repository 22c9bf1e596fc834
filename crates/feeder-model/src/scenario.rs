//! Scenario files (`models/*.toml`): parsed with serde (`deny_unknown_fields`), validated once
//! into the typed structs of this module. The physics never sees raw strings or degrees.
//!
//! Layout of a scenario file (every key carries its unit in its name):
//!
//! | table | required | content |
//! |---|---|---|
//! | `[meta]` | yes | `name`, `description` |
//! | `[outlet]` | yes | the hopper outlet as measured on site (reference-data §5): capacity case |
//! | `[material]` | yes | bulk solid properties (reference-data §2) |
//! | `[feeder]` | no | belt feeder design data (reference-data §1, seed Table 7) |
//! | `[hopper]` | no | hopper geometry and Roberts factors (reference-data §2) |
//! | `[resistance]` | no | DIN 22101 / ISO 5048 inputs, each coefficient with its source |
//! | `[design]` | no | safety factor, drive efficiencies, installed power (seed 8.5) |
//! | `[site]` | no | site current readings of seed 9.4 |
//! | `[seed]` | no | figures the case study prints for this scenario (comparison only) |
//! | `drive_file` | no | drivetrain data sheet, relative to the scenario (default `drive_110kw.toml`) |
//!
//! Tables that later issues need (`[dem]`, `[drive]`…) are added as further `Option` fields of
//! [`RawScenario`] and [`Scenario`]; a file without them stays valid.

use std::fmt;
use std::path::{Path, PathBuf};

use serde::Deserialize;

mod raw;
mod validate;

pub use raw::*;

/// Default drivetrain data-sheet file name, resolved relative to the scenario file.
pub const DEFAULT_DRIVE_FILE: &str = "drive_110kw.toml";

/// A scenario file shipped inside the binary (`include_str!`), usable from any directory.
#[derive(Debug, Clone, Copy)]
pub struct Builtin {
    /// Path of the file in the repository, e.g. `models/cv014.toml`.
    pub file: &'static str,
    /// The file's text.
    pub text: &'static str,
}

/// The built-in scenarios, in reference-data §5 order (before alteration, after alteration, CV404).
pub const BUILTINS: [Builtin; 3] = [
    Builtin {
        file: "models/cv013_before.toml",
        text: include_str!("../../../models/cv013_before.toml"),
    },
    Builtin {
        file: "models/cv014.toml",
        text: include_str!("../../../models/cv014.toml"),
    },
    Builtin {
        file: "models/cv404.toml",
        text: include_str!("../../../models/cv404.toml"),
    },
];

/// The default scenario: CV014 after alteration.
pub const DEFAULT_BUILTIN: &str = "models/cv014.toml";

/// Everything that can be wrong with a scenario file. Each variant names the file; validation
/// errors also name the key path (`hopper.half_angle_deg`).
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario {file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// TOML syntax error, unknown key, missing key or wrong type (toml/serde message, which
    /// names the key and shows the line).
    #[error("scenario {file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// The parser's message.
        message: String,
    },
    /// A value outside its physical range.
    #[error("scenario {file}: `{key}` = {value}: {reason}")]
    Invalid {
        /// The file.
        file: String,
        /// Key path, e.g. `feeder.length_m`.
        key: String,
        /// The offending value as written.
        value: String,
        /// What is required.
        reason: String,
    },
    /// An optional table is needed for the requested calculation.
    #[error("scenario {file}: no [{table}] table, needed for {purpose}")]
    MissingTable {
        /// The file.
        file: String,
        /// Table name.
        table: String,
        /// What needed it.
        purpose: String,
    },
    /// No built-in scenario of that name.
    #[error(
        "no built-in scenario {0:?} (known: models/cv013_before.toml, models/cv014.toml, models/cv404.toml)"
    )]
    UnknownBuiltin(String),
}

/// Result alias of this module.
pub type Result<T> = std::result::Result<T, ScenarioError>;

// ------------------------------------------------------------------------------------------
// Typed structs: SI units, angles in radians.
// ------------------------------------------------------------------------------------------

/// Where a scenario came from.
#[derive(Debug, Clone, PartialEq)]
pub enum Origin {
    /// A file on disk.
    File(PathBuf),
    /// A scenario embedded in the binary (its repository path).
    Builtin(&'static str),
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::File(p) => write!(f, "{}", p.display()),
            Origin::Builtin(name) => write!(f, "built-in {name}"),
        }
    }
}

/// Case name and description.
#[derive(Debug, Clone)]
pub struct Meta {
    /// Short case name.
    pub name: String,
    /// Free text.
    pub description: String,
}

/// Belt feeder design data (SI).
#[derive(Debug, Clone)]
pub struct Feeder {
    /// Centre distance L, m.
    pub length_m: f64,
    /// Lift H, m.
    pub lift_m: f64,
    /// Inclination θ = asin(lift/length), rad.
    pub inclination_rad: f64,
    /// Belt width B, m.
    pub belt_width_m: f64,
    /// Belt speed v used in calculations, m/s.
    pub belt_speed_m_s: f64,
    /// Nominal belt speed, m/s.
    pub nominal_belt_speed_m_s: f64,
    /// Design capacity, kg/s (t/h ÷ 3.6).
    pub design_capacity_kg_s: f64,
    /// Belt mass m'B, kg/m.
    pub belt_mass_kg_m: f64,
    /// Belt thickness, m.
    pub belt_thickness_m: f64,
    /// Carry idler rotating mass per metre, kg/m.
    pub carry_idler_mass_kg_m: f64,
    /// Return idler rotating mass per metre, kg/m.
    pub return_idler_mass_kg_m: f64,
    /// Drive pulley diameter, m.
    pub pulley_diameter_m: f64,
}

/// Hopper geometry and Roberts / AS 3774 factors (reference-data §2).
#[derive(Debug, Clone)]
pub struct Hopper {
    /// Lh, hopper (outlet) length along the belt, m.
    pub length_m: f64,
    /// Hh, hopper height, m.
    pub height_m: f64,
    /// D, diameter or width of the bin, m.
    pub diameter_m: f64,
    /// α, hopper half-angle, rad.
    pub half_angle_rad: f64,
    /// BF, front (outlet) width, m.
    pub front_width_m: f64,
    /// Bs, width between skirts, m.
    pub skirt_width_m: f64,
    /// H, height of material in contact with vertical walls, m.
    pub wall_contact_height_m: f64,
    /// Kj, bin pressure ratio.
    pub pressure_ratio_kj: f64,
    /// m: 0 plane flow, 1 conical hopper.
    pub hopper_factor_m: f64,
    /// mc: 0 rectangular, 1 square or circular bin.
    pub bin_factor_mc: f64,
    /// ms: 0 rectangular, 1 conical surcharge.
    pub surcharge_factor_ms: f64,
}

/// Bulk solid properties (SI, radians).
#[derive(Debug, Clone)]
pub struct Material {
    /// ρe, bulk density in the hopper, kg/m³.
    pub hopper_bulk_density_kg_m3: f64,
    /// γ, bulk specific weight, N/m³.
    pub specific_weight_n_m3: f64,
    /// φr, angle of repose, rad.
    pub repose_angle_rad: f64,
    /// φw, wall friction angle, rad.
    pub wall_friction_angle_rad: f64,
    /// δ, effective angle of internal friction, rad.
    pub effective_friction_angle_rad: f64,
    /// ψ, release angle, rad.
    pub release_angle_rad: f64,
    /// μ of Method 1 (Bridgestone), 0.4 for coal.
    pub belt_friction_mu: f64,
    /// Site bulk density on the belt, kg/m³.
    pub site_bulk_density_kg_m3: f64,
}

/// The hopper outlet as measured (reference-data §5).
#[derive(Debug, Clone)]
pub struct Outlet {
    /// Front height to belt, m.
    pub front_height_m: f64,
    /// Outlet width inside liners, m.
    pub outlet_width_m: f64,
    /// Side height to belt, m.
    pub side_height_m: f64,
    /// Skirt width inside liners, m.
    pub skirt_width_m: f64,
    /// Belt speed, m/s.
    pub belt_speed_m_s: f64,
    /// Bulk density, kg/m³.
    pub bulk_density_kg_m3: f64,
    /// Measured capacity, kg/s.
    pub measured_capacity_kg_s: Option<f64>,
}

/// A coefficient and the source of its value.
#[derive(Debug, Clone)]
pub struct Coefficient {
    /// Value (SI).
    pub value: f64,
    /// Source.
    pub source: String,
}

/// How the secondary resistances FN are obtained.
#[derive(Debug, Clone)]
pub enum Secondary {
    /// Sum of DIN 22101 terms: feed acceleration, skirt friction in the acceleration zone,
    /// wrap and bearing resistance of the pulleys.
    Explicit,
    /// FN = (C − 1)·FH (ISO 5048 / DIN 22101 coefficient C; meant for L ≥ 80 m).
    Coefficient(Coefficient),
}

/// A pulley's wrap and bearing data.
#[derive(Debug, Clone)]
pub struct Pulley {
    /// Name.
    pub name: String,
    /// Diameter, m.
    pub diameter_m: f64,
    /// Bearing diameter, m.
    pub shaft_diameter_m: f64,
    /// Mean belt tension, N.
    pub mean_tension_n: f64,
    /// Bearing load, N.
    pub bearing_load_n: f64,
    /// Source of the estimates.
    pub source: String,
}

/// A belt cleaner.
#[derive(Debug, Clone)]
pub struct Cleaner {
    /// Name.
    pub name: String,
    /// Contact area, m².
    pub contact_area_m2: f64,
    /// Contact pressure, Pa.
    pub pressure_pa: f64,
    /// μ3.
    pub friction_mu3: f64,
    /// Source.
    pub source: String,
}

/// A plough.
#[derive(Debug, Clone)]
pub struct Plough {
    /// Name.
    pub name: String,
    /// Resistance per metre of belt width, N/m.
    pub resistance_n_per_m: f64,
    /// Source.
    pub source: String,
}

/// DIN 22101 / ISO 5048 resistance inputs.
#[derive(Debug, Clone)]
pub struct ResistanceInputs {
    /// f.
    pub friction_factor_f: Coefficient,
    /// v0, m/s.
    pub feed_speed_m_s: Coefficient,
    /// μ1.
    pub accel_friction_mu1: Coefficient,
    /// μ2.
    pub skirt_friction_mu2: Coefficient,
    /// Bulk density for the skirt friction, kg/m³.
    pub bulk_density_kg_m3: Coefficient,
    /// Skirt length outside the hopper, m.
    pub skirt_length_m: Coefficient,
    /// Secondary resistances.
    pub secondary: Secondary,
    /// Pulleys.
    pub pulleys: Vec<Pulley>,
    /// Cleaners.
    pub cleaners: Vec<Cleaner>,
    /// Ploughs.
    pub ploughs: Vec<Plough>,
    /// Given total, N, with its source.
    pub override_n: Option<(f64, String)>,
}

/// Design factors of seed 8.4.3 / 8.5.
#[derive(Debug, Clone)]
pub struct Design {
    /// Safety factor on the selected shear.
    pub safety_factor: f64,
    /// ηc.
    pub coupling_efficiency: f64,
    /// ηg.
    pub gearbox_efficiency: f64,
    /// Installed power, W.
    pub installed_power_w: f64,
    /// ηT as printed by the case study (seed chain only).
    pub printed_total_efficiency: Option<f64>,
}

/// Site readings of seed 9.4.
#[derive(Debug, Clone)]
pub struct Site {
    /// V line-line, V.
    pub line_voltage_v: f64,
    /// Start-up current, A.
    pub startup_current_a: f64,
    /// Empty-running current, A.
    pub empty_current_a: f64,
    /// cos φ.
    pub power_factor: f64,
    /// ηc.
    pub coupling_efficiency: f64,
    /// ηg.
    pub gearbox_efficiency: f64,
    /// Belt speed, m/s.
    pub belt_speed_m_s: f64,
    /// Printed start-up power, W.
    pub printed_startup_power_w: Option<f64>,
    /// Printed empty-running power, W.
    pub printed_empty_power_w: Option<f64>,
}

/// A validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Where it came from.
    pub origin: Origin,
    /// `[meta]`.
    pub meta: Meta,
    /// `[feeder]`.
    pub feeder: Option<Feeder>,
    /// `[hopper]`.
    pub hopper: Option<Hopper>,
    /// `[material]`.
    pub material: Material,
    /// `[outlet]`.
    pub outlet: Outlet,
    /// `[resistance]`.
    pub resistance: Option<ResistanceInputs>,
    /// `[design]`.
    pub design: Option<Design>,
    /// `[site]`.
    pub site: Option<Site>,
    /// `[seed]` (comparison figures; empty if absent).
    pub seed: SeedFigures,
    /// Drivetrain data sheet: for a file, resolved relative to the scenario's directory; for a
    /// built-in, relative to the repository (`models/drive_110kw.toml`). Not parsed here.
    pub drive_file: PathBuf,
    /// `[dem]` (range-checked; defaults resolved by `feeder_dem::DemSettings`).
    pub dem: Option<crate::dem_table::DemTable>,
}

// ------------------------------------------------------------------------------------------
// Loading and validation.
// ------------------------------------------------------------------------------------------

impl Scenario {
    /// Read and validate a scenario file.
    pub fn load(path: &Path) -> Result<Scenario> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: path.display().to_string(),
            source,
        })?;
        Scenario::from_toml(&text, Origin::File(path.to_path_buf()))
    }

    /// The built-in scenario with repository path `file` (e.g. `models/cv014.toml`).
    pub fn builtin(file: &str) -> Result<Scenario> {
        let b = BUILTINS
            .iter()
            .find(|b| b.file == file)
            .ok_or_else(|| ScenarioError::UnknownBuiltin(file.to_string()))?;
        Scenario::from_toml(b.text, Origin::Builtin(b.file))
    }

    /// The default scenario, CV014 after alteration (embedded).
    pub fn default_builtin() -> Result<Scenario> {
        Scenario::builtin(DEFAULT_BUILTIN)
    }

    /// All built-in scenarios in reference-data §5 order.
    pub fn builtins() -> Result<Vec<Scenario>> {
        BUILTINS
            .iter()
            .map(|b| Scenario::from_toml(b.text, Origin::Builtin(b.file)))
            .collect()
    }

    /// Parse and validate TOML text; `origin` names the file in errors and resolves
    /// `drive_file`.
    pub fn from_toml(text: &str, origin: Origin) -> Result<Scenario> {
        let file = origin.to_string();
        let raw: RawScenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: file.clone(),
            message: e.to_string().trim_end().to_string(),
        })?;
        raw.validate(origin)
    }

    /// The file name used in messages.
    pub fn file(&self) -> String {
        self.origin.to_string()
    }

    fn missing(&self, table: &str, purpose: &str) -> ScenarioError {
        ScenarioError::MissingTable {
            file: self.file(),
            table: table.to_string(),
            purpose: purpose.to_string(),
        }
    }

    /// `[feeder]` or an error naming the purpose.
    pub fn require_feeder(&self, purpose: &str) -> Result<&Feeder> {
        self.feeder
            .as_ref()
            .ok_or_else(|| self.missing("feeder", purpose))
    }

    /// `[hopper]` or an error naming the purpose.
    pub fn require_hopper(&self, purpose: &str) -> Result<&Hopper> {
        self.hopper
            .as_ref()
            .ok_or_else(|| self.missing("hopper", purpose))
    }

    /// `[resistance]` or an error naming the purpose.
    pub fn require_resistance(&self, purpose: &str) -> Result<&ResistanceInputs> {
        self.resistance
            .as_ref()
            .ok_or_else(|| self.missing("resistance", purpose))
    }

    /// `[design]` or an error naming the purpose.
    pub fn require_design(&self, purpose: &str) -> Result<&Design> {
        self.design
            .as_ref()
            .ok_or_else(|| self.missing("design", purpose))
    }

    /// `[site]` or an error naming the purpose.
    pub fn require_site(&self, purpose: &str) -> Result<&Site> {
        self.site
            .as_ref()
            .ok_or_else(|| self.missing("site", purpose))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_parse() {
        crate::test_support::workspace_cwd();
        for s in Scenario::builtins().unwrap() {
            assert!(!s.meta.name.is_empty());
        }
    }

    #[test]
    fn builtin_drive_file_is_next_to_the_scenario() {
        crate::test_support::workspace_cwd();
        let s = Scenario::default_builtin().unwrap();
        assert_eq!(s.drive_file, Path::new("models/drive_110kw.toml"));
    }

    #[test]
    fn unknown_builtin_is_an_error() {
        crate::test_support::workspace_cwd();
        assert!(matches!(
            Scenario::builtin("models/nope.toml"),
            Err(ScenarioError::UnknownBuiltin(_))
        ));
    }
}
