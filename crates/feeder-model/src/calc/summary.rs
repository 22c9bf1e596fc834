//! `feeder calc`: everything for one scenario, as a table (with the seed column) and as JSON.

use serde::Serialize;

use super::{
    CapacityCase, Chain, DesignChain, Method1, Method2, Resistance, Result, SiteBackCalc, Variant,
    capacity_case, conveyor_resistance, design_chain, method1, method2, site_back_calculation,
};
use crate::report::{Row, Section, Table};
use crate::scenario::{Scenario, SeedFigures};

/// Options of [`run`].
#[derive(Debug, Clone, Copy)]
pub struct CalcOptions {
    /// The chain the table presents as selected (`--seed-literal` → [`Chain::SeedLiteral`]).
    /// Both chains are always computed and both are in the JSON.
    pub chain: Chain,
}

impl Default for CalcOptions {
    /// Corrected physics by default.
    fn default() -> Self {
        CalcOptions {
            chain: Chain::Corrected,
        }
    }
}

/// All results for one scenario. `None` where the scenario lacks the tables (see `skipped`).
#[derive(Debug, Clone)]
pub struct CalcReport {
    /// `[meta] name`.
    pub scenario: String,
    /// File (or built-in) it came from.
    pub source: String,
    /// Options used.
    pub options: CalcOptions,
    /// Method 1.
    pub method1: Option<Method1>,
    /// Method 2, seed-literal.
    pub method2_literal: Option<Method2>,
    /// Method 2, corrected.
    pub method2_corrected: Option<Method2>,
    /// DIN 22101 resistances.
    pub resistance: Option<Resistance>,
    /// The case study's chain.
    pub seed_chain: Option<DesignChain>,
    /// The corrected chain.
    pub corrected_chain: Option<DesignChain>,
    /// The corrected shear with the DIN 22101 estimate instead of the override, N.
    pub fe_max_din22101_n: Option<f64>,
    /// Site back-calculation.
    pub site: Option<SiteBackCalc>,
    /// The seed's Table 16 site figures reconstructed: (empty-running force from the printed
    /// power with the *design* efficiencies ηc·ηg of 8.5, that force + the site shear), N.
    pub table16: Option<(f64, f64)>,
    /// This scenario's capacity case.
    pub own_capacity: CapacityCase,
    /// The three built-in site cases (reference-data §5 order), preceded by this scenario's case if it
    /// is not one of them.
    pub capacity: Vec<CapacityCase>,
    /// The seed's figures for this scenario.
    pub seed: SeedFigures,
    /// What was not computed and why.
    pub skipped: Vec<String>,
}

