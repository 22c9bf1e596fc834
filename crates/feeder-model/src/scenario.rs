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
// Raw (serde) structs: exactly the file's keys, units in names.
// ------------------------------------------------------------------------------------------

/// The file as written. Use [`Scenario::from_toml`] instead of this directly.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScenario {
    /// Drivetrain data sheet path relative to the scenario file.
    pub drive_file: Option<String>,
    /// `[meta]`.
    pub meta: RawMeta,
    /// `[feeder]`.
    pub feeder: Option<RawFeeder>,
    /// `[hopper]`.
    pub hopper: Option<RawHopper>,
    /// `[material]`.
    pub material: RawMaterial,
    /// `[outlet]`.
    pub outlet: RawOutlet,
    /// `[resistance]`.
    pub resistance: Option<RawResistance>,
    /// `[design]`.
    pub design: Option<RawDesign>,
    /// `[site]`.
    pub site: Option<RawSite>,
    /// `[seed]`.
    pub seed: Option<SeedFigures>,
    /// `[dem]`: DEM feeder model settings, see [`crate::dem_table::DemTable`].
    pub dem: Option<crate::dem_table::DemTable>,
}

/// `[meta]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMeta {
    /// Short case name, e.g. "CV014 after alteration".
    pub name: String,
    /// Free text.
    pub description: String,
}

/// `[feeder]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawFeeder {
    /// Centre distance, m.
    pub length_m: f64,
    /// Lift head to tail, m.
    pub lift_m: f64,
    /// Belt width, m.
    pub belt_width_m: f64,
    /// Belt speed used in the calculations, m/s.
    pub belt_speed_m_s: f64,
    /// Nominal belt speed on the data sheet, m/s.
    pub nominal_belt_speed_m_s: f64,
    /// Design capacity, t/h.
    pub design_capacity_tph: f64,
    /// Belt mass per metre, kg/m.
    pub belt_mass_kg_m: f64,
    /// Belt thickness, m.
    pub belt_thickness_m: f64,
    /// Rotating mass of carry idlers per metre of feeder, kg/m.
    pub carry_idler_mass_kg_m: f64,
    /// Rotating mass of return idlers per metre of feeder, kg/m.
    pub return_idler_mass_kg_m: f64,
    /// Drive pulley diameter, m.
    pub pulley_diameter_m: f64,
}

/// `[hopper]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawHopper {
    /// Lh, m.
    pub length_m: f64,
    /// Hh, m.
    pub height_m: f64,
    /// D, m.
    pub diameter_m: f64,
    /// α, degrees.
    pub half_angle_deg: f64,
    /// BF, m.
    pub front_width_m: f64,
    /// Bs, m.
    pub skirt_width_m: f64,
    /// H, m.
    pub wall_contact_height_m: f64,
    /// Kj.
    pub pressure_ratio_kj: f64,
    /// m (0 plane flow, 1 conical).
    pub hopper_factor_m: u8,
    /// mc (0 rectangular, 1 square/circular).
    pub bin_factor_mc: u8,
    /// ms (0 rectangular, 1 conical surcharge).
    pub surcharge_factor_ms: u8,
}

/// `[material]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMaterial {
    /// ρe, kg/m³.
    pub hopper_bulk_density_kg_m3: f64,
    /// γ, N/m³.
    pub specific_weight_n_m3: f64,
    /// φr, degrees.
    pub repose_angle_deg: f64,
    /// φw, degrees.
    pub wall_friction_angle_deg: f64,
    /// δ, degrees.
    pub effective_friction_angle_deg: f64,
    /// ψ, degrees.
    pub release_angle_deg: f64,
    /// Method 1 belt friction μ.
    pub belt_friction_mu: f64,
    /// Bulk density on the belt as measured on site, kg/m³.
    pub site_bulk_density_kg_m3: f64,
}

