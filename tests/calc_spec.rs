//! `feeder calc` figures against reference-data §3, §4 and §5. Expected values are either the reference data's
//! printed numbers or recomputed here from the seed's formulas and the reference-data §2 inputs — never
//! copied from the code's output.

use feeder_model::calc::{self, CalcOptions, Chain, Variant};
use feeder_model::scenario::Scenario;

/// Relative closeness.
fn close(what: &str, ours: f64, expected: f64, rel: f64) {
    let err = (ours - expected).abs() / expected.abs();
    assert!(
        err <= rel,
        "{what}: ours {ours} vs expected {expected} (rel. error {:.4} % > {:.3} %)",
        err * 100.0,
        rel * 100.0
    );
}

const TOL: f64 = 1e-3; // 0.1 %
const TOL_CORRECTED: f64 = 5e-3; // 0.5 %

// reference-data §2 inputs, written out here independently of the scenario file.
const D: f64 = 10.2;
const LH: f64 = 8.72;
const HH: f64 = 8.10;
const G: f64 = 9.81;
const RHO_E: f64 = 900.0;
const GAMMA: f64 = 8826.0;
const BF: f64 = 0.95;
const BS: f64 = 1.75;
const H: f64 = 0.5;
const KJ: f64 = 0.40;

fn deg(x: f64) -> f64 {
    x.to_radians()
}

/// The seed's Method 2 (plane flow m = 0, mc = ms = 0), written out from seed 8.4.2.
/// Returns (ps, eta, khf, j, kfm, pvod, qf, vf, mu_e, ff).
fn roberts(literal: bool) -> [f64; 10] {
    let (phi_r, phi_w, delta, psi, alpha, theta) =
        (deg(38.0), deg(46.0), deg(57.0), deg(4.85), deg(30.0), 0.0);
    let hs_big = D * phi_r.tan() / 2.0;
    let hs = hs_big / 2.0;
    let r = D / 2.0;
    let e = (-KJ * phi_w.tan() * H / r).exp();
    let ps = GAMMA * r / (KJ * phi_w.tan()) * (1.0 - e) + if literal { hs } else { GAMMA * hs } * e;
    let eta = 0.5 * (phi_w + (phi_w.sin() / delta.sin()).asin());
    let khf = 2.0 * (1.0 + delta.sin() * (2.0 * eta).cos())
        / (2.0 - delta.sin() * (1.0 + (2.0 * (alpha + eta)).cos()));
    let j = khf * (1.0 + phi_w.tan() / alpha.tan()) - 1.0;
    let kfm = (1.0 + delta.sin()) / (1.0 - delta.sin() * (2.0 * (alpha + eta)).cos());
    let t = 2.0 * (j - 1.0) * alpha.tan();
    let pvod = kfm * (GAMMA * BF / t + (ps - GAMMA * D / t) * (BF / D).powf(j));
    let qf = pvod / (GAMMA * BF);
    let vf = qf * GAMMA * LH * BF * BF;
    let mu_s = delta.sin();
    let mu_e = (mu_s * psi.cos() - psi.sin()) / ((theta + psi).cos() + mu_s * (theta + psi).sin());
    [ps, eta, khf, j, kfm, pvod, qf, vf, mu_e, mu_e * vf]
}

fn cv014() -> Scenario {
    Scenario::default_builtin().expect("built-in CV014 scenario")
}

#[test]
fn method1_bridgestone_with_the_hh_cap() {
    let s = cv014();
    let m = calc::method1(s.hopper.as_ref().unwrap(), &s.material);
    // Hh = 8.10 m > 3·Bs = 5.25 m: capped.
    assert!(m.capped);
    close("Hh used", m.height_used_m, 3.0 * BS, 1e-12);
    let expected = 1000.0 / 3.0 * 0.4 * BS * LH * (RHO_E / 1000.0) * (3.0 * BS) * G;
    close("Method 1 vs formula", m.shear_n, expected, 1e-9);
    close(
        "Method 1 vs reference-data §94.31 kN",
        m.shear_n / 1e3,
        94.31,
        TOL,
    );
    let uncapped = 1000.0 / 3.0 * 0.4 * BS * LH * 0.9 * HH * G;
    close("Method 1 uncapped", m.shear_uncapped_n, uncapped, 1e-9);
}