/// Run every calculation the scenario's tables allow.
pub fn run(scenario: &Scenario, options: &CalcOptions) -> Result<CalcReport> {
    let mut skipped = Vec::new();
    let theta = scenario.feeder.as_ref().map_or(0.0, |f| f.inclination_rad);
    let (m1, m2l, m2c) = match &scenario.hopper {
        Some(h) => (
            Some(method1(h, &scenario.material)),
            Some(method2(h, &scenario.material, theta, Variant::SeedLiteral)?),
            Some(method2(h, &scenario.material, theta, Variant::Corrected)?),
        ),
        None => {
            skipped.push("no [hopper] table: Method 1 and Method 2 shear not computed".into());
            (None, None, None)
        }
    };
    let resistance = if scenario.feeder.is_some()
        && scenario.hopper.is_some()
        && scenario.resistance.is_some()
    {
        Some(conveyor_resistance(scenario)?)
    } else {
        skipped.push(
            "conveyor resistances need [feeder], [hopper] and [resistance]: not computed".into(),
        );
        None
    };
    let (mut seed_chain, mut corrected_chain, mut fe_din) = (None, None, None);
    match (&scenario.design, &scenario.feeder, &resistance, &m2l, &m2c) {
        (Some(d), Some(f), Some(r), Some(l), Some(c)) => {
            let v = f.belt_speed_m_s;
            seed_chain = Some(design_chain(Chain::SeedLiteral, l.shear_n, r.used_n, d, v));
            corrected_chain = Some(design_chain(Chain::Corrected, c.shear_n, r.used_n, d, v));
            fe_din = Some(r.din22101_n + d.safety_factor * c.shear_n);
        }
        _ => skipped.push(
            "Fe max and power need [design], [feeder], [hopper] and [resistance]: not computed"
                .into(),
        ),
    }
    let site = match &scenario.site {
        Some(s) => Some(site_back_calculation(s)),
        None => {
            skipped.push("no [site] table: site back-calculation not computed".into());
            None
        }
    };
    // Table 16 lists a site resistance of 46.53 kN and a site total of 137.42 kN, not the
    // 47.01 / 137.91 kN of 9.4: the printed empty power times the design efficiencies
    // (coupling 0.96 of 8.5 instead of 0.97), plus the 9.4 shear.
    let table16 = match (&scenario.design, &scenario.site, &site) {
        (Some(d), Some(s), Some(b)) => match (s.printed_empty_power_w, b.printed_shear_n) {
            (Some(pe), Some(sh)) => {
                let f = pe * d.coupling_efficiency * d.gearbox_efficiency / s.belt_speed_m_s;
                Some((f, f + sh))
            }
            _ => None,
        },
        _ => None,
    };
    let own = capacity_case(scenario);
    let mut capacity: Vec<CapacityCase> = Scenario::builtins()?.iter().map(capacity_case).collect();
    if !capacity.iter().any(|c| c.case == own.case) {
        capacity.insert(0, own.clone());
    }
    Ok(CalcReport {
        scenario: scenario.meta.name.clone(),
        source: scenario.file(),
        options: *options,
        method1: m1,
        method2_literal: m2l,
        method2_corrected: m2c,
        resistance,
        seed_chain,
        corrected_chain,
        fe_max_din22101_n: fe_din,
        site,
        table16,
        own_capacity: own,
        capacity,
        seed: scenario.seed.clone(),
        skipped,
    })
}

// ------------------------------------------------------------------------------------------
// JSON
// ------------------------------------------------------------------------------------------

/// One capacity case in the JSON (`capacity` list).
#[derive(Debug, Clone, Serialize)]
pub struct CapacityJson {
    /// Case name.
    pub case: String,
    /// Scenario file.
    pub source: String,
    /// Plug-flow estimate, t/h.
    pub estimate_tph: f64,
    /// Measured, t/h.
    pub measured_tph: Option<f64>,
    /// estimate / measured.
    pub ratio: Option<f64>,
    /// Skirt-channel estimate (side height × skirt width × speed × ρ), t/h.
    pub channel_estimate_tph: f64,
    /// channel estimate / measured.
    pub channel_ratio: Option<f64>,
}

/// The chain the options select, repeated for convenience.
#[derive(Debug, Clone, Serialize)]
pub struct SelectedJson {
    /// Which chain.
    pub chain: Chain,
    /// kN.
    pub design_shear_kn: Option<f64>,
    /// kN.
    pub fe_max_kn: Option<f64>,
    /// kW.
    pub absorbed_power_kw: Option<f64>,
    /// kW.
    pub motor_power_kw: Option<f64>,
    /// Pm ≤ installed.
    pub installed_power_ok: Option<bool>,
}

