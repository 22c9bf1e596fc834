//! The scenario file as written: serde structs with exactly the file's keys, units in their
//! names. [`Scenario::from_toml`](super::Scenario::from_toml) validates them into the typed structs.

use super::*;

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