/// `[outlet]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOutlet {
    /// Hopper front to top of belt, m.
    pub front_height_m: f64,
    /// Hopper outlet width inside liners, m.
    pub outlet_width_m: f64,
    /// Hopper sides to top of belt, m.
    pub side_height_m: f64,
    /// Skirt plates inside liners, m.
    pub skirt_width_m: f64,
    /// Belt speed, m/s.
    pub belt_speed_m_s: f64,
    /// Bulk density, kg/m³.
    pub bulk_density_kg_m3: f64,
    /// Measured capacity, t/h.
    pub measured_capacity_tph: Option<f64>,
}

/// A coefficient with the source of its value, as written in the file:
/// `friction_factor_f = { value = 0.030, source = "DIN 22101 …" }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCoefficient {
    /// The value.
    pub value: f64,
    /// Where the value comes from.
    pub source: String,
}

/// `[resistance]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawResistance {
    /// DIN 22101 fictitious friction factor f.
    pub friction_factor_f: RawCoefficient,
    /// Speed of the material along the belt when it arrives, m/s.
    pub feed_speed_m_s: RawCoefficient,
    /// μ1, material–belt friction in the acceleration zone.
    pub accel_friction_mu1: RawCoefficient,
    /// μ2, material–skirt-plate friction.
    pub skirt_friction_mu2: RawCoefficient,
    /// Bulk density for the resistance calculation (skirt friction), kg/m³.
    pub bulk_density_kg_m3: RawCoefficient,
    /// Length of skirt plates outside the hopper, m.
    pub skirt_length_m: RawCoefficient,
    /// "explicit" (default) or "coefficient" (FN = (C − 1)·FH).
    pub secondary_method: Option<String>,
    /// C for `secondary_method = "coefficient"`.
    pub coefficient_c: Option<RawCoefficient>,
    /// Pulleys (wrap and bearing resistance).
    #[serde(default)]
    pub pulleys: Vec<RawPulley>,
    /// Belt cleaners (scrapers).
    #[serde(default)]
    pub cleaners: Vec<RawCleaner>,
    /// Ploughs.
    #[serde(default)]
    pub ploughs: Vec<RawPlough>,
    /// Given total instead of the DIN 22101 estimate, kN.
    pub override_kn: Option<f64>,
    /// Where the override comes from.
    pub override_source: Option<String>,
}

/// `[[resistance.pulleys]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPulley {
    /// Name.
    pub name: String,
    /// Pulley diameter, m.
    pub diameter_m: f64,
    /// Bearing (shaft) diameter, m.
    pub shaft_diameter_m: f64,
    /// Mean belt tension at the pulley, kN (estimate).
    pub mean_tension_kn: f64,
    /// Vector sum of belt tensions and pulley weight on the bearings, kN (estimate).
    pub bearing_load_kn: f64,
    /// Source of the tension estimates.
    pub source: String,
}

/// `[[resistance.cleaners]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawCleaner {
    /// Name.
    pub name: String,
    /// Contact area blade–belt, m².
    pub contact_area_m2: f64,
    /// Contact pressure, Pa.
    pub pressure_pa: f64,
    /// μ3 blade–belt friction.
    pub friction_mu3: f64,
    /// Source.
    pub source: String,
}

/// `[[resistance.ploughs]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPlough {
    /// Name.
    pub name: String,
    /// Resistance per metre of belt width, N/m.
    pub resistance_n_per_m: f64,
    /// Source.
    pub source: String,
}

/// `[design]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDesign {
    /// Safety factor on the selected shear.
    pub safety_factor: f64,
    /// Fluid coupling efficiency.
    pub coupling_efficiency: f64,
    /// Gearbox efficiency.
    pub gearbox_efficiency: f64,
    /// Installed motor power, kW.
    pub installed_power_kw: f64,
    /// Total efficiency as the case study printed it (0.93 for "93 %"); the seed chain
    /// divides by it.
    pub printed_total_efficiency: Option<f64>,
}