/// The `--json` document. Top-level keys are stable (docs/calc.md): the design keys
/// without suffix follow the case study's own chain (seed-literal Method 2 × 1.15, the given
/// conveyor resistance, ηT as printed) and reproduce its figures; `*_corrected_*` keys are the
/// corrected chain. Units in key names; intermediates in SI.
#[derive(Debug, Clone, Serialize)]
pub struct CalcJson {
    /// Scenario name.
    pub scenario: String,
    /// Scenario file.
    pub source: String,
    /// The chain `--seed-literal` selects for the table ("corrected" by default).
    pub selected_chain: Chain,
    /// Method 1 (Bridgestone) with the Hh ≤ 3·Bs cap, kN.
    pub method1_kn: Option<f64>,
    /// Method 1 without the cap, kN (reference only).
    pub method1_uncapped_kn: Option<f64>,
    /// min(Hh, 3·Bs), m.
    pub method1_height_used_m: Option<f64>,
    /// Method 2 seed-literal, kN.
    pub method2_literal_kn: Option<f64>,
    /// Method 2 corrected, kN.
    pub method2_corrected_kn: Option<f64>,
    /// Safety factor.
    pub safety_factor: Option<f64>,
    /// Seed chain design shear, kN.
    pub design_shear_kn: Option<f64>,
    /// Corrected chain design shear, kN.
    pub design_shear_corrected_kn: Option<f64>,
    /// Conveyor resistance used by both chains (override if given), kN.
    pub conveyor_resistance_kn: Option<f64>,
    /// DIN 22101 estimate, kN.
    pub conveyor_resistance_din22101_kn: Option<f64>,
    /// DIN 22101 estimate for the empty belt, kN.
    pub conveyor_resistance_empty_belt_kn: Option<f64>,
    /// Seed chain Fe max, kN.
    pub fe_max_kn: Option<f64>,
    /// Corrected chain Fe max, kN.
    pub fe_max_corrected_kn: Option<f64>,
    /// Corrected shear + DIN 22101 estimate, kN.
    pub fe_max_din22101_kn: Option<f64>,
    /// Seed chain Pa, kW.
    pub absorbed_power_kw: Option<f64>,
    /// Corrected chain Pa, kW.
    pub absorbed_power_corrected_kw: Option<f64>,
    /// Seed chain ηT (as printed).
    pub total_efficiency: Option<f64>,
    /// ηc·ηg.
    pub total_efficiency_corrected: Option<f64>,
    /// Seed chain Pm, kW.
    pub motor_power_kw: Option<f64>,
    /// Corrected chain Pm, kW.
    pub motor_power_corrected_kw: Option<f64>,
    /// Installed, kW.
    pub installed_power_kw: Option<f64>,
    /// Seed chain Pm ≤ installed.
    pub installed_power_ok: Option<bool>,
    /// Corrected chain Pm ≤ installed.
    pub installed_power_ok_corrected: Option<bool>,
    /// The selected chain's design figures.
    pub selected: SelectedJson,
    /// √3·V·I·cos φ at start-up, kW.
    pub site_power_startup_kw: Option<f64>,
    /// √3·V·I·cos φ running empty, kW.
    pub site_power_empty_kw: Option<f64>,
    /// Printed start-up power, kW.
    pub site_power_startup_printed_kw: Option<f64>,
    /// Printed empty-running power, kW.
    pub site_power_empty_printed_kw: Option<f64>,
    /// Site ηc·ηg.
    pub site_total_efficiency: Option<f64>,
    /// Start-up force from the printed power, kN.
    pub site_force_startup_seed_kn: Option<f64>,
    /// Empty-running force from the printed power, kN.
    pub site_force_empty_seed_kn: Option<f64>,
    /// Start-up force from the recomputed power, kN.
    pub site_force_startup_recomputed_kn: Option<f64>,
    /// Empty-running force from the recomputed power, kN.
    pub site_force_empty_recomputed_kn: Option<f64>,
    /// Shear by difference from the printed powers, kN.
    pub site_shear_seed_kn: Option<f64>,
    /// Shear by difference from √3·V·I·cos φ, kN.
    pub site_shear_recomputed_kn: Option<f64>,
    /// Table 16 site resistance reconstructed (printed empty power × design ηc·ηg / v), kN.
    pub site_table16_resistance_kn: Option<f64>,
    /// Table 16 site total reconstructed (that + the site shear), kN.
    pub site_table16_total_kn: Option<f64>,
    /// Capacity cases.
    pub capacity: Vec<CapacityJson>,
    /// Method 2 seed-literal intermediates (SI).
    pub method2_literal: Option<Method2>,
    /// Method 2 corrected intermediates (SI).
    pub method2_corrected: Option<Method2>,
    /// Method 1 details (SI).
    pub method1: Option<Method1>,
    /// Resistance terms (SI).
    pub resistance: Option<Resistance>,
    /// Site details (SI).
    pub site: Option<SiteBackCalc>,
    /// The seed's printed figures for this scenario.
    pub seed: SeedFigures,
    /// Notes (corrections, assumptions).
    pub notes: Vec<String>,
    /// What was not computed and why.
    pub skipped: Vec<String>,
}

