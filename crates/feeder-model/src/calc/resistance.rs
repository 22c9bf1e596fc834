//! Conveyor resistances per DIN 22101 / ISO 5048 (the seed's 8.3 gives only the total).

use serde::Serialize;

use super::{G_M_S2, Result, Variant, method2};
use crate::scenario::{Coefficient, Scenario, Secondary};

/// DIN 22101 resistance groups.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ResistanceGroup {
    /// FH: idler rotation and belt indentation, f·L·g·(…).
    Main,
    /// FSt: lifting the material.
    Slope,
    /// FN: loading point and pulleys.
    Secondary,
    /// FS: skirt boards, cleaners, ploughs.
    Special,
}

/// One resistance term.
#[derive(Debug, Clone, Serialize)]
pub struct ResistanceItem {
    /// Group.
    pub group: ResistanceGroup,
    /// Name.
    pub name: String,
    /// Force at the belt, N.
    pub force_n: f64,
    /// The formula with the values used.
    pub formula: String,
    /// The coefficients and their sources.
    pub sources: Vec<String>,
}

/// All DIN 22101 terms, their total, and the figure used (the override if given).
#[derive(Debug, Clone, Serialize)]
pub struct Resistance {
    /// The terms.
    pub items: Vec<ResistanceItem>,
    /// ΣFH, N.
    pub main_n: f64,
    /// ΣFSt, N.
    pub slope_n: f64,
    /// ΣFN, N.
    pub secondary_n: f64,
    /// ΣFS, N.
    pub special_n: f64,
    /// FH + FSt + FN + FS, N.
    pub din22101_n: f64,
    /// The scenario's `override_kn`, N.
    pub override_n: Option<f64>,
    /// Source of the override.
    pub override_source: Option<String>,
    /// What the design chains use: the override if given, else `din22101_n`, N.
    pub used_n: f64,
    /// m'G under the hopper = Vf/(g·Lh) from the corrected Method 2, kg/m.
    pub load_hopper_zone_kg_m: f64,
    /// m'G beyond the hopper = Q/v, kg/m.
    pub load_beyond_hopper_kg_m: f64,
    /// Material height between the skirts h = Iv/(v·b1), m.
    pub material_height_in_skirts_m: f64,
    /// Skirt friction if the skirts' full feeder length counted (sensitivity), N.
    pub skirt_friction_full_length_n: f64,
    /// The same terms for the empty belt (no material: idlers, belt, pulleys, cleaners,
    /// ploughs), N — what an "empty running" reading should show.
    pub empty_belt_n: f64,
    /// The assumptions that drive the difference from a given figure.
    pub assumptions: Vec<String>,
}

fn src(name: &str, c: &Coefficient) -> String {
    format!("{name} = {} ({})", c.value, c.source)
}

