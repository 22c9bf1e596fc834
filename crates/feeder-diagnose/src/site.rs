//! The seed's own site data (section 9.4, Table 16; reference-data §4) diagnosed against the drive
//! model: 132 A during the loaded start-up and 45 A running empty at 525 V, turned into
//! power with a constant cos φ = 0.85. The drive model's steady state (equivalent circuit +
//! coupling + gearbox) gives the current as a function of the belt force, with the power
//! factor from the physics, so each reading maps to a force without assuming cos φ.
//!
//! What the constant power factor leaves out (reference-data §4, §8): at 45 A the motor runs at
//! light load, its current is mostly magnetizing current and its power factor is far below
//! 0.85 — so the empty-running power, the empty resistance and therefore the shear found by
//! difference are biased.

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use feeder_model::report::{Row, Section, Table};

use super::drive::DriveModel;
use super::model::ActiveEffect;

/// The site figures as the seed gives them (read from `models/recordings/seed_site.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteFigures {
    /// Supply line-line voltage, V (525).
    pub line_voltage_v: f64,
    /// Clamp reading during the loaded start-up (acceleration), A (132).
    pub startup_current_a: f64,
    /// Clamp reading running empty, A (45).
    pub empty_current_a: f64,
    /// Power factor the seed assumes for both, - (0.85 "@ 90 % of full load").
    pub assumed_power_factor: f64,
    /// Coupling efficiency the seed uses, - (0.97).
    pub coupling_efficiency: f64,
    /// Gearbox efficiency, - (0.97).
    pub gearbox_efficiency: f64,
    /// Belt speed, m/s (0.7).
    pub belt_speed_mps: f64,
    /// The seed's printed results.
    pub seed: SeedResults,
}

/// The seed's printed results (section 9.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeedResults {
    /// Start-up power, kW (102.60).
    pub startup_power_kw: f64,
    /// Empty running power, kW (34.98).
    pub empty_power_kw: f64,
    /// Total force at start-up, kN (137.91).
    pub startup_force_kn: f64,
    /// Total force running empty, kN (47.01).
    pub empty_force_kn: f64,
    /// Horizontal shear by difference, kN (90.89).
    pub shear_kn: f64,
}

impl SiteFigures {
    /// Read and validate; errors name the file and field.
    pub fn read(path: &Path) -> Result<SiteFigures> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("read {}", path.display()))?;
        let f: SiteFigures =
            toml::from_str(&text).with_context(|| format!("{}: invalid", path.display()))?;
        for (name, v, lo, hi) in [
            ("line_voltage_v", f.line_voltage_v, 100.0, 1e4),
            ("startup_current_a", f.startup_current_a, 0.1, 1e4),
            ("empty_current_a", f.empty_current_a, 0.1, 1e4),
            ("assumed_power_factor", f.assumed_power_factor, 0.05, 1.0),
            ("coupling_efficiency", f.coupling_efficiency, 0.5, 1.0),
            ("gearbox_efficiency", f.gearbox_efficiency, 0.5, 1.0),
            ("belt_speed_mps", f.belt_speed_mps, 0.01, 10.0),
        ] {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                anyhow::bail!("{}: field `{name}` = {v} outside {lo}…{hi}", path.display());
            }
        }
        Ok(f)
    }
}

/// One reading mapped through the model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reading {
    /// Measured current, A.
    pub current_a: f64,
    /// Belt force (resistance + shear) that gives this current in the model, kN.
    pub force_kn: f64,
    /// Electrical input power there, kW.
    pub power_kw: f64,
    /// Power factor there (physics, not assumed).
    pub power_factor: f64,
    /// Active (in-phase) share of the current, A = I·cos φ.
    pub active_current_a: f64,
    /// Reactive (magnetizing) share, A = I·sin φ.
    pub reactive_current_a: f64,
}