/// `[site]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawSite {
    /// Line-line voltage, V.
    pub line_voltage_v: f64,
    /// Current during start-up (clamp meter), A.
    pub startup_current_a: f64,
    /// Current running empty, A.
    pub empty_current_a: f64,
    /// Power factor assumed for both readings.
    pub power_factor: f64,
    /// Fluid coupling efficiency.
    pub coupling_efficiency: f64,
    /// Gearbox efficiency.
    pub gearbox_efficiency: f64,
    /// Belt speed, m/s.
    pub belt_speed_m_s: f64,
    /// Start-up power printed by the case study, kW.
    pub printed_startup_power_kw: Option<f64>,
    /// Empty-running power printed by the case study, kW.
    pub printed_empty_power_kw: Option<f64>,
}

/// `[seed]`: figures the case study prints for this scenario. Only shown in the seed column;
/// never an input.
#[derive(Debug, Clone, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SeedFigures {
    /// Method 1 shear, kN.
    pub method1_kn: Option<f64>,
    /// Method 2 shear, kN.
    pub method2_kn: Option<f64>,
    /// Design shear (× safety factor), kN.
    pub design_shear_kn: Option<f64>,
    /// Conveyor resistances, kN.
    pub conveyor_resistance_kn: Option<f64>,
    /// Fe max, kN.
    pub fe_max_kn: Option<f64>,
    /// Absorbed power, kW.
    pub absorbed_power_kw: Option<f64>,
    /// Total drive efficiency as printed (8.5).
    pub total_efficiency: Option<f64>,
    /// Motor power, kW.
    pub motor_power_kw: Option<f64>,
    /// Site total system efficiency (9.4).
    pub site_total_efficiency: Option<f64>,
    /// Site start-up force, kN.
    pub site_startup_force_kn: Option<f64>,
    /// Site empty-running force, kN.
    pub site_empty_force_kn: Option<f64>,
    /// Site shear by difference, kN.
    pub site_shear_kn: Option<f64>,
    /// Table 16 "conveyor resistances, site", kN.
    pub table16_site_resistance_kn: Option<f64>,
    /// Table 16 "site total", kN.
    pub table16_site_total_kn: Option<f64>,
    /// Plug-flow capacity estimate (reference-data §5), t/h.
    pub capacity_estimate_tph: Option<f64>,
}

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

/// Range checks that name the file and key.
struct Check<'a> {
    file: &'a str,
}

impl Check<'_> {
    fn err(&self, key: &str, value: impl fmt::Display, reason: &str) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.to_string(),
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }

    fn finite(&self, key: &str, x: f64) -> Result<f64> {
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.err(key, x, "must be a finite number"))
        }
    }

    fn positive(&self, key: &str, x: f64) -> Result<f64> {
        if self.finite(key, x)? > 0.0 {
            Ok(x)
        } else {
            Err(self.err(key, x, "must be > 0"))
        }
    }

    fn non_negative(&self, key: &str, x: f64) -> Result<f64> {
        if self.finite(key, x)? >= 0.0 {
            Ok(x)
        } else {
            Err(self.err(key, x, "must be ≥ 0"))
        }
    }

    /// An angle in degrees in [0, 90) (or (0, 90) if `strict`), returned in radians.
    fn angle(&self, key: &str, deg: f64, strict: bool) -> Result<f64> {
        self.finite(key, deg)?;
        let low_ok = if strict { deg > 0.0 } else { deg >= 0.0 };
        if !low_ok || deg >= 90.0 {
            let reason = if strict {
                "angle must be > 0° and < 90°"
            } else {
                "angle must be ≥ 0° and < 90°"
            };
            return Err(self.err(key, deg, reason));
        }
        Ok(deg.to_radians())
    }

    fn efficiency(&self, key: &str, x: f64) -> Result<f64> {
        if self.finite(key, x)? > 0.0 && x <= 1.0 {
            Ok(x)
        } else {
            Err(self.err(key, x, "efficiency must be in (0, 1]"))
        }
    }

    fn flag01(&self, key: &str, x: u8) -> Result<f64> {
        match x {
            0 | 1 => Ok(f64::from(x)),
            _ => Err(self.err(key, x, "must be 0 or 1")),
        }
    }

    fn coefficient(&self, key: &str, c: &RawCoefficient, positive: bool) -> Result<Coefficient> {
        let k = format!("{key}.value");
        let value = if positive {
            self.positive(&k, c.value)?
        } else {
            self.non_negative(&k, c.value)?
        };
        Ok(Coefficient {
            value,
            source: c.source.clone(),
        })
    }
}