#[test]
fn method2_seed_literal_intermediates_match_spec() {
    let s = cv014();
    let m = calc::method2(
        s.hopper.as_ref().unwrap(),
        &s.material,
        0.0,
        Variant::SeedLiteral,
    )
    .unwrap();
    let r = roberts(true);
    // reference-data §3 printed intermediates.
    close("j", m.j, 1.2162, TOL);
    close("kFm", m.kfm, 1.0157, TOL);
    close("ps", m.surcharge_pressure_pa / 1e3, 4.33, TOL);
    close("pvod", m.pvod_pa / 1e3, 13.94, TOL);
    close("Vf", m.vertical_load_n / 1e3, 115.5, TOL);
    close("μE", m.mu_e, 0.7037, TOL);
    close("Ff vs reference-data §81.26", m.shear_n / 1e3, 81.26, TOL);
    close("Ff vs seed 81.24", m.shear_n / 1e3, 81.24, TOL);
    // Every intermediate against the formulas written out above.
    let ours = [
        m.surcharge_pressure_pa,
        m.eta_rad,
        m.khf,
        m.j,
        m.kfm,
        m.pvod_pa,
        m.qf,
        m.vertical_load_n,
        m.mu_e,
        m.shear_n,
    ];
    let names = ["ps", "η", "khf", "j", "kFm", "pvod", "qf", "Vf", "μE", "Ff"];
    for ((o, e), n) in ours.iter().zip(r.iter()).zip(names) {
        close(n, *o, *e, 1e-9);
    }
    close("Hs", m.surcharge_head_m, D * deg(38.0).tan() / 2.0, 1e-12);
    close("hs", m.effective_head_m, D * deg(38.0).tan() / 4.0, 1e-12);
    close("R", m.effective_radius_m, D / 2.0, 1e-12);
    close("μs", m.mu_s, deg(57.0).sin(), 1e-12);
}

#[test]
fn method2_corrected_uses_gamma_hs() {
    let s = cv014();
    let m = calc::method2(
        s.hopper.as_ref().unwrap(),
        &s.material,
        0.0,
        Variant::Corrected,
    )
    .unwrap();
    close(
        "ps corrected vs reference-data §21.2 kPa",
        m.surcharge_pressure_pa / 1e3,
        21.2,
        TOL_CORRECTED,
    );
    close(
        "Ff corrected vs reference-data §86.8 kN",
        m.shear_n / 1e3,
        86.8,
        TOL_CORRECTED,
    );
    let r = roberts(false);
    close("Ff corrected vs formula", m.shear_n, r[9], 1e-9);
    close("pvod corrected vs formula", m.pvod_pa, r[5], 1e-9);
    // The correction only touches ps and what follows from it.
    let l = calc::method2(
        s.hopper.as_ref().unwrap(),
        &s.material,
        0.0,
        Variant::SeedLiteral,
    )
    .unwrap();
    assert_eq!(l.j, m.j);
    assert_eq!(l.mu_e, m.mu_e);
    assert!(m.shear_n > l.shear_n);
}

#[test]
fn seed_chain_reproduces_table_8_and_section_8_5() {
    let s = cv014();
    let r = calc::run(&s, &CalcOptions::default()).unwrap();
    let c = r.seed_chain.as_ref().unwrap();
    assert_eq!(c.chain, Chain::SeedLiteral);
    close(
        "design shear 1.15 × 81.24",
        c.design_shear_n / 1e3,
        1.15 * 81.24,
        TOL,
    );
    close(
        "design shear vs seed 93.43",
        c.design_shear_n / 1e3,
        93.43,
        TOL,
    );
    close(
        "conveyor resistance (override)",
        c.resistance_n / 1e3,
        45.82,
        1e-12,
    );
    close("Fe max vs seed 139.25", c.fe_max_n / 1e3, 139.25, TOL);
    close("Pa vs seed 97.5", c.absorbed_power_w / 1e3, 97.5, TOL);
    close("Pa = Fe·v", c.absorbed_power_w, c.fe_max_n * 0.7, 1e-12);
    // The seed divides by ηT as printed (93 %): 97.5/0.93 = 104.8.
    close("Pm vs seed 104.8", c.motor_power_w / 1e3, 104.8, TOL);
    assert!(c.installed_ok);
}

