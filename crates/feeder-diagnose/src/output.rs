//! Output of a diagnosis: the human-readable report, the JSON and the PNG plot.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;

use super::method::Diagnosis;

/// Human-readable report.
///
/// Long because flat: one section of the printed report after the other.
pub fn report(d: &Diagnosis) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Diagnosis of {}", d.recording);
    let _ = writeln!(s, "  verdict     {}", d.verdict);
    let _ = writeln!(s, "  model       {}", d.model);
    let _ = writeln!(
        s,
        "  samples     {} at {:.3} s ({}), columns {}",
        d.samples,
        d.interval_s,
        d.averaging,
        d.channels.join(", ")
    );
    let noise: Vec<String> = d.noise.iter().map(|(k, v)| format!("{k} {v:.3}")).collect();
    let _ = writeln!(s, "  noise σ     {}", noise.join(", "));
    let _ = writeln!(
        s,
        "  switch-on   {:.3} s on the recorder clock ({})",
        d.switch_on_s, d.switch_on_source
    );
    let _ = writeln!(s, "  mode        {} ({})", d.mode, d.mode_basis);
    let _ = writeln!(
        s,
        "\nCalibrated machine (MAP against the priors; not missing physics):\n  {:<20} {:>10} {:>21}  {:>12} {:>10} {:>7}",
        "parameter", "prior", "prior 95 %", "posterior", "± σ", "shift"
    );
    for c in &d.calibration {
        let flag = if c.pinned {
            "  PINNED at a bound"
        } else if c.shift_sigma.abs() > 3.0 {
            "  beyond 3σ"
        } else {
            ""
        };
        let _ = writeln!(
            s,
            "  {:<20} {:>10} {:>10} … {:<10} {:>10} {:>10} {:>+6.1}σ{flag}",
            c.name,
            num(c.prior),
            num(c.prior_95[0]),
            num(c.prior_95[1]),
            num(c.posterior),
            num(c.posterior_sigma),
            c.shift_sigma,
        );
    }
    let _ = writeln!(s, "\nStart-up phases (recording time):");
    for p in &d.phases {
        let _ = writeln!(
            s,
            "  {:<13} {:>8.2} … {:>8.2} s",
            p.name, p.window_s[0], p.window_s[1]
        );
    }
    let _ = writeln!(
        s,
        "\nResidual windows above the noise (calibrated machine):"
    );
    if d.windows.is_empty() {
        let _ = writeln!(
            s,
            "  none: the recording matches the calibrated machine within the noise"
        );
    }
    for w in &d.windows {
        let _ = writeln!(
            s,
            "  {:>8.2} … {:>8.2} s   RMS {:>7.2} A   phases: {}",
            w.window_s[0],
            w.window_s[1],
            w.rms_a,
            w.phases.join(", ")
        );
    }
    let _ = writeln!(s, "\nFindings:");
    if d.findings.is_empty() {
        let _ = writeln!(s, "  none");
    }
    for f in &d.findings {
        let _ = writeln!(
            s,
            "  {}{}  ({})\n      window {:.2} … {:.2} s   2 ln B = {:.1}   held-out gain {:.1}",
            f.effect,
            if f.variant.is_empty() {
                String::new()
            } else {
                format!(" [{}]", f.variant)
            },
            f.description,
            f.window_s[0],
            f.window_s[1],
            f.evidence_2lnb,
            f.heldout_gain
        );
        for (k, v) in &f.params {
            let sg = f.params_sigma.get(k).copied().unwrap_or(f64::INFINITY);
            let _ = writeln!(s, "      {k:<16} {v:>12.5} ± {sg:.2e}");
        }
        for (k, z) in &f.beyond_prior_sigma {
            let _ = writeln!(s, "      needs {k} at {z:+.1} σ of its prior");
        }
        for (k, z) in &f.machine_conflict_sigma {
            let _ = writeln!(
                s,
                "      named by the calibrated machine's own {k} at {z:+.1} σ of its prior"
            );
        }
        if !f.tested_against.is_empty() {
            let t: Vec<String> = f
                .tested_against
                .iter()
                .map(|(n, r)| format!("{n} (ρ {r:+.2})"))
                .collect();
            let _ = writeln!(s, "      refitted with it: {}", t.join(", "));
        }
        let _ = writeln!(
            s,
            "      RMS in window {:.2} A → {:.2} A",
            f.rms_before_a, f.rms_after_a
        );
    }
    if !d.ambiguous.is_empty() {
        let _ = writeln!(s, "\nAmbiguous (fit equally well; nothing named for them):");
        for a in &d.ambiguous {
            let ev: Vec<String> = a
                .effects
                .iter()
                .zip(&a.evidence_2lnb)
                .map(|(e, b)| format!("{e} (2 ln B {b:.1})"))
                .collect();
            let _ = writeln!(s, "  {}\n      {}", ev.join(" vs "), a.separate_by);
        }
    }
    if !d.not_resolved.is_empty() {
        let _ = writeln!(
            s,
            "\nNot testable at this sampling ({:.2} Hz is the highest frequency it resolves):",
            d.not_resolved[0].nyquist_hz
        );
        for u in &d.not_resolved {
            let _ = writeln!(s, "  {}: needs {}", u.effect, u.needs);
        }
    }
    let _ = writeln!(s, "\nUnexplained (no catalogue effect explains it):");
    if d.unexplained.is_empty() {
        let _ = writeln!(s, "  none");
    }
    for u in &d.unexplained {
        let f = u
            .freq_hz
            .map(|f| format!(" at {f:.3} Hz"))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "  {:>8.2} … {:>8.2} s   {}{}   RMS {:.2} A",
            u.window_s[0], u.window_s[1], u.kind, f, u.rms_a
        );
    }
    if !d.candidates.is_empty() {
        let _ = writeln!(
            s,
            "\nCandidates tried (2 ln B and held-out gain over the calibrated machine):"
        );
        for c in d.candidates.iter().take(14) {
            let _ = writeln!(
                s,
                "  {:<45} {:>10.1} {:>10.1} {}",
                c.effects.join(" + "),
                c.evidence_2lnb,
                c.heldout_gain,
                [
                    c.accepted.then(|| "accepted".to_string()),
                    (!c.pinned.is_empty())
                        .then(|| format!("needs at a bound: {}", c.pinned.join(", "))),
                ]
                .into_iter()
                .flatten()
                .collect::<Vec<_>>()
                .join("; ")
            );
        }
    }
    let _ = writeln!(
        s,
        "\nRMS current error: nominal {:.2} A → calibrated {:.2} A → improved {:.2} A = {:.1} × the noise σ {:.2} A",
        d.rms_before_a, d.rms_calibrated_a, d.rms_after_a, d.rms_after_over_noise, d.noise_a
    );
    let _ = writeln!(s, "({} model runs, {:.1} s)", d.simulations, d.runtime_s);
    s
}