/// The result of the site check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SiteCheck {
    /// The figures checked.
    pub figures: SiteFigures,
    /// Seed's formula recomputed: √3·V·I·cos φ, kW (start-up, empty).
    pub seed_formula_kw: [f64; 2],
    /// Model: loaded start-up reading.
    pub startup: Reading,
    /// Model: empty running reading.
    pub empty: Reading,
    /// Shear by difference with the model's forces, kN.
    pub shear_kn: f64,
    /// Motor current with no belt force at all (coupling, gearbox, motor losses only), A.
    pub no_load_current_a: f64,
    /// Current the model gives for the seed's empty force 47.01 kN, A.
    pub current_at_seed_empty_force_a: f64,
    /// The empty reading redone over the data sheet's no-load current range.
    pub magnetizing_range: Vec<MagnetizingCase>,
    /// Findings in words.
    pub findings: Vec<String>,
}

/// The site readings with another no-load current (magnetizing reactance scaled).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MagnetizingCase {
    /// No-load current of the motor so scaled, A.
    pub no_load_current_a: f64,
    /// Scale of X_m (effect `motor_magnetizing`).
    pub magnetizing_scale: f64,
    /// The 45 A reading mapped through it.
    pub empty: Reading,
    /// Shear by difference, kN.
    pub shear_kn: f64,
    /// Total force of the 132 A reading, kN.
    pub startup_force_kn: f64,
}

/// Steady current [A], power [W] and pf at belt force `force_n` (empty belt, no shear),
/// with the magnetizing reactance scaled by `mag` (effect `motor_magnetizing`) if given.
fn steady_at(
    model: &DriveModel,
    v: f64,
    force_n: f64,
    mag: Option<f64>,
) -> Result<(f64, f64, f64)> {
    let effects: Vec<ActiveEffect> = match mag {
        Some(sc) => vec![ActiveEffect {
            index: model
                .index_of("motor_magnetizing")
                .context("catalogue has no motor_magnetizing")?,
            params: vec![sc],
        }],
        None => vec![],
    };
    let p = model
        .data_sheet_params(v, drivetrain::LoadSpec::empty(force_n), &effects)
        .map_err(anyhow::Error::msg)?;
    let sp = drivetrain::steady_running(&p, 0.0).context("steady state")?;
    Ok((sp.motor.current_a, sp.motor.p_in_w, sp.motor.power_factor))
}

/// Belt force giving `current_a` (bisection on the monotonic current–force curve).
fn force_for_current(
    model: &DriveModel,
    v: f64,
    current_a: f64,
    mag: Option<f64>,
) -> Result<Option<f64>> {
    let (i0, _, _) = steady_at(model, v, 0.0, mag)?;
    if current_a <= i0 {
        return Ok(None);
    }
    let (mut lo, mut hi) = (0.0, 160e3);
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        match steady_at(model, v, m, mag) {
            Ok((i, _, _)) if i < current_a => lo = m,
            _ => hi = m,
        }
    }
    Ok(Some(0.5 * (lo + hi)))
}

fn reading(model: &DriveModel, v: f64, current_a: f64, mag: Option<f64>) -> Result<Reading> {
    let f = force_for_current(model, v, current_a, mag)?.unwrap_or(0.0);
    let (i, p, pf) = steady_at(model, v, f, mag)?;
    let _ = i;
    Ok(Reading {
        current_a,
        force_kn: f / 1e3,
        power_kw: p / 1e3,
        power_factor: pf,
        active_current_a: current_a * pf,
        reactive_current_a: current_a * (1.0 - pf * pf).max(0.0).sqrt(),
    })
}