#[test]
fn corrected_chain_uses_corrected_shear_and_exact_efficiency() {
    let s = cv014();
    let r = calc::run(&s, &CalcOptions::default()).unwrap();
    let c = r.corrected_chain.as_ref().unwrap();
    let ff = roberts(false)[9];
    let fe = 45.82e3 + 1.15 * ff;
    close("corrected design shear", c.design_shear_n, 1.15 * ff, 1e-9);
    close("corrected Fe", c.fe_max_n, fe, 1e-9);
    close("corrected ηT", c.total_efficiency, 0.96 * 0.97, 1e-12);
    close(
        "corrected Pm",
        c.motor_power_w,
        fe * 0.7 / (0.96 * 0.97),
        1e-9,
    );
    // ≈ 109.5 kW: still below the 110 kW installed, with < 1 % margin.
    assert!(c.installed_ok);
    assert!(c.installed_margin < 0.01);
}

#[test]
fn site_back_calculation_matches_spec_section_4() {
    let s = cv014();
    let site = calc::site_back_calculation(s.site.as_ref().unwrap());
    let p = |i: f64| 3f64.sqrt() * 525.0 * i * 0.85;
    close(
        "start-up power formula",
        site.startup_power_w,
        p(132.0),
        1e-12,
    );
    close(
        "start-up power vs reference-data §102.03",
        site.startup_power_w / 1e3,
        102.03,
        TOL,
    );
    close(
        "empty power vs reference-data §34.78",
        site.empty_power_w / 1e3,
        34.78,
        TOL,
    );
    // The seed's printed powers are 0.56 % high on both.
    close(
        "printed excess start-up",
        site.printed_startup_excess.unwrap(),
        0.0056,
        0.05,
    );
    close(
        "printed excess empty",
        site.printed_empty_excess.unwrap(),
        0.0056,
        0.05,
    );
    close("η total vs seed 94.1 %", site.total_efficiency, 0.941, TOL);
    let f = |kw: f64| kw * 1e3 * 0.97 * 0.97 / 0.7;
    close(
        "start-up force (printed P) vs 137.91",
        site.printed_startup_force_n.unwrap() / 1e3,
        137.91,
        TOL,
    );
    close(
        "empty force (printed P) vs 47.01",
        site.printed_empty_force_n.unwrap() / 1e3,
        47.01,
        TOL,
    );
    close(
        "shear (printed P) vs 90.89",
        site.printed_shear_n.unwrap() / 1e3,
        90.89,
        TOL,
    );
    close(
        "shear (printed P) formula",
        site.printed_shear_n.unwrap(),
        f(102.60) - f(34.98),
        1e-9,
    );
    close(
        "shear (recomputed P) formula",
        site.shear_n,
        (p(132.0) - p(45.0)) * 0.97 * 0.97 / 0.7,
        1e-9,
    );
    // The recomputed shear is lower by the same 0.56 %.
    close(
        "shear recomputed vs 90.89 × (1 − 0.0056)",
        site.shear_n / 1e3,
        90.89 / 1.0056,
        TOL,
    );
    assert!(
        site.notes
            .iter()
            .any(|n| n.contains("0.85") && n.contains("45 A"))
    );
}

#[test]
fn plug_flow_capacity_of_the_three_site_cases() {
    // reference-data §5: 3022 / 3786 / 4275 t/h against 2374 / 2995 / 3093 t/h measured.
    let expected = [
        (
            "models/cv013_before.toml",
            0.790 * 1.765 * 0.7,
            3022.0,
            2374.0,
        ),
        ("models/cv014.toml", 0.990 * 1.765 * 0.7, 3786.0, 2995.0),
        ("models/cv404.toml", 0.885 * 1.950 * 0.8, 4275.0, 3093.0),
    ];
    for (file, q, spec_tph, measured) in expected {
        let s = Scenario::builtin(file).unwrap();
        let c = calc::capacity_case(&s);
        close(file, c.estimate_kg_s * 3.6, q * 860.0 * 3.6, 1e-12);
        close(file, c.estimate_kg_s * 3.6, spec_tph, TOL);
        close(file, c.measured_kg_s.unwrap() * 3.6, measured, 1e-12);
        close(file, c.ratio.unwrap(), spec_tph / measured, TOL);
    }
    // The skirt channel under the side ledges full at belt speed: side height × Bs × v × ρ,
    // from the reference-data §5 table; the three site cases lie within −4 … +3 % of it.
    for (file, channel_m3_s, measured) in [
        ("models/cv013_before.toml", 0.615 * 1.765 * 0.7, 2374.0),
        ("models/cv014.toml", 0.805 * 1.765 * 0.7, 2995.0),
        ("models/cv404.toml", 0.615 * 1.950 * 0.8, 3093.0),
    ] {
        let c = calc::capacity_case(&Scenario::builtin(file).unwrap());
        let q = channel_m3_s * 860.0 * 3.6;
        close(file, c.channel_estimate_kg_s * 3.6, q, 1e-12);
        let r = c.channel_ratio.unwrap();
        assert!(
            (r - q / measured).abs() < 1e-12 && (r - 1.0).abs() < 0.05,
            "{file}: {r}"
        );
    }
    // The report's capacity list holds all three, in the order of reference-data §5.
    let r = calc::run(
        &Scenario::default_builtin().unwrap(),
        &CalcOptions::default(),
    )
    .unwrap();
    let names: Vec<&str> = r.capacity.iter().map(|c| c.source.as_str()).collect();
    assert_eq!(
        names,
        [
            "built-in models/cv013_before.toml",
            "built-in models/cv014.toml",
            "built-in models/cv404.toml"
        ]
    );
}