fn kn(x: f64) -> f64 {
    x / 1e3
}

const NOTE_UNIT_SLIP: &str = "unit slip in the seed (reference-data §3): ps = γR/(Kj tanφw)·[1 − e^(−Kj tanφw H/R)] + hs·e^(−Kj tanφw H/R) adds the head hs (m) to a pressure (Pa); the seed's 81.24 kN comes only from that literal formula. The dimensionally correct term is γ·hs.";
const NOTE_QF_B: &str = "qf = (π/4)^m·pvod/(γ·B): the seed writes B; BF (front width) is used, as reference-data §3 states (Vf = qf·γ·Lh·BF² then equals pvod·Lh·BF).";
const NOTE_CHAINS: &str = "the JSON keys design_shear_kn, fe_max_kn, absorbed_power_kw, motor_power_kw follow the seed's chain (seed-literal Method 2 × safety factor, ηT as printed) and reproduce its figures; the *_corrected_* keys are the corrected chain. --seed-literal only changes which chain this table presents first as selected.";

impl CalcReport {
    /// The seed chain if the options select it, else the corrected chain.
    pub fn selected_chain(&self) -> Option<&DesignChain> {
        match self.options.chain {
            Chain::SeedLiteral => self.seed_chain.as_ref(),
            Chain::Corrected => self.corrected_chain.as_ref(),
        }
    }

