//! The report: every figure beside the site's with the difference, and the physical
//! consistency of the site figures.

use super::*;

/// The site-figure consistency checks on the fitted drive (steady state).
pub fn consistency(params: &DriveParams) -> Consistency {
    let mut q = params.clone();
    q.conveyor.load_mass_kg_m = 0.0;
    q.load = LoadSpec::empty(0.0);
    let no_load = steady_running(&q, 0.0)
        .map(|s| s.motor.current_a)
        .unwrap_or(f64::NAN);
    q.load = LoadSpec::empty(SITE_EMPTY_FORCE_N);
    let at_seed = steady_running(&q, 0.0).ok();
    let r45 = resistance_for_current(params, SITE_EMPTY_CURRENT_A);
    let p45 = r45.and_then(|r| {
        q.load = LoadSpec::empty(r);
        steady_running(&q, 0.0).ok().map(|s| s.motor.p_in_w)
    });
    q.load = LoadSpec::empty(SITE_EMPTY_FORCE_N + SITE_SHEAR_N);
    let at_total = steady_running(&q, 0.0).ok();
    Consistency {
        no_load_current_a: no_load,
        current_at_seed_empty_force_a: at_seed.map(|s| s.motor.current_a),
        pf_at_seed_empty_force: at_seed.map(|s| s.motor.power_factor),
        resistance_for_45a_n: r45,
        power_at_45a_w: p45,
        current_at_site_total_force_a: at_total.map(|s| s.motor.current_a),
    }
}

pub(super) fn pct(a: f64, b: f64) -> f64 {
    100.0 * (a / b - 1.0)
}

pub(super) fn opt_pct(a: Option<f64>, b: Option<f64>) -> f64 {
    match (a, b) {
        (Some(a), Some(b)) if b != 0.0 => pct(a, b),
        _ => f64::NAN,
    }
}