#[test]
fn din22101_terms_follow_their_formulas() {
    let s = cv014();
    let r = calc::conveyor_resistance(&s).unwrap();
    let m2 = calc::method2(
        s.hopper.as_ref().unwrap(),
        &s.material,
        0.0,
        Variant::Corrected,
    )
    .unwrap();
    // Main resistance from the scenario's documented values (f 0.030, m'R 230, m'B 58 kg/m).
    let q = 3000.0 / 3.6;
    let fh =
        0.030 * G * (16.0 * (230.0 + 2.0 * 58.0) + m2.vertical_load_n / G + (16.0 - LH) * q / 0.7);
    close("FH", r.main_n, fh, 1e-9);
    // Skirt friction μ2·Iv²·ρ·g·l/(v²·b1²) with μ2 0.6, ρ 800, l 7.28 m, b1 = Bs.
    let iv = q / 800.0;
    let skirt = 0.6 * iv * iv * 800.0 * G * 7.28 / (0.7 * 0.7 * BS * BS);
    let item = r
        .items
        .iter()
        .find(|i| i.name.starts_with("skirt-board"))
        .unwrap();
    close("skirt friction", item.force_n, skirt, 1e-9);
    // Totals are the sums of the items; the override is what the chains use.
    let sum: f64 = r.items.iter().map(|i| i.force_n).sum();
    close("Σ items", r.din22101_n, sum, 1e-12);
    close("used = override", r.used_n, 45.82e3, 1e-12);
    assert!(r.items.iter().all(|i| !i.sources.is_empty()));
}

#[test]
fn without_override_the_din_estimate_is_used() {
    let text = feeder_model::scenario::BUILTINS[1]
        .text
        .replace("override_kn = 45.82", "")
        .replace(
            "override_source = \"seed 8.3 (ISO 5048 / DIN 22101, calculation not shown)\"",
            "",
        );
    let s = Scenario::from_toml(&text, feeder_model::scenario::Origin::Builtin("test")).unwrap();
    let r = calc::run(
        &s,
        &CalcOptions {
            chain: Chain::Corrected,
        },
    )
    .unwrap();
    let res = r.resistance.as_ref().unwrap();
    assert!(res.override_n.is_none());
    close(
        "chain uses DIN",
        r.corrected_chain.as_ref().unwrap().resistance_n,
        res.din22101_n,
        1e-12,
    );
}

#[test]
fn cv404_has_only_the_capacity_case() {
    let s = Scenario::builtin("models/cv404.toml").unwrap();
    let r = calc::run(&s, &CalcOptions::default()).unwrap();
    assert!(r.method1.is_none() && r.seed_chain.is_none() && r.site.is_none());
    assert_eq!(r.skipped.len(), 4);
    let err = calc::conveyor_resistance(&s).unwrap_err().to_string();
    assert!(
        err.contains("[feeder]") && err.contains("cv404.toml"),
        "{err}"
    );
}

#[test]
fn table16_site_figures_mix_the_design_and_site_efficiencies() {
    // reference-data §4: Table 16 conveyor resistances site 46.53 kN, site total 137.42 kN.
    let r = calc::run(&cv014(), &CalcOptions::default()).unwrap();
    let (res, total) = r.table16.unwrap();
    close("Table 16 site resistance", res / 1e3, 46.53, TOL);
    close("Table 16 site total", total / 1e3, 137.42, TOL);
    close("formula", res, 34.98e3 * 0.96 * 0.97 / 0.7, 1e-9);
}