/// Map the site readings through the model and say what the constant cos φ leaves out.
pub fn check(model: &DriveModel, fig: &SiteFigures) -> Result<SiteCheck> {
    let v = fig.line_voltage_v;
    let s3 = 3f64.sqrt();
    let seed_formula_kw = [
        s3 * v * fig.startup_current_a * fig.assumed_power_factor / 1e3,
        s3 * v * fig.empty_current_a * fig.assumed_power_factor / 1e3,
    ];
    let startup = reading(model, v, fig.startup_current_a, None)?;
    let empty = reading(model, v, fig.empty_current_a, None)?;
    let (no_load_current_a, _, _) = steady_at(model, v, 0.0, None)?;
    let (current_at_seed_empty_force_a, _, _) =
        steady_at(model, v, fig.seed.empty_force_kn * 1e3, None)?;
    // the data sheet's no-load current is an estimate (0.25–0.35 × I_N, reference-data §8; ≈ 40 A in
    // the reference data's consistency check): redo the empty reading over that range with the
    // magnetizing reactance scaled (effect `motor_magnetizing`, I₀ ∝ 1/scale roughly)
    let i_n = model.params().motor.datasheet.rated_current_a;
    let mut magnetizing_range = Vec::new();
    for target in [0.25 * i_n, 40.0, 0.35 * i_n] {
        // bisection on the scale for the no-load current
        let (mut lo, mut hi) = (0.6, 1.6);
        for _ in 0..40 {
            let m = 0.5 * (lo + hi);
            let (i0, _, _) = steady_at(model, v, 0.0, Some(m))?;
            if i0 > target {
                lo = m;
            } else {
                hi = m;
            }
        }
        let sc = 0.5 * (lo + hi);
        let (i0, _, _) = steady_at(model, v, 0.0, Some(sc))?;
        let r = reading(model, v, fig.empty_current_a, Some(sc))?;
        let st = reading(model, v, fig.startup_current_a, Some(sc))?;
        magnetizing_range.push(MagnetizingCase {
            no_load_current_a: i0,
            magnetizing_scale: sc,
            empty: r,
            shear_kn: st.force_kn - 0.0,
            startup_force_kn: st.force_kn,
        });
    }
    for m in magnetizing_range.iter_mut() {
        m.shear_kn = m.startup_force_kn - m.empty.force_kn;
    }
    let shear_kn = startup.force_kn - empty.force_kn;
    let mut findings = Vec::new();
    if empty.force_kn < 0.5 {
        findings.push(format!(
            "with the data-sheet fit's no-load current of {no_load_current_a:.1} A, {:.0} A \
             leaves no room for any belt load: the site reading is evidence that this motor's \
             magnetizing current is lower than the fit's (see the range below)",
            fig.empty_current_a
        ));
    }
    findings.push(format!(
        "constant power factor: at {:.0} A empty running the model's power factor is {:.2}, \
         not {:.2}; the motor's no-load (magnetizing) current alone is {:.1} A, so {:.0} % of \
         the 45 A reading is reactive (magnetizing) current",
        fig.empty_current_a,
        empty.power_factor,
        fig.assumed_power_factor,
        no_load_current_a,
        100.0 * empty.reactive_current_a / fig.empty_current_a
    ));
    let mr = &magnetizing_range;
    findings.push(format!(
        "the no-load current is a data-sheet estimate (0.25–0.35 × I_N): with I₀ = {:.1} / {:.1} / \
         {:.1} A the 45 A reading means {:.1} / {:.1} / {:.1} kW input, {:.1} / {:.1} / {:.1} kN \
         empty resistance, power factor {:.2} / {:.2} / {:.2}; the site's own empty-running \
         measurement fixes the motor's magnetizing current better than it fixes the resistance",
        mr[0].no_load_current_a,
        mr[1].no_load_current_a,
        mr[2].no_load_current_a,
        mr[0].empty.power_kw,
        mr[1].empty.power_kw,
        mr[2].empty.power_kw,
        mr[0].empty.force_kn,
        mr[1].empty.force_kn,
        mr[2].empty.force_kn,
        mr[0].empty.power_factor,
        mr[1].empty.power_factor,
        mr[2].empty.power_factor,
    ));
    findings.push(format!(
        "empty running power is {:.1} kW, not the seed's {:.2} kW (√3·V·I·0.85); the empty \
         resistance it implies is {:.1} kN, not {:.2} kN — with the seed's {:.2} kN the model \
         would draw {:.1} A, not {:.0} A",
        empty.power_kw,
        fig.seed.empty_power_kw,
        empty.force_kn,
        fig.seed.empty_force_kn,
        fig.seed.empty_force_kn,
        current_at_seed_empty_force_a,
        fig.empty_current_a
    ));
    findings.push(format!(
        "the {:.0} A start-up reading is near rated load, where 0.85 is close to the model's \
         {:.2}: total force {:.1} kN vs the seed's {:.2} kN; the shear by difference becomes \
         {:.1} kN instead of {:.2} kN (the split between resistance and shear is what the \
         constant cos φ biases)",
        fig.startup_current_a,
        startup.power_factor,
        startup.force_kn,
        fig.seed.startup_force_kn,
        shear_kn,
        fig.seed.shear_kn
    ));
    findings.push(
        "the start-up reading is a clamp-meter RMS during acceleration: a meter with a long \
         RMS window (effect `meter_lag`) reads a smoothed value — diagnose a recorded start \
         to check"
            .into(),
    );
    Ok(SiteCheck {
        figures: fig.clone(),
        seed_formula_kw,
        startup,
        empty,
        shear_kn,
        no_load_current_a,
        current_at_seed_empty_force_a,
        magnetizing_range,
        findings,
    })
}