impl RawScenario {
    /// Validate into a [`Scenario`].
    pub fn validate(self, origin: Origin) -> Result<Scenario> {
        let file = origin.to_string();
        let c = Check { file: &file };

        let feeder = self.feeder.map(|f| f.validate(&c)).transpose()?;
        let hopper = self.hopper.map(|h| h.validate(&c)).transpose()?;
        let material = self.material.validate(&c)?;
        let outlet = self.outlet.validate(&c)?;
        let resistance = self.resistance.map(|r| r.validate(&c)).transpose()?;
        let design = self.design.map(|d| d.validate(&c)).transpose()?;
        let site = self.site.map(|s| s.validate(&c)).transpose()?;
        if let Some(d) = &self.dem {
            d.check().map_err(|e| c.err(&e.key, e.value, &e.reason))?;
        }

        if let (Some(f), Some(h)) = (&feeder, &hopper)
            && h.length_m > f.length_m
        {
            return Err(c.err(
                "hopper.length_m",
                h.length_m,
                &format!(
                    "hopper longer than the feeder (feeder.length_m = {})",
                    f.length_m
                ),
            ));
        }
        if let (Some(f), Some(r)) = (&feeder, &resistance)
            && r.skirt_length_m.value > f.length_m
        {
            return Err(c.err(
                "resistance.skirt_length_m.value",
                r.skirt_length_m.value,
                &format!(
                    "skirts longer than the feeder (feeder.length_m = {})",
                    f.length_m
                ),
            ));
        }

        let drive_name = self
            .drive_file
            .unwrap_or_else(|| DEFAULT_DRIVE_FILE.to_string());
        if drive_name.trim().is_empty() {
            return Err(c.err("drive_file", "\"\"", "must name a file"));
        }
        let drive_file = match &origin {
            Origin::File(p) => p
                .parent()
                .unwrap_or_else(|| Path::new(""))
                .join(&drive_name),
            Origin::Builtin(b) => Path::new(b)
                .parent()
                .unwrap_or_else(|| Path::new(""))
                .join(&drive_name),
        };

        Ok(Scenario {
            origin,
            meta: Meta {
                name: self.meta.name,
                description: self.meta.description,
            },
            feeder,
            hopper,
            material,
            outlet,
            resistance,
            design,
            site,
            seed: self.seed.unwrap_or_default(),
            drive_file,
            dem: self.dem,
        })
    }
}

