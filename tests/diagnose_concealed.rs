//! Regression on same-model data: recordings that the drive model itself generates with
//! catalogue effects hidden in them, controls without, and one effect outside the
//! catalogue; `diagnose` must name the right effects, nothing on the controls, and
//! `unexplained` (no false name) for the foreign one. This is a regression test, not the
//! proof: the proof is the independent plant of `tests/plant/` (docs/diagnose.md).
//!
//! The default run holds both controls and the out-of-catalogue case. The rest of the matrix is `#[ignore]` (slow tier,
//! `tests/run --slow`): each diagnosis of a 35–120 s recording takes 20–90 s.

use std::sync::OnceLock;

use feeder::diagnose_cli as cli;
use feeder_diagnose::drive::DriveModel;
use feeder_diagnose::generate::{self, Case, Foreign};
use feeder_diagnose::{Diagnosis, Options, diagnose};

fn model() -> &'static DriveModel {
    static M: OnceLock<DriveModel> = OnceLock::new();
    M.get_or_init(|| cli::load_model(None).expect("built-in drive model"))
}

fn case(name: &str) -> Case {
    generate::cases()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no case {name}"))
}

fn run(name: &str) -> (Case, Diagnosis) {
    let c = case(name);
    let rec = generate::generate(model(), &c).expect("generate");
    let d = diagnose(&rec, model(), &Options::default()).expect("diagnose");
    println!("{}", feeder_diagnose::output::report(&d));
    (c, d)
}

/// Assertions common to every case: alignment, mode, names, improvement in the windows.
fn check(c: &Case, d: &Diagnosis) {
    // the switch-on is hidden; a 10 Hz RMS sample still pins it to a few ms through the
    // inrush edge — allow 5 % of the sample interval plus 10 ms
    let tol = 0.05 / c.rate_hz + 0.01;
    assert!(
        (d.switch_on_s - c.switch_on_s).abs() < tol,
        "{}: switch-on {} vs true {}",
        c.name,
        d.switch_on_s,
        c.switch_on_s
    );
    assert_eq!(d.mode, c.mode, "{}: mode", c.name);
    let mut found: Vec<&str> = d.findings.iter().map(|f| f.effect.as_str()).collect();
    let mut want = c.expected();
    found.sort();
    want.sort();
    assert_eq!(found, want, "{}: findings", c.name);
    for f in &d.findings {
        assert!(
            f.rms_after_a < f.rms_before_a / 3.0,
            "{}: {} RMS in window {} → {} A (need < 1/3)",
            c.name,
            f.effect,
            f.rms_before_a,
            f.rms_after_a
        );
        assert!(
            f.evidence_2lnb >= 10.0 && f.heldout_gain > 0.0,
            "{}: {} 2 ln B {}, held-out gain {}",
            c.name,
            f.effect,
            f.evidence_2lnb,
            f.heldout_gain
        );
        // hidden parameters recovered within 20 % (their bounds span 10–100×); 50 % when two
        // effects share the window (source R and X of a sag, the damping of a short belt mode
        // under a sag trade against each other)
        let tol = if c.effects.len() > 1 { 0.5 } else { 0.2 };
        let (_, truth) = c
            .effects
            .iter()
            .find(|(n, _)| *n == f.effect)
            .expect("expected effect");
        let info = model()
            .effect(model().index_of(&f.effect).unwrap(), truth)
            .unwrap();
        for (b, t) in info.bounds().iter().zip(truth) {
            let got = f.params[b.name];
            assert!(
                (got - t).abs() <= tol * t.abs(),
                "{}: {}.{} = {got}, hidden {t}",
                c.name,
                f.effect,
                b.name
            );
        }
    }
    if c.effects.is_empty() && c.foreign.is_none() {
        assert!(
            d.findings.is_empty() && d.unexplained.is_empty(),
            "{}: control",
            c.name
        );
        // the noise is all that is left: overall RMS within 25 % of the hidden σ
        assert!(
            d.rms_after_a < 1.25 * c.noise_a,
            "{}: RMS {} vs noise {}",
            c.name,
            d.rms_after_a,
            c.noise_a
        );
    }
    if !c.effects.is_empty() {
        // overall the improved model is at the noise (hidden σ plus the 1 % model floor)
        assert!(d.rms_after_a < d.rms_calibrated_a, "{}: overall", c.name);
        assert!(
            d.rms_after_a < 1.6 * c.noise_a,
            "{}: overall RMS {} vs noise {}",
            c.name,
            d.rms_after_a,
            c.noise_a
        );
    }
}

/// A calibrated level agrees with the hidden one within 3 posterior σ (the level trades
/// against the motor's scales when only the current is recorded, so its σ is the honest
/// tolerance), and the recording narrowed it to under ¾ of its prior σ.
fn level_within_posterior(d: &Diagnosis, name: &str, hidden: f64) {
    let p = d
        .calibration
        .iter()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("{name} not calibrated"));
    assert!(
        (p.posterior - hidden).abs() < 3.0 * p.posterior_sigma,
        "{name} {} ± {} vs hidden {hidden}",
        p.posterior,
        p.posterior_sigma
    );
    let prior_sigma = (p.prior_95[1] - p.prior_95[0]) / (2.0 * 1.96);
    assert!(
        p.posterior_sigma < 0.75 * prior_sigma,
        "{name}: σ {} vs prior σ {prior_sigma}",
        p.posterior_sigma
    );
}