/// A number in 4 significant digits, scientific outside 1e-3 … 1e5.
fn num(v: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

/// Plot recording, nominal and improved model with the windows shaded, residual below
/// (written atomically, [`feeder_model::atomic::write_with`]).
pub fn plot(d: &Diagnosis, path: &Path) -> Result<(), String> {
    feeder_model::atomic::write_with(path, |tmp| draw(d, tmp).map_err(std::io::Error::other))
        .map_err(|e| e.to_string())
}

/// [`plot`] straight into `path`.
fn draw(d: &Diagnosis, path: &Path) -> Result<(), String> {
    let tr = &d.traces;
    if tr.t_s.is_empty() {
        return Err("nothing to plot".into());
    }
    let root = BitMapBackend::new(path, (1200, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, bottom) = root.split_vertically(540);
    let (t0, t1) = (tr.t_s[0], *tr.t_s.last().unwrap_or(&1.0));
    // the inrush (5–8 × the running current) would flatten the rest: cap the axis at
    // 2.5 × the 90th percentile of the recording and say so in the caption
    let peak = tr
        .recorded_a
        .iter()
        .chain(&tr.nominal_a)
        .chain(&tr.improved_a)
        .cloned()
        .fold(1.0, f64::max)
        * 1.05;
    let mut sorted = tr.recorded_a.clone();
    sorted.sort_by(f64::total_cmp);
    let p90 = sorted[(sorted.len() * 9 / 10).min(sorted.len() - 1)];
    let ymax = peak.min(2.5 * p90.max(1.0));
    let clipped = ymax < peak;
    let mut c = ChartBuilder::on(&top)
        .caption(
            format!(
                "feeder diagnose: {}{}",
                d.recording,
                if clipped {
                    format!(" (inrush peak {peak:.0} A clipped)")
                } else {
                    String::new()
                }
            ),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, 0.0..ymax)
        .map_err(|e| e.to_string())?;
    c.configure_mesh()
        .y_desc("motor current [A]")
        .draw()
        .map_err(|e| e.to_string())?;
    let shade = |w: [f64; 2], col: RGBColor| {
        Rectangle::new([(w[0], 0.0), (w[1], ymax)], col.mix(0.15).filled())
    };
    for f in &d.findings {
        c.draw_series(std::iter::once(shade(f.window_s, GREEN)))
            .map_err(|e| e.to_string())?;
    }
    for u in &d.unexplained {
        c.draw_series(std::iter::once(shade(u.window_s, RED)))
            .map_err(|e| e.to_string())?;
    }
    let line =
        |v: &[f64]| -> Vec<(f64, f64)> { tr.t_s.iter().cloned().zip(v.iter().cloned()).collect() };
    c.draw_series(LineSeries::new(line(&tr.nominal_a), BLUE.stroke_width(1)))
        .map_err(|e| e.to_string())?
        .label("nominal model")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    c.draw_series(LineSeries::new(line(&tr.improved_a), RED.stroke_width(2)))
        .map_err(|e| e.to_string())?
        .label("calibrated + findings")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    c.draw_series(LineSeries::new(line(&tr.recorded_a), BLACK.stroke_width(1)))
        .map_err(|e| e.to_string())?
        .label("recording")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    for (f, y) in d
        .findings
        .iter()
        .zip((1..).map(|k| ymax * (1.0 - 0.05 * k as f64)))
    {
        c.draw_series(std::iter::once(Text::new(
            f.effect.clone(),
            (f.window_s[0], y),
            ("sans-serif", 15).into_font().color(&GREEN.mix(0.9)),
        )))
        .map_err(|e| e.to_string())?;
    }
    // residuals
    let r_nom: Vec<f64> = tr
        .recorded_a
        .iter()
        .zip(&tr.nominal_a)
        .map(|(a, b)| a - b)
        .collect();
    let r_imp: Vec<f64> = tr
        .recorded_a
        .iter()
        .zip(&tr.improved_a)
        .map(|(a, b)| a - b)
        .collect();
    let rmax = r_nom
        .iter()
        .chain(&r_imp)
        .map(|v| v.abs())
        .fold(1.0, f64::max)
        .min(ymax)
        * 1.05;
    let mut c2 = ChartBuilder::on(&bottom)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, -rmax..rmax)
        .map_err(|e| e.to_string())?;
    c2.configure_mesh()
        .x_desc("recording time [s]")
        .y_desc("residual [A]")
        .draw()
        .map_err(|e| e.to_string())?;
    let shade2 = |w: [f64; 2], col: RGBColor| {
        Rectangle::new([(w[0], -rmax), (w[1], rmax)], col.mix(0.15).filled())
    };
    for f in &d.findings {
        c2.draw_series(std::iter::once(shade2(f.window_s, GREEN)))
            .map_err(|e| e.to_string())?;
    }
    for u in &d.unexplained {
        c2.draw_series(std::iter::once(shade2(u.window_s, RED)))
            .map_err(|e| e.to_string())?;
    }
    c2.draw_series(LineSeries::new(line(&r_nom), BLUE.stroke_width(1)))
        .map_err(|e| e.to_string())?;
    c2.draw_series(LineSeries::new(line(&r_imp), RED.stroke_width(1)))
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}