impl RawFeeder {
    fn validate(self, c: &Check) -> Result<Feeder> {
        let length_m = c.positive("feeder.length_m", self.length_m)?;
        let lift_m = c.finite("feeder.lift_m", self.lift_m)?;
        if lift_m.abs() >= length_m {
            return Err(c.err(
                "feeder.lift_m",
                lift_m,
                "|lift| must be smaller than feeder.length_m",
            ));
        }
        Ok(Feeder {
            length_m,
            lift_m,
            inclination_rad: (lift_m / length_m).asin(),
            belt_width_m: c.positive("feeder.belt_width_m", self.belt_width_m)?,
            belt_speed_m_s: c.positive("feeder.belt_speed_m_s", self.belt_speed_m_s)?,
            nominal_belt_speed_m_s: c
                .positive("feeder.nominal_belt_speed_m_s", self.nominal_belt_speed_m_s)?,
            design_capacity_kg_s: c
                .positive("feeder.design_capacity_tph", self.design_capacity_tph)?
                / 3.6,
            belt_mass_kg_m: c.positive("feeder.belt_mass_kg_m", self.belt_mass_kg_m)?,
            belt_thickness_m: c.positive("feeder.belt_thickness_m", self.belt_thickness_m)?,
            carry_idler_mass_kg_m: c
                .non_negative("feeder.carry_idler_mass_kg_m", self.carry_idler_mass_kg_m)?,
            return_idler_mass_kg_m: c
                .non_negative("feeder.return_idler_mass_kg_m", self.return_idler_mass_kg_m)?,
            pulley_diameter_m: c.positive("feeder.pulley_diameter_m", self.pulley_diameter_m)?,
        })
    }
}

impl RawHopper {
    fn validate(self, c: &Check) -> Result<Hopper> {
        let h = Hopper {
            length_m: c.positive("hopper.length_m", self.length_m)?,
            height_m: c.positive("hopper.height_m", self.height_m)?,
            diameter_m: c.positive("hopper.diameter_m", self.diameter_m)?,
            half_angle_rad: c.angle("hopper.half_angle_deg", self.half_angle_deg, true)?,
            front_width_m: c.positive("hopper.front_width_m", self.front_width_m)?,
            skirt_width_m: c.positive("hopper.skirt_width_m", self.skirt_width_m)?,
            wall_contact_height_m: c
                .non_negative("hopper.wall_contact_height_m", self.wall_contact_height_m)?,
            pressure_ratio_kj: c.positive("hopper.pressure_ratio_kj", self.pressure_ratio_kj)?,
            hopper_factor_m: c.flag01("hopper.hopper_factor_m", self.hopper_factor_m)?,
            bin_factor_mc: c.flag01("hopper.bin_factor_mc", self.bin_factor_mc)?,
            surcharge_factor_ms: c
                .flag01("hopper.surcharge_factor_ms", self.surcharge_factor_ms)?,
        };
        if h.front_width_m >= h.diameter_m {
            return Err(c.err(
                "hopper.front_width_m",
                h.front_width_m,
                "outlet must be narrower than the bin (hopper.diameter_m)",
            ));
        }
        Ok(h)
    }
}

impl RawMaterial {
    fn validate(self, c: &Check) -> Result<Material> {
        let rho = c.positive(
            "material.hopper_bulk_density_kg_m3",
            self.hopper_bulk_density_kg_m3,
        )?;
        let gamma = c.positive("material.specific_weight_n_m3", self.specific_weight_n_m3)?;
        // γ and ρe·g are both given by the seed (8826 vs 900·9.81 = 8829 N/m³); a large
        // mismatch is a typo in one of them.
        if ((gamma - rho * 9.81) / (rho * 9.81)).abs() > 0.05 {
            return Err(c.err(
                "material.specific_weight_n_m3",
                gamma,
                &format!(
                    "differs by more than 5 % from hopper_bulk_density_kg_m3 · g = {:.0}",
                    rho * 9.81
                ),
            ));
        }
        let m = Material {
            hopper_bulk_density_kg_m3: rho,
            specific_weight_n_m3: gamma,
            repose_angle_rad: c.angle("material.repose_angle_deg", self.repose_angle_deg, true)?,
            wall_friction_angle_rad: c.angle(
                "material.wall_friction_angle_deg",
                self.wall_friction_angle_deg,
                true,
            )?,
            effective_friction_angle_rad: c.angle(
                "material.effective_friction_angle_deg",
                self.effective_friction_angle_deg,
                true,
            )?,
            release_angle_rad: c.angle(
                "material.release_angle_deg",
                self.release_angle_deg,
                false,
            )?,
            belt_friction_mu: c.positive("material.belt_friction_mu", self.belt_friction_mu)?,
            site_bulk_density_kg_m3: c.positive(
                "material.site_bulk_density_kg_m3",
                self.site_bulk_density_kg_m3,
            )?,
        };
        if m.wall_friction_angle_rad >= m.effective_friction_angle_rad {
            return Err(c.err(
                "material.wall_friction_angle_deg",
                self.wall_friction_angle_deg,
                "must be smaller than material.effective_friction_angle_deg (Roberts' η needs \
                 sin φw / sin δ < 1)",
            ));
        }
        Ok(m)
    }
}