    /// The `--json` document.
    pub fn to_json(&self) -> CalcJson {
        let sc = self.seed_chain.as_ref();
        let cc = self.corrected_chain.as_ref();
        let sel = self.selected_chain();
        let site = self.site.as_ref();
        let mut notes = vec![NOTE_CHAINS.to_string()];
        if self.method2_literal.is_some() {
            notes.push(NOTE_UNIT_SLIP.to_string());
            notes.push(NOTE_QF_B.to_string());
        }
        if let Some(s) = site {
            notes.extend(s.notes.iter().cloned());
        }
        if let Some(r) = &self.resistance {
            notes.extend(r.assumptions.iter().cloned());
        }
        CalcJson {
            scenario: self.scenario.clone(),
            source: self.source.clone(),
            selected_chain: self.options.chain,
            method1_kn: self.method1.as_ref().map(|m| kn(m.shear_n)),
            method1_uncapped_kn: self.method1.as_ref().map(|m| kn(m.shear_uncapped_n)),
            method1_height_used_m: self.method1.as_ref().map(|m| m.height_used_m),
            method2_literal_kn: self.method2_literal.as_ref().map(|m| kn(m.shear_n)),
            method2_corrected_kn: self.method2_corrected.as_ref().map(|m| kn(m.shear_n)),
            safety_factor: sc.map(|c| c.safety_factor),
            design_shear_kn: sc.map(|c| kn(c.design_shear_n)),
            design_shear_corrected_kn: cc.map(|c| kn(c.design_shear_n)),
            conveyor_resistance_kn: self.resistance.as_ref().map(|r| kn(r.used_n)),
            conveyor_resistance_din22101_kn: self.resistance.as_ref().map(|r| kn(r.din22101_n)),
            conveyor_resistance_empty_belt_kn: self.resistance.as_ref().map(|r| kn(r.empty_belt_n)),
            fe_max_kn: sc.map(|c| kn(c.fe_max_n)),
            fe_max_corrected_kn: cc.map(|c| kn(c.fe_max_n)),
            fe_max_din22101_kn: self.fe_max_din22101_n.map(kn),
            absorbed_power_kw: sc.map(|c| kn(c.absorbed_power_w)),
            absorbed_power_corrected_kw: cc.map(|c| kn(c.absorbed_power_w)),
            total_efficiency: sc.map(|c| c.total_efficiency),
            total_efficiency_corrected: cc.map(|c| c.total_efficiency),
            motor_power_kw: sc.map(|c| kn(c.motor_power_w)),
            motor_power_corrected_kw: cc.map(|c| kn(c.motor_power_w)),
            installed_power_kw: sc.map(|c| kn(c.installed_power_w)),
            installed_power_ok: sc.map(|c| c.installed_ok),
            installed_power_ok_corrected: cc.map(|c| c.installed_ok),
            selected: SelectedJson {
                chain: self.options.chain,
                design_shear_kn: sel.map(|c| kn(c.design_shear_n)),
                fe_max_kn: sel.map(|c| kn(c.fe_max_n)),
                absorbed_power_kw: sel.map(|c| kn(c.absorbed_power_w)),
                motor_power_kw: sel.map(|c| kn(c.motor_power_w)),
                installed_power_ok: sel.map(|c| c.installed_ok),
            },
            site_power_startup_kw: site.map(|s| kn(s.startup_power_w)),
            site_power_empty_kw: site.map(|s| kn(s.empty_power_w)),
            site_power_startup_printed_kw: site.and_then(|s| s.printed_startup_power_w.map(kn)),
            site_power_empty_printed_kw: site.and_then(|s| s.printed_empty_power_w.map(kn)),
            site_total_efficiency: site.map(|s| s.total_efficiency),
            site_force_startup_seed_kn: site.and_then(|s| s.printed_startup_force_n.map(kn)),
            site_force_empty_seed_kn: site.and_then(|s| s.printed_empty_force_n.map(kn)),
            site_force_startup_recomputed_kn: site.map(|s| kn(s.startup_force_n)),
            site_force_empty_recomputed_kn: site.map(|s| kn(s.empty_force_n)),
            site_shear_seed_kn: site.and_then(|s| s.printed_shear_n.map(kn)),
            site_shear_recomputed_kn: site.map(|s| kn(s.shear_n)),
            site_table16_resistance_kn: self.table16.map(|t| kn(t.0)),
            site_table16_total_kn: self.table16.map(|t| kn(t.1)),
            capacity: self
                .capacity
                .iter()
                .map(|c| CapacityJson {
                    case: c.case.clone(),
                    source: c.source.clone(),
                    estimate_tph: c.estimate_kg_s * 3.6,
                    measured_tph: c.measured_kg_s.map(|m| m * 3.6),
                    ratio: c.ratio,
                    channel_estimate_tph: c.channel_estimate_kg_s * 3.6,
                    channel_ratio: c.channel_ratio,
                })
                .collect(),
            method2_literal: self.method2_literal.clone(),
            method2_corrected: self.method2_corrected.clone(),
            method1: self.method1.clone(),
            resistance: self.resistance.clone(),
            site: self.site.clone(),
            seed: self.seed.clone(),
            notes,
            skipped: self.skipped.clone(),
        }
    }