/// The site check as a table with the seed's values beside ours, then the findings.
pub fn report(c: &SiteCheck) -> String {
    let f = &c.figures;
    let mut t = Table::new("Seed site data (section 9.4, Table 16) against the drive model");
    let mut s = Section::new("seed's formula P = √3·V·I·cos φ with cos φ 0.85");
    s.push(
        Row::new("start-up power", "kW", c.seed_formula_kw[0])
            .seed(Some(f.seed.startup_power_kw))
            .note("recomputed; the seed is 0.56 % high (reference-data §4)"),
    );
    s.push(
        Row::new("empty running power", "kW", c.seed_formula_kw[1])
            .seed(Some(f.seed.empty_power_kw)),
    );
    t.push(s);
    let mut s = Section::new("drive model (power factor from the physics)");
    s.push(
        Row::new("no-load (magnetizing) current", "A", c.no_load_current_a)
            .note("no belt force: motor, coupling and gearbox losses only"),
    );
    s.push(
        Row::new("empty: power factor at 45 A", "-", c.empty.power_factor)
            .seed(Some(f.assumed_power_factor))
            .note("assumed constant by the seed"),
    );
    s.push(
        Row::new("empty: electrical power", "kW", c.empty.power_kw)
            .seed(Some(f.seed.empty_power_kw)),
    );
    s.push(
        Row::new(
            "empty: reactive share of 45 A",
            "A",
            c.empty.reactive_current_a,
        )
        .note("I·sin φ: magnetizing current"),
    );
    s.push(
        Row::new("empty: belt force (resistance)", "kN", c.empty.force_kn)
            .seed(Some(f.seed.empty_force_kn))
            .note("force that draws 45 A in the model"),
    );
    s.push(
        Row::new(
            "current at the seed's 47.01 kN",
            "A",
            c.current_at_seed_empty_force_a,
        )
        .seed(Some(f.empty_current_a)),
    );
    s.push(
        Row::new(
            "start-up: power factor at 132 A",
            "-",
            c.startup.power_factor,
        )
        .seed(Some(f.assumed_power_factor)),
    );
    s.push(
        Row::new("start-up: electrical power", "kW", c.startup.power_kw)
            .seed(Some(f.seed.startup_power_kw)),
    );
    s.push(
        Row::new("start-up: belt force", "kN", c.startup.force_kn)
            .seed(Some(f.seed.startup_force_kn))
            .note("steady-state equivalent: 132 A read during acceleration"),
    );
    s.push(
        Row::new("shear by difference", "kN", c.shear_kn)
            .seed(Some(f.seed.shear_kn))
            .note("the DEM calibration target rests on this split"),
    );
    t.push(s);
    let mut s =
        Section::new("empty reading over the no-load current range (effect motor_magnetizing)");
    for m in &c.magnetizing_range {
        let tag = format!("I₀ {:.1} A", m.no_load_current_a);
        s.push(
            Row::new(format!("{tag}: power factor"), "-", m.empty.power_factor)
                .seed(Some(f.assumed_power_factor)),
        );
        s.push(
            Row::new(format!("{tag}: empty power"), "kW", m.empty.power_kw)
                .seed(Some(f.seed.empty_power_kw)),
        );
        s.push(
            Row::new(format!("{tag}: empty resistance"), "kN", m.empty.force_kn)
                .seed(Some(f.seed.empty_force_kn))
                .note(format!("X_m scale {:.3}", m.magnetizing_scale)),
        );
        s.push(
            Row::new(format!("{tag}: shear by difference"), "kN", m.shear_kn)
                .seed(Some(f.seed.shear_kn)),
        );
    }
    t.push(s);
    let mut out = t.to_string();
    out.push_str("\nWhat the constant power factor leaves out:\n");
    for x in &c.findings {
        out.push_str(&format!("  - {x}\n"));
    }
    out
}