impl RawOutlet {
    fn validate(self, c: &Check) -> Result<Outlet> {
        Ok(Outlet {
            front_height_m: c.positive("outlet.front_height_m", self.front_height_m)?,
            outlet_width_m: c.positive("outlet.outlet_width_m", self.outlet_width_m)?,
            side_height_m: c.positive("outlet.side_height_m", self.side_height_m)?,
            skirt_width_m: c.positive("outlet.skirt_width_m", self.skirt_width_m)?,
            belt_speed_m_s: c.positive("outlet.belt_speed_m_s", self.belt_speed_m_s)?,
            bulk_density_kg_m3: c.positive("outlet.bulk_density_kg_m3", self.bulk_density_kg_m3)?,
            measured_capacity_kg_s: self
                .measured_capacity_tph
                .map(|x| {
                    c.positive("outlet.measured_capacity_tph", x)
                        .map(|x| x / 3.6)
                })
                .transpose()?,
        })
    }
}

impl RawResistance {
    fn validate(self, c: &Check) -> Result<ResistanceInputs> {
        let secondary = match self.secondary_method.as_deref().unwrap_or("explicit") {
            "explicit" => Secondary::Explicit,
            "coefficient" => {
                let raw = self.coefficient_c.as_ref().ok_or_else(|| {
                    c.err(
                        "resistance.coefficient_c",
                        "(missing)",
                        "required when secondary_method = \"coefficient\"",
                    )
                })?;
                let cc = c.coefficient("resistance.coefficient_c", raw, true)?;
                if cc.value < 1.0 {
                    return Err(c.err("resistance.coefficient_c.value", cc.value, "C must be ≥ 1"));
                }
                Secondary::Coefficient(cc)
            }
            other => {
                return Err(c.err(
                    "resistance.secondary_method",
                    format!("{other:?}"),
                    "must be \"explicit\" or \"coefficient\"",
                ));
            }
        };
        let mut pulleys = Vec::new();
        for (i, p) in self.pulleys.into_iter().enumerate() {
            let k = |s: &str| format!("resistance.pulleys[{i}].{s}");
            pulleys.push(Pulley {
                diameter_m: c.positive(&k("diameter_m"), p.diameter_m)?,
                shaft_diameter_m: c.positive(&k("shaft_diameter_m"), p.shaft_diameter_m)?,
                mean_tension_n: c.non_negative(&k("mean_tension_kn"), p.mean_tension_kn)? * 1e3,
                bearing_load_n: c.non_negative(&k("bearing_load_kn"), p.bearing_load_kn)? * 1e3,
                name: p.name,
                source: p.source,
            });
        }
        let mut cleaners = Vec::new();
        for (i, p) in self.cleaners.into_iter().enumerate() {
            let k = |s: &str| format!("resistance.cleaners[{i}].{s}");
            cleaners.push(Cleaner {
                contact_area_m2: c.positive(&k("contact_area_m2"), p.contact_area_m2)?,
                pressure_pa: c.positive(&k("pressure_pa"), p.pressure_pa)?,
                friction_mu3: c.positive(&k("friction_mu3"), p.friction_mu3)?,
                name: p.name,
                source: p.source,
            });
        }
        let mut ploughs = Vec::new();
        for (i, p) in self.ploughs.into_iter().enumerate() {
            let k = |s: &str| format!("resistance.ploughs[{i}].{s}");
            ploughs.push(Plough {
                resistance_n_per_m: c.positive(&k("resistance_n_per_m"), p.resistance_n_per_m)?,
                name: p.name,
                source: p.source,
            });
        }
        let override_n = match self.override_kn {
            None => None,
            Some(kn) => Some((
                c.positive("resistance.override_kn", kn)? * 1e3,
                self.override_source
                    .unwrap_or_else(|| "user override".to_string()),
            )),
        };
        Ok(ResistanceInputs {
            friction_factor_f: c.coefficient(
                "resistance.friction_factor_f",
                &self.friction_factor_f,
                true,
            )?,
            feed_speed_m_s: c.coefficient(
                "resistance.feed_speed_m_s",
                &self.feed_speed_m_s,
                false,
            )?,
            accel_friction_mu1: c.coefficient(
                "resistance.accel_friction_mu1",
                &self.accel_friction_mu1,
                true,
            )?,
            skirt_friction_mu2: c.coefficient(
                "resistance.skirt_friction_mu2",
                &self.skirt_friction_mu2,
                false,
            )?,
            bulk_density_kg_m3: c.coefficient(
                "resistance.bulk_density_kg_m3",
                &self.bulk_density_kg_m3,
                true,
            )?,
            skirt_length_m: c.coefficient(
                "resistance.skirt_length_m",
                &self.skirt_length_m,
                false,
            )?,
            secondary,
            pulleys,
            cleaners,
            ploughs,
            override_n,
        })
    }
}