/// DIN 22101 / ISO 5048 resistances of the scenario's feeder. Needs `[feeder]`, `[hopper]`
/// and `[resistance]`.
///
/// - main FH = f·g·[L·(m'R + 2m'B·cos θ) + (Lh·m'G,h + (L − Lh)·m'G,b)·cos θ], with
///   m'G,h = Vf/(g·Lh) (corrected Method 2) under the hopper and m'G,b = Q/v beyond it;
/// - slope FSt = H·g·m'G,b;
/// - secondary: Q·(v − v0) + μ2·Iv²·ρ·g·lb/(((v+v0)/2)²·b1²), lb = (v² − v0²)/(2gμ1), plus per
///   pulley 9·B·(140 + 0.01·F/B)·d/D (wrap, fabric belt) and 0.005·(d0/D)·FT (bearings);
///   or (C − 1)·FH;
/// - special: skirts μ2·Iv²·ρ·g·l/(v²·b1²), cleaners A·p·μ3, ploughs k·B.
///
/// Long because it follows the standard: one step per term above, in that order.
pub fn conveyor_resistance(scenario: &Scenario) -> Result<Resistance> {
    let purpose = "the DIN 22101 conveyor resistances";
    let fd = scenario.require_feeder(purpose)?;
    let h = scenario.require_hopper(purpose)?;
    let r = scenario.require_resistance(purpose)?;
    let m2 = method2(
        h,
        &scenario.material,
        fd.inclination_rad,
        Variant::Corrected,
    )?;

    let g = G_M_S2;
    let (l, b, v, th) = (
        fd.length_m,
        fd.belt_width_m,
        fd.belt_speed_m_s,
        fd.inclination_rad,
    );
    let q = fd.design_capacity_kg_s;
    let lh = h.length_m;
    let f = r.friction_factor_f.value;
    let m_r = fd.carry_idler_mass_kg_m + fd.return_idler_mass_kg_m;
    let m_b = fd.belt_mass_kg_m;
    let m_gh = m2.vertical_load_n / (g * lh);
    let m_gb = q / v;
    let rho = r.bulk_density_kg_m3.value;
    let iv = q / rho;
    let b1 = h.skirt_width_m;
    let mu1 = r.accel_friction_mu1.value;
    let mu2 = r.skirt_friction_mu2.value;
    let v0 = r.feed_speed_m_s.value;
    let mut items = Vec::new();

    let fh_empty = f * g * l * (m_r + 2.0 * m_b * th.cos());
    let fh = f * g * (l * (m_r + 2.0 * m_b * th.cos()) + (lh * m_gh + (l - lh) * m_gb) * th.cos());
    items.push(ResistanceItem {
        group: ResistanceGroup::Main,
        name: "main resistance FH (idlers, belt flexing)".into(),
        force_n: fh,
        formula: format!(
            "f·g·[L·(m'R + 2m'B·cosθ) + (Lh·m'G,h + (L−Lh)·m'G,b)·cosθ] = {f}·{g}·[{l}·({m_r:.0} + 2·{m_b:.0}) + ({lh}·{m_gh:.0} + {:.2}·{m_gb:.0})]",
            l - lh
        ),
        sources: vec![
            src("f", &r.friction_factor_f),
            format!(
                "m'R = {m_r:.0} kg/m (carry {:.0} + return {:.0}, [feeder] estimates), m'B = {m_b:.0} kg/m ([feeder])",
                fd.carry_idler_mass_kg_m, fd.return_idler_mass_kg_m
            ),
            format!(
                "m'G,h = Vf/(g·Lh) = {:.1} kN/(g·{lh}) = {m_gh:.0} kg/m (corrected Method 2 flow load under the hopper)",
                m2.vertical_load_n / 1e3
            ),
            format!("m'G,b = Q/v = {q:.1} kg/s / {v} m/s = {m_gb:.0} kg/m (design capacity beyond the hopper)"),
        ],
    });
    let fst = fd.lift_m * g * m_gb;
    items.push(ResistanceItem {
        group: ResistanceGroup::Slope,
        name: "slope resistance FSt".into(),
        force_n: fst,
        formula: format!("H·g·m'G,b = {}·{g}·{m_gb:.0}", fd.lift_m),
        sources: vec!["H = [feeder] lift_m".into()],
    });

    // Secondary resistances.
    let pulleys_n: f64 = match &r.secondary {
        Secondary::Explicit => {
            let fba = q * (v - v0).max(0.0);
            items.push(ResistanceItem {
                group: ResistanceGroup::Secondary,
                name: "feed acceleration FbA at the loading point".into(),
                force_n: fba,
                formula: format!("Q·(v − v0) = {q:.1}·({v} − {v0})"),
                sources: vec![src("v0", &r.feed_speed_m_s)],
            });
            let lb = ((v * v - v0 * v0) / (2.0 * g * mu1)).max(0.0);
            let vm = (v + v0) / 2.0;
            let ff = mu2 * iv * iv * rho * g * lb / (vm * vm * b1 * b1);
            items.push(ResistanceItem {
                group: ResistanceGroup::Secondary,
                name: "skirt friction in the acceleration zone".into(),
                force_n: ff,
                formula: format!(
                    "μ2·Iv²·ρ·g·lb/(((v+v0)/2)²·b1²), lb = (v²−v0²)/(2gμ1) = {lb:.3} m, Iv = Q/ρ = {iv:.3} m³/s, b1 = Bs = {b1} m"
                ),
                sources: vec![
                    src("μ1", &r.accel_friction_mu1),
                    src("μ2", &r.skirt_friction_mu2),
                    src("ρ", &r.bulk_density_kg_m3),
                ],
            });
            let mut sum = 0.0;
            for p in &r.pulleys {
                let wrap = 9.0 * b * (140.0 + 0.01 * p.mean_tension_n / b) * fd.belt_thickness_m
                    / p.diameter_m;
                let bearing = 0.005 * p.shaft_diameter_m / p.diameter_m * p.bearing_load_n;
                sum += wrap + bearing;
                items.push(ResistanceItem {
                    group: ResistanceGroup::Secondary,
                    name: format!("{}: wrap + bearings", p.name),
                    force_n: wrap + bearing,
                    formula: format!(
                        "9·B·(140 + 0.01·F/B)·d/D + 0.005·(d0/D)·FT = {wrap:.0} + {bearing:.0} N (F = {:.0} kN, d = {} m, D = {} m, d0 = {} m, FT = {:.0} kN)",
                        p.mean_tension_n / 1e3,
                        fd.belt_thickness_m,
                        p.diameter_m,
                        p.shaft_diameter_m,
                        p.bearing_load_n / 1e3
                    ),
                    sources: vec![format!("DIN 22101 fabric belt wrap and bearing resistance; {}", p.source)],
                });
            }
            sum
        }
        Secondary::Coefficient(c) => {
            items.push(ResistanceItem {
                group: ResistanceGroup::Secondary,
                name: "secondary resistances FN = (C − 1)·FH".into(),
                force_n: (c.value - 1.0) * fh,
                formula: format!("({} − 1)·{:.0} N", c.value, fh),
                sources: vec![
                    src("C", c),
                    "ISO 5048 / DIN 22101 define C for L ≥ 80 m; a 16 m feeder is outside that range"
                        .into(),
                ],
            });
            (c.value - 1.0) * fh_empty
        }
    };

    // Special resistances.
    let skirt = |len: f64| mu2 * iv * iv * rho * g * len / (v * v * b1 * b1);
    let ls = r.skirt_length_m.value;
    items.push(ResistanceItem {
        group: ResistanceGroup::Special,
        name: "skirt-board friction beyond the hopper".into(),
        force_n: skirt(ls),
        formula: format!(
            "μ2·Iv²·ρ·g·l/(v²·b1²) = μ2·ρ·g·h²·l, h = Iv/(v·b1) = {:.3} m, l = {ls} m",
            iv / (v * b1)
        ),
        sources: vec![
            src("μ2", &r.skirt_friction_mu2),
            src("ρ", &r.bulk_density_kg_m3),
            src("l", &r.skirt_length_m),
        ],
    });
    let mut cleaners_n = 0.0;
    for c in &r.cleaners {
        let fc = c.contact_area_m2 * c.pressure_pa * c.friction_mu3;
        cleaners_n += fc;
        items.push(ResistanceItem {
            group: ResistanceGroup::Special,
            name: c.name.clone(),
            force_n: fc,
            formula: format!(
                "A·p·μ3 = {}·{}·{}",
                c.contact_area_m2, c.pressure_pa, c.friction_mu3
            ),
            sources: vec![c.source.clone()],
        });
    }
    for p in &r.ploughs {
        let fp = p.resistance_n_per_m * b;
        cleaners_n += fp;
        items.push(ResistanceItem {
            group: ResistanceGroup::Special,
            name: p.name.clone(),
            force_n: fp,
            formula: format!("k·B = {}·{b}", p.resistance_n_per_m),
            sources: vec![p.source.clone()],
        });
    }

    let sum = |g: ResistanceGroup| -> f64 {
        items
            .iter()
            .filter(|i| i.group == g)
            .map(|i| i.force_n)
            .sum()
    };
    let main_n = sum(ResistanceGroup::Main);
    let slope_n = sum(ResistanceGroup::Slope);
    let secondary_n = sum(ResistanceGroup::Secondary);
    let special_n = sum(ResistanceGroup::Special);
    let din = main_n + slope_n + secondary_n + special_n;
    let (override_n, override_source) = match &r.override_n {
        Some((x, s)) => (Some(*x), Some(s.clone())),
        None => (None, None),
    };
    let skirt_share = skirt(ls) / din * 100.0;
    let assumptions = vec![
        format!(
            "skirt-board friction is {skirt_share:.0} % of the estimate: it grows with μ2 (DIN range 0.5–0.7: ×{:.2}–×{:.2}), with h² (ρ 800 vs 860 kg/m³ changes it by {:+.0} %) and with the skirt length; over the full {l} m it would be {:.1} kN instead of {:.1} kN (the part under the hopper is wall friction inside the shear force)",
            0.5 / mu2,
            0.7 / mu2,
            (rho / 860.0 - 1.0) * 100.0,
            skirt(l) / 1e3,
            skirt(ls) / 1e3
        ),
        format!(
            "the belt under the hopper carries the hopper's flow load Vf = {:.1} kN ({m_gh:.0} kg/m), not the outflow ({m_gb:.0} kg/m); with f = {f} the main resistance is {:.1} kN",
            m2.vertical_load_n / 1e3,
            fh / 1e3
        ),
        "pulley tensions, idler masses, belt mass and cleaner pressures are estimates ([resistance] and [feeder] comments); together they are < 20 % of the total".into(),
    ];
    Ok(Resistance {
        items,
        main_n,
        slope_n,
        secondary_n,
        special_n,
        din22101_n: din,
        override_n,
        override_source,
        used_n: override_n.unwrap_or(din),
        load_hopper_zone_kg_m: m_gh,
        load_beyond_hopper_kg_m: m_gb,
        material_height_in_skirts_m: iv / (v * b1),
        skirt_friction_full_length_n: skirt(l),
        empty_belt_n: fh_empty + pulleys_n + cleaners_n,
        assumptions,
    })
}