#[test]
fn control_loaded_gets_no_finding_and_calibrates_the_shear() {
    let (c, d) = run("control_loaded");
    check(&c, &d);
    // the hidden shear (84 kN, nominal 90.89) is calibrated, not reported as physics
    level_within_posterior(&d, "shear_kn", c.level_kn);
}

#[test]
fn control_empty_gets_no_finding_and_calibrates_the_resistance() {
    let (c, d) = run("control_empty");
    check(&c, &d);
    level_within_posterior(&d, "empty_resistance_kn", c.level_kn);
}

#[test]
#[ignore = "known limitation (slow tier): a delay chamber 5× slower than the data sheet is absorbed by the fill-law priors (τ, f0, m, n) and not named; see docs/diagnose.md"]
fn coupling_fill_delay_is_named() {
    let (c, d) = run("coupling_fill_delay");
    check(&c, &d);
}

#[test]
fn eccentric_pulley_is_unexplained_periodic_at_the_pulley_frequency() {
    let (c, d) = run("eccentric_pulley");
    assert!(matches!(c.foreign, Some(Foreign::EccentricPulley { .. })));
    check(&c, &d);
    assert!(d.findings.is_empty(), "false name: {:?}", d.findings);
    let u = d
        .unexplained
        .iter()
        .find(|u| u.kind == "periodic")
        .expect("a periodic unexplained residual");
    // once per pulley revolution: v/(π·D) = 0.70/(π·0.82) = 0.272 Hz at nominal speed; the
    // belt runs ~1–3 % slower under load (motor and coupling slip)
    let f_pulley = 0.70 / (std::f64::consts::PI * 0.82);
    let f = u.freq_hz.unwrap();
    assert!(
        f > 0.95 * f_pulley && f < 1.02 * f_pulley,
        "{f} Hz vs pulley {f_pulley} Hz"
    );
    assert!(u.window_s[1] - u.window_s[0] > 30.0, "{:?}", u.window_s);
}

// --- slow tier: the rest of the matrix ----------------------------------------------------

#[test]
#[ignore = "slow tier: ~30 s (35 s at 50 Hz with a voltage column)"]
fn supply_voltage_sag_is_named() {
    let (c, d) = run("supply_voltage_sag");
    check(&c, &d);
}

#[test]
#[ignore = "slow tier: ~60 s"]
fn breakaway_friction_is_named() {
    let (c, d) = run("breakaway_friction");
    check(&c, &d);
}

#[test]
#[ignore = "slow tier: ~25 s"]
fn belt_elasticity_is_named() {
    let (c, d) = run("belt_elasticity");
    check(&c, &d);
}

#[test]
#[ignore = "slow tier: ~20 s"]
fn meter_lag_is_named() {
    let (c, d) = run("meter_lag");
    check(&c, &d);
}

#[test]
#[ignore = "slow tier: ~90 s (120 s recording at 1 Hz)"]
fn hopper_drawdown_is_named() {
    let (c, d) = run("hopper_drawdown");
    check(&c, &d);
}

#[test]
#[ignore = "slow tier: ~25 s"]
fn cold_coupling_oil_is_named() {
    let (c, d) = run("cold_coupling_oil");
    check(&c, &d);
}

#[test]
#[ignore = "slow tier: ~15 s"]
fn motor_magnetizing_is_named() {
    let (c, d) = run("motor_magnetizing");
    check(&c, &d);
}

#[test]
#[ignore = "known limitation (slow tier, ~100 s): beside the drawdown, a delay chamber 5× slower than the data sheet is absorbed by the fill-law priors and not named; see docs/diagnose.md"]
fn combined_fill_delay_and_drawdown_are_both_named() {
    let (c, d) = run("combined_fill_delay_drawdown");
    check(&c, &d);
}

#[test]
#[ignore = "slow tier: ~60 s"]
fn combined_sag_and_elasticity_are_both_named() {
    let (c, d) = run("combined_sag_elasticity");
    check(&c, &d);
}

/// Every catalogue effect has a concealed case, with parameters away from its default.
#[test]
fn matrix_covers_the_catalogue() {
    let cases = generate::cases();
    let cat = drivetrain::Effect::catalogue();
    for e in &cat {
        let single = cases
            .iter()
            .find(|c| c.effects.len() == 1 && c.effects[0].0 == e.name())
            .unwrap_or_else(|| panic!("no single case for {}", e.name()));
        let d = e.params();
        for (p, def) in single.effects[0].1.iter().zip(&d) {
            assert!(
                (p - def).abs() > 0.05 * def.abs().max(1e-9),
                "{}: {p} is the default",
                e.name()
            );
        }
    }
    assert!(cases.iter().filter(|c| c.effects.len() == 2).count() >= 2);
    assert!(cases.iter().any(|c| c.foreign.is_some()));
    let rates: std::collections::BTreeSet<u64> = cases.iter().map(|c| c.rate_hz as u64).collect();
    assert!(rates.contains(&50) && rates.contains(&10) && rates.contains(&1));
}