impl RawDesign {
    fn validate(self, c: &Check) -> Result<Design> {
        let sf = c.positive("design.safety_factor", self.safety_factor)?;
        if sf < 1.0 {
            return Err(c.err("design.safety_factor", sf, "must be ≥ 1"));
        }
        Ok(Design {
            safety_factor: sf,
            coupling_efficiency: c
                .efficiency("design.coupling_efficiency", self.coupling_efficiency)?,
            gearbox_efficiency: c
                .efficiency("design.gearbox_efficiency", self.gearbox_efficiency)?,
            installed_power_w: c.positive("design.installed_power_kw", self.installed_power_kw)?
                * 1e3,
            printed_total_efficiency: self
                .printed_total_efficiency
                .map(|x| c.efficiency("design.printed_total_efficiency", x))
                .transpose()?,
        })
    }
}

impl RawSite {
    fn validate(self, c: &Check) -> Result<Site> {
        let pf = c.positive("site.power_factor", self.power_factor)?;
        if pf > 1.0 {
            return Err(c.err("site.power_factor", pf, "power factor must be in (0, 1]"));
        }
        Ok(Site {
            line_voltage_v: c.positive("site.line_voltage_v", self.line_voltage_v)?,
            startup_current_a: c.positive("site.startup_current_a", self.startup_current_a)?,
            empty_current_a: c.positive("site.empty_current_a", self.empty_current_a)?,
            power_factor: pf,
            coupling_efficiency: c
                .efficiency("site.coupling_efficiency", self.coupling_efficiency)?,
            gearbox_efficiency: c.efficiency("site.gearbox_efficiency", self.gearbox_efficiency)?,
            belt_speed_m_s: c.positive("site.belt_speed_m_s", self.belt_speed_m_s)?,
            printed_startup_power_w: self
                .printed_startup_power_kw
                .map(|x| {
                    c.positive("site.printed_startup_power_kw", x)
                        .map(|x| x * 1e3)
                })
                .transpose()?,
            printed_empty_power_w: self
                .printed_empty_power_kw
                .map(|x| {
                    c.positive("site.printed_empty_power_kw", x)
                        .map(|x| x * 1e3)
                })
                .transpose()?,
        })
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