/// The printed report.
///
/// Long because flat: one row per figure, in the printed order.
pub fn table(r: &StartupReport) -> Table {
    let (l, e) = (&r.loaded_fig, &r.empty_fig);
    let i_n = r.params.motor.datasheet.rated_current_a;
    let mut t = Table::new(format!(
        "feeder startup: start-up current prediction, {} (full hopper, DOL)",
        r.scenario_file
    ));
    t.header.push(format!("drive: {}", r.loaded.drive));
    t.header.push(format!("belt load: {}", r.loaded.load));
    t.header.push(format!(
        "master: {:?}, macro step {} ms, force {:?}; drive parameters {} (motor circuit fitted to \
         the data sheet, reference-data §8 estimates)",
        r.loaded.options.scheme,
        r.loaded.options.macro_step_s * 1e3,
        r.loaded.options.extrapolation,
        r.params_file
    ));

    let mut s = Section::new("Start-up, full hopper (t = 0: switch-on)");
    s.push(
        Row::new("inrush peak, one-cycle RMS", "A", l.inrush_peak_rms_a)
            .decimals(0)
            .note(format!(
                "{:.1} x I_N; instantaneous peak {:.0} A (DC offset)",
                l.inrush_peak_rms_a / i_n,
                l.inrush_peak_instant_a
            )),
    );
    if let Some(d) = l.inrush_duration_s {
        s.push(
            Row::new("inrush duration (RMS > 2 x I_N)", "s", d)
                .decimals(2)
                .note("motor run-up against the filling coupling"),
        );
    }
    match l.breakaway_s {
        Some(b) => s.push(
            Row::new("belt breakaway after switch-on", "s", b)
                .decimals(2)
                .note(format!(
                    "coupling delay chamber fills until the drive force exceeds resistance + \
                     the load's shear at standstill {:.1} kN (largest shear {:.1} kN)",
                    r.loaded.samples[0].f_load_n / 1e3,
                    l.shear_peak_n / 1e3
                )),
        ),
        None => s.note("the belt did not break away within the run"),
    }
    match (l.full_speed_s, l.breakaway_s) {
        (Some(f), b) => {
            s.push(
                Row::new("time to full speed (95 % of 0.70 m/s)", "s", f)
                    .decimals(2)
                    .note("after switch-on"),
            );
            if let Some(b) = b {
                s.push(
                    Row::new("  of which belt acceleration", "s", f - b)
                        .decimals(2)
                        .seed(Some(SEED_FULL_SPEED_S))
                        .note("seed 10.4: 0 -> 0.70 m/s in 4 s was a ramp prescribed to the DEM belt, not a drive result"),
                );
            }
        }
        (None, _) => s.note("the belt did not reach 95 % of 0.70 m/s within the run"),
    }
    t.push(s);

    let mut s = Section::new("Running (mean of the last 2 s)");
    s.push(
        Row::new("loaded running current", "A", l.current_a)
            .seed(Some(SITE_LOADED_CURRENT_A))
            .note("site 'start-up current' 132 A (clamp meter, belt running full)"),
    );
    s.push(
        Row::new("  power factor, loaded", "", l.power_factor)
            .decimals(3)
            .seed(Some(SITE_POWER_FACTOR))
            .note("seed assumes 0.85; ours from the circuit"),
    );
    s.push(
        Row::new("  active power, loaded", "kW", l.power_w / 1e3)
            .seed(Some(102.60))
            .note("seed: sqrt3 x 525 V x 132 A x 0.85"),
    );
    s.push(
        Row::new("  hopper shear force", "kN", l.shear_n / 1e3)
            .seed(Some(SITE_SHEAR_N / 1e3))
            .note(match r.fidelity {
                Fidelity::Surrogate => {
                    "the load curve's running level: the DEM's steady shear at the friction calibrated to 90.89 kN (so not an independent figure)"
                }
                Fidelity::Dem => "feeder DEM, mean over the macro steps of the last 2 s",
            }),
    );
    s.push(
        Row::new("  belt speed, loaded", "m/s", l.belt_speed_mps)
            .seed(Some(0.70))
            .note("0.70 m/s is the zero-slip figure; coupling + motor slip"),
    );
    if let Some((file, d)) = &r.site_curve {
        s.push(
            Row::new("loaded running current, site-level curve", "A", d.current_a)
                .seed(Some(SITE_LOADED_CURRENT_A))
                .note(format!(
                    "drive check: the full hopper on {}, the site's back-calculated shear by construction",
                    Path::new(file)
                        .file_name()
                        .map(|f| f.to_string_lossy().into_owned())
                        .unwrap_or_else(|| file.clone()),
                )),
        );
        s.push(
            Row::new(
                "  hopper shear force, site-level curve",
                "kN",
                d.shear_n / 1e3,
            )
            .seed(Some(SITE_SHEAR_N / 1e3))
            .note(format!(
                "largest shear {:.1} kN; breakaway {}, full speed {}",
                d.shear_peak_n / 1e3,
                d.breakaway_s
                    .map(|t| format!("{t:.2} s"))
                    .unwrap_or_else(|| "none".into()),
                d.full_speed_s
                    .map(|t| format!("{t:.2} s"))
                    .unwrap_or_else(|| "not reached".into())
            )),
        );
    }
    s.push(
        Row::new("empty running current", "A", e.current_a)
            .seed(Some(SITE_EMPTY_CURRENT_A))
            .note(format!(
                "empty belt, DIN 22101 empty resistance {:.2} kN (no material)",
                r.empty_resistance_n / 1e3
            )),
    );
    s.push(
        Row::new("  power factor, empty", "", e.power_factor)
            .decimals(3)
            .seed(Some(SITE_POWER_FACTOR))
            .note("light load: mostly magnetizing current"),
    );
    s.push(
        Row::new("  active power, empty", "kW", e.power_w / 1e3)
            .seed(Some(34.98))
            .note("seed: sqrt3 x 525 V x 45 A x 0.85"),
    );
    s.note(format!(
        "loaded run: conveyor resistance {:.2} kN ({}) + hopper shear from the belt load",
        r.resistance_n / 1e3,
        r.resistance_source
    ));
    t.push(s);

    let c = &r.consistency;
    let mut s = Section::new("Physical consistency of the site figures (reference-data §4, 8)");
    s.push(
        Row::new(
            "model no-load (magnetizing) current",
            "A",
            c.no_load_current_a,
        )
        .decimals(1)
        .seed(Some(SITE_EMPTY_CURRENT_A))
        .note("45 A running empty is at or near the magnetizing current"),
    );
    if let (Some(i), Some(pf)) = (c.current_at_seed_empty_force_a, c.pf_at_seed_empty_force) {
        s.push(
            Row::new("current with the seed's empty force 47.01 kN", "A", i)
                .seed(Some(SITE_EMPTY_CURRENT_A))
                .note(format!(
                    "pf {pf:.3}; 47.01 kN x 0.70 m/s = {:.1} kW at the belt",
                    SITE_EMPTY_FORCE_N * 0.7 / 1e3
                )),
        );
    }
    match (c.resistance_for_45a_n, c.power_at_45a_w) {
        (Some(f), Some(p)) => {
            s.push(
                Row::new("empty resistance that gives 45 A", "kN", f / 1e3)
                    .seed(Some(SITE_EMPTY_FORCE_N / 1e3))
                    .note(format!("model input power at 45 A: {:.1} kW", p / 1e3)),
            );
        }
        _ => s.note(format!(
            "no empty resistance gives 45 A: the model's no-load current is {:.1} A",
            c.no_load_current_a
        )),
    }
    if let Some(i) = c.current_at_site_total_force_a {
        s.push(
            Row::new("current with the site total force 137.91 kN", "A", i)
                .seed(Some(SITE_LOADED_CURRENT_A))
                .note("47.01 + 90.89 kN at steady speed"),
        );
    }
    s.note(format!(
        "INCONSISTENT: the seed splits 137.91 kN into 47.01 kN empty + 90.89 kN shear using \
         cos phi = 0.85 at 45 A; with this motor's circuit 47.01 kN would draw {} A ({:+.0} %), and \
         45 A means {}. The 90.89 kN shear target therefore carries the empty-running error; \
         nothing here is tuned to the currents.",
        c.current_at_seed_empty_force_a
            .map(|i| format!("{i:.1}"))
            .unwrap_or_else(|| "?".into()),
        c.current_at_seed_empty_force_a
            .map(|i| pct(i, SITE_EMPTY_CURRENT_A))
            .unwrap_or(f64::NAN),
        match c.resistance_for_45a_n {
            Some(f) => format!("only ≈ {:.1} kN of empty resistance", f / 1e3),
            None => "less than no load at all".into(),
        }
    ));
    s.note(format!(
        "the 132 A 'start-up current' is a running reading: the DOL inrush is {:.0} A RMS for \
         {:.2} s, which a clamp meter's averaging does not show",
        l.inrush_peak_rms_a,
        l.inrush_duration_s.unwrap_or(f64::NAN)
    ));
    t.push(s);

    let mut s = Section::new("Coupling checks");
    if let Some(x) = l.interface_energy_error {
        s.push(
            Row::new(
                "interface energy: belt shear work vs load work",
                "%",
                100.0 * x,
            )
            .decimals(5)
            .note("(drive-side - load-side)/load-side, full hopper; < 1 % required"),
        );
    }
    s.push(
        Row::new(
            "drive energy-balance residual",
            "%",
            100.0 * l.drive_energy_residual,
        )
        .decimals(4)
        .note("electrical in = losses + work + stored"),
    );
    if let Some((d_i, d_pk)) = r.fmu_vs_inprocess {
        s.push(
            Row::new("FMU vs in-process drive, steady current", "%", 100.0 * d_i)
                .decimals(4)
                .note(format!("inrush RMS peak {:.4} %", 100.0 * d_pk)),
        );
    }
    if let Some(c) = &r.step_check {
        let mut rows = figure_changes("h/2", l, &c.loaded_half);
        rows.push((
            "h/2: change of empty current".into(),
            pct(e.current_a, c.empty_half.current_a),
        ));
        let worst = rows.iter().map(|r| r.1.abs()).fold(0.0, |a: f64, b| {
            if b.is_nan() { f64::INFINITY } else { a.max(b) }
        });
        for (name, v) in rows {
            s.push(Row::new(&name, "%", v).decimals(3));
        }
        s.note(format!(
            "macro step {} ms vs {} ms: largest change {:.3} % — {}",
            c.macro_step_s * 1e3,
            c.macro_step_s * 0.5e3,
            worst,
            if worst < 1.0 {
                "converged (< 1 %)"
            } else {
                "NOT converged (>= 1 %): use a smaller --macro-step"
            }
        ));
    }
    if let Some(c) = &r.rejection_check {
        let rows = figure_changes("step rejection", l, &c.loaded);
        for (name, v) in rows {
            s.push(Row::new(&name, "%", v).decimals(3));
        }
        s.note(format!(
            "a step across which the load force changes by > {:.0} N is undone (saved FMU states) \
             and repeated at half the step: {} steps taken for {} macro steps, {} rejected, \
             shortest {:.1} µs",
            c.force_jump_n,
            c.sub_steps,
            r.loaded.steps,
            c.rejected,
            c.smallest_step_s * 1e6
        ));
    }
    t.push(s);
    let mut s = Section::new("Run");
    s.push(Row::new("wall time", "s", r.wall_s).decimals(2));
    s.push(Row::new("macro steps, full hopper", "", r.loaded.steps as f64).decimals(0));
    for w in &r.warnings {
        s.note(format!("WARNING: {w}"));
    }
    t.push(s);
    t
}

/// The change [%] of the start-up figures of `other` against `base`, labelled `<what>: …`.
pub(super) fn figure_changes(
    what: &str,
    base: &RunFigures,
    other: &RunFigures,
) -> Vec<(String, f64)> {
    vec![
        (
            format!("{what}: change of inrush RMS peak"),
            pct(base.inrush_peak_rms_a, other.inrush_peak_rms_a),
        ),
        (
            format!("{what}: change of time to full speed"),
            opt_pct(base.full_speed_s, other.full_speed_s),
        ),
        (
            format!("{what}: change of breakaway time"),
            opt_pct(base.breakaway_s, other.breakaway_s),
        ),
        (
            format!("{what}: change of loaded current"),
            pct(base.current_a, other.current_a),
        ),
    ]
}