    /// The human-readable table.
    ///
    /// Long because flat: one row per figure, in the printed order.
    pub fn table(&self) -> Table {
        let seed = &self.seed;
        let mut t = Table::new(format!("feeder calc — {} ({})", self.scenario, self.source));
        t.header.push(format!(
            "Selected: {}. Columns: ours | seed (the case study's printed figure) | diff % = (ours − seed)/seed.",
            self.options.chain.label()
        ));

        if let Some(m) = &self.method1 {
            let mut s = Section::new("Method 1 — Bridgestone (seed 8.4.1)");
            s.push(Row::new("Hh as given", "m", m.height_given_m));
            s.push(Row::new("cap 3·Bs", "m", m.height_cap_m));
            s.push(Row::new("Hh used = min(Hh, 3·Bs)", "m", m.height_used_m));
            s.push(
                Row::new("shear T = (1000/3)·μ·Bs·Lh·ρe·Hh·g", "kN", kn(m.shear_n))
                    .seed(seed.method1_kn)
                    .note(format!("μ = {}", m.belt_friction_mu)),
            );
            s.push(
                Row::new("shear without the cap", "kN", kn(m.shear_uncapped_n))
                    .note("reference only"),
            );
            s.note(if m.capped {
                format!(
                    "Hh = {} m exceeds 3·Bs = {:.2} m: the Hh ≤ 3·Bs cap of the method applies (Hh = {:.2} m used).",
                    m.height_given_m, m.height_cap_m, m.height_used_m
                )
            } else {
                format!("Hh ≤ 3·Bs = {:.2} m: no cap needed.", m.height_cap_m)
            });
            t.push(s);
        }

        if let (Some(l), Some(c)) = (&self.method2_literal, &self.method2_corrected) {
            let mut s = Section::new("Method 2 — A.W. Roberts / AS 3774 (seed 8.4.2)");
            s.push(Row::new("Hs = D·tanφr/2", "m", l.surcharge_head_m));
            s.push(Row::new("hs = Hs/(ms + 2)", "m", l.effective_head_m));
            s.push(Row::new("R = D/(2(1 + mc))", "m", l.effective_radius_m));
            s.push(Row::new("e^(−Kj·tanφw·H/R)", "", l.janssen_decay));
            s.push(
                Row::new(
                    "ps seed-literal (+ hs)",
                    "kPa",
                    l.surcharge_pressure_pa / 1e3,
                )
                .note("reference-data §3: ≈ 4.33"),
            );
            s.push(
                Row::new(
                    "ps corrected (+ γ·hs)",
                    "kPa",
                    c.surcharge_pressure_pa / 1e3,
                )
                .note("reference-data §3: ≈ 21.2"),
            );
            s.push(Row::new("η", "°", l.eta_rad.to_degrees()));
            s.push(Row::new("khf", "", l.khf));
            s.push(Row::new("j", "", l.j).note("reference-data §3: ≈ 1.2162"));
            s.push(Row::new("kFm", "", l.kfm).note("reference-data §3: ≈ 1.0157"));
            s.push(
                Row::new("pvod seed-literal", "kPa", l.pvod_pa / 1e3)
                    .note("reference-data §3: ≈ 13.94"),
            );
            s.push(Row::new("pvod corrected", "kPa", c.pvod_pa / 1e3));
            s.push(Row::new("qf seed-literal", "", l.qf));
            s.push(Row::new("qf corrected", "", c.qf));
            s.push(
                Row::new("Vf seed-literal", "kN", kn(l.vertical_load_n))
                    .note("reference-data §3: ≈ 115.5"),
            );
            s.push(Row::new("Vf corrected", "kN", kn(c.vertical_load_n)));
            s.push(Row::new("μs = sin δ", "", l.mu_s));
            s.push(Row::new("μE", "", l.mu_e).note("reference-data §3: ≈ 0.7037"));
            s.push(
                Row::new("Ff seed-literal = μE·Vf", "kN", kn(l.shear_n))
                    .seed(seed.method2_kn)
                    .note("reference-data §3: ≈ 81.26 (seed prints 81.24)"),
            );
            s.push(
                Row::new("Ff corrected = μE·Vf", "kN", kn(c.shear_n))
                    .seed(seed.method2_kn)
                    .note("reference-data §3: ≈ 86.8"),
            );
            s.note(NOTE_UNIT_SLIP);
            s.note(NOTE_QF_B);
            t.push(s);
        }

        let mut chains: Vec<&DesignChain> = Vec::new();
        if let Some(sel) = self.selected_chain() {
            chains.push(sel);
        }
        for c in [&self.corrected_chain, &self.seed_chain]
            .into_iter()
            .flatten()
        {
            if c.chain != self.options.chain {
                chains.push(c);
            }
        }
        for (i, c) in chains.into_iter().enumerate() {
            let tag = if i == 0 { "selected" } else { "for comparison" };
            let mut s = Section::new(format!(
                "Design force and power, {} — {tag} (seed 8.4.3, 8.5)",
                c.chain.label()
            ));
            s.push(Row::new("Method 2 shear", "kN", kn(c.selected_shear_n)).seed(seed.method2_kn));
            s.push(Row::new("safety factor", "", c.safety_factor));
            s.push(Row::new("design shear", "kN", kn(c.design_shear_n)).seed(seed.design_shear_kn));
            s.push(
                Row::new("conveyor resistances", "kN", kn(c.resistance_n))
                    .seed(seed.conveyor_resistance_kn),
            );
            s.push(Row::new("Fe max", "kN", kn(c.fe_max_n)).seed(seed.fe_max_kn));
            s.push(
                Row::new("absorbed power Pa = Fe·v", "kW", kn(c.absorbed_power_w))
                    .seed(seed.absorbed_power_kw),
            );
            s.push(
                Row::new("ηT", "", c.total_efficiency)
                    .seed(seed.total_efficiency)
                    .note(match c.chain {
                        Chain::SeedLiteral => "as printed (\"93 %\"); 0.96 × 0.97 = 0.9312",
                        Chain::Corrected => "ηc·ηg",
                    }),
            );
            s.push(
                Row::new("motor power Pm = Pa/ηT", "kW", kn(c.motor_power_w))
                    .seed(seed.motor_power_kw),
            );
            s.push(Row::new("installed", "kW", kn(c.installed_power_w)));
            s.push(
                Row::new(
                    "margin (installed − Pm)/installed",
                    "%",
                    c.installed_margin * 100.0,
                )
                .decimals(2),
            );
            s.note(if c.installed_ok {
                format!(
                    "installed power check: Pm = {:.1} kW ≤ {:.0} kW installed — OK",
                    kn(c.motor_power_w),
                    kn(c.installed_power_w)
                )
            } else {
                format!(
                    "installed power check: Pm = {:.1} kW > {:.0} kW installed — NOT sufficient",
                    kn(c.motor_power_w),
                    kn(c.installed_power_w)
                )
            });
            if i == 0 {
                s.note(NOTE_CHAINS);
            }
            t.push(s);
        }

        if let Some(r) = &self.resistance {
            let mut s = Section::new(
                "Conveyor resistances — DIN 22101 / ISO 5048 estimate (seed 8.3 gives only the total)",
            );
            for it in &r.items {
                s.push(Row::new(it.name.clone(), "kN", kn(it.force_n)).note(it.formula.clone()));
            }
            s.push(Row::new("Σ main FH", "kN", kn(r.main_n)));
            s.push(Row::new("Σ slope FSt", "kN", kn(r.slope_n)));
            s.push(Row::new("Σ secondary FN", "kN", kn(r.secondary_n)));
            s.push(Row::new("Σ special FS", "kN", kn(r.special_n)));
            s.push(
                Row::new("total DIN 22101 estimate", "kN", kn(r.din22101_n))
                    .seed(seed.conveyor_resistance_kn),
            );
            s.push(
                Row::new("empty belt (no material)", "kN", kn(r.empty_belt_n))
                    .seed(self.seed.site_empty_force_kn)
                    .note("seed column: the site's 'empty running' force of 9.4"),
            );
            if let Some(fe) = self.fe_max_din22101_n {
                s.push(
                    Row::new("Fe max with this estimate (corrected shear)", "kN", kn(fe))
                        .seed(seed.fe_max_kn),
                );
            }
            match (&r.override_n, &r.override_source) {
                (Some(o), src) => s.note(format!(
                    "used in both design chains: override {:.2} kN ({}); the estimate above is {:+.1} % from it.",
                    kn(*o),
                    src.as_deref().unwrap_or("user"),
                    (r.din22101_n / o - 1.0) * 100.0
                )),
                (None, _) => s.note("no override_kn: the DIN 22101 estimate is used in both design chains."),
            }
            for a in &r.assumptions {
                s.note(a.clone());
            }
            let mut seen: Vec<&str> = Vec::new();
            for it in &r.items {
                for src in &it.sources {
                    if !seen.contains(&src.as_str()) {
                        seen.push(src);
                        s.note(format!("source ({}): {src}", it.name));
                    }
                }
            }
            t.push(s);
        }

        if let Some(site) = &self.site {
            let mut s = Section::new("Site back-calculation (seed 9.4, reference-data §4)");
            s.push(
                Row::new("start-up power √3·V·I·cosφ", "kW", kn(site.startup_power_w))
                    .seed(site.printed_startup_power_w.map(kn)),
            );
            s.push(
                Row::new(
                    "empty-running power √3·V·I·cosφ",
                    "kW",
                    kn(site.empty_power_w),
                )
                .seed(site.printed_empty_power_w.map(kn)),
            );
            s.push(Row::new("ηc·ηg", "", site.total_efficiency).seed(seed.site_total_efficiency));
            if let (Some(a), Some(b), Some(sh)) = (
                site.printed_startup_force_n,
                site.printed_empty_force_n,
                site.printed_shear_n,
            ) {
                s.push(
                    Row::new("start-up force P·η/v (printed P)", "kN", kn(a))
                        .seed(seed.site_startup_force_kn),
                );
                s.push(
                    Row::new("empty force P·η/v (printed P)", "kN", kn(b))
                        .seed(seed.site_empty_force_kn),
                );
                s.push(
                    Row::new("shear by difference (printed P)", "kN", kn(sh))
                        .seed(seed.site_shear_kn),
                );
            }
            s.push(
                Row::new(
                    "start-up force P·η/v (recomputed P)",
                    "kN",
                    kn(site.startup_force_n),
                )
                .seed(seed.site_startup_force_kn),
            );
            s.push(
                Row::new(
                    "empty force P·η/v (recomputed P)",
                    "kN",
                    kn(site.empty_force_n),
                )
                .seed(seed.site_empty_force_kn),
            );
            s.push(
                Row::new("shear by difference (recomputed P)", "kN", kn(site.shear_n))
                    .seed(seed.site_shear_kn),
            );
            if let Some((res, total)) = self.table16 {
                s.push(
                    Row::new("Table 16 site resistance (design ηc·ηg)", "kN", kn(res))
                        .seed(seed.table16_site_resistance_kn)
                        .note("printed empty power × 0.96 × 0.97 / v"),
                );
                s.push(
                    Row::new("Table 16 site total", "kN", kn(total))
                        .seed(seed.table16_site_total_kn)
                        .note("Table 16 resistance + shear by difference"),
                );
                s.note("Table 16's site figures (46.53 / 137.42 kN) differ from 9.4's (47.01 / 137.91 kN): they take the empty-running power with the design coupling efficiency 0.96 of 8.5 instead of the 0.97 of 9.4, and add the 9.4 shear — the two efficiency sets are mixed.");
            }
            if let (Some(a), Some(b)) = (site.printed_startup_excess, site.printed_empty_excess) {
                s.note(format!(
                    "the printed powers are {:.2} % / {:.2} % above √3·V·I·cosφ.",
                    a * 100.0,
                    b * 100.0
                ));
            }
            for n in &site.notes {
                s.note(n.clone());
            }
            t.push(s);
        }

        let c = &self.own_capacity;
        let mut s = Section::new(
            "Capacity — plug-flow estimate front height × skirt width × speed × ρ (reference-data §5)",
        );
        s.push(
            Row::new(
                format!("{}: estimate", c.case),
                "t/h",
                c.estimate_kg_s * 3.6,
            )
            .seed(c.measured_kg_s.map(|m| m * 3.6))
            .decimals(0)
            .note(match seed.capacity_estimate_tph {
                Some(x) => {
                    format!("seed column: measured capacity; reference-data §5 estimate {x:.0}")
                }
                None => "seed column: measured capacity".to_string(),
            }),
        );
        if let Some(r) = c.ratio {
            s.push(Row::new("estimate / measured", "", r).decimals(3));
        }
        s.push(
            Row::new(
                format!("{}: skirt channel side height × Bs × v × ρ", c.case),
                "t/h",
                c.channel_estimate_kg_s * 3.6,
            )
            .seed(c.measured_kg_s.map(|m| m * 3.6))
            .decimals(0)
            .note("not in the case study: the channel under the side ledges full at belt speed; the three site cases lie within −4 … +3 % of it"),
        );
        s.note("the flow profile under the front gate is what the DEM must get right; the JSON `capacity` list holds all three site cases.");
        t.push(s);

        if !self.skipped.is_empty() {
            let mut s = Section::new("Not computed");
            for k in &self.skipped {
                s.note(k.clone());
            }
            t.push(s);
        }
        t
    }
}
