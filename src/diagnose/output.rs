//! Output of a diagnosis: the human-readable report, the JSON and the PNG plot.

use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;

use super::method::Diagnosis;

/// Human-readable report.
pub fn report(d: &Diagnosis) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Diagnosis of {}", d.recording);
    let _ = writeln!(s, "  model       {}", d.model);
    let _ = writeln!(
        s,
        "  samples     {} at {:.3} s ({}), noise σ ≈ {:.2} A",
        d.samples, d.interval_s, d.averaging, d.noise_a
    );
    let _ = writeln!(
        s,
        "  switch-on   {:.3} s on the recorder clock ({})",
        d.switch_on_s, d.switch_on_source
    );
    let _ = writeln!(s, "  mode        {} ({})", d.mode, d.mode_basis);
    let _ = writeln!(s, "\nCalibrated nominal unknowns (not missing physics):");
    for (k, v) in &d.calibrated {
        match d.calibrated_sigma.get(k) {
            Some(sg) if sg.is_finite() => {
                let _ = writeln!(s, "  {k:<22} {v:>10.2} ± {sg:.2}");
            }
            _ => {
                let _ = writeln!(s, "  {k:<22} {v:>10.2}   (held at nominal)");
            }
        }
    }
    let _ = writeln!(s, "\nStart-up phases (recording time):");
    for p in &d.phases {
        let _ = writeln!(
            s,
            "  {:<13} {:>8.2} … {:>8.2} s",
            p.name, p.window_s[0], p.window_s[1]
        );
    }
    let _ = writeln!(s, "\nResidual windows above the noise (calibrated model):");
    if d.windows.is_empty() {
        let _ = writeln!(
            s,
            "  none: the recording matches the model within the noise"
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
            "  {}  window {:.2} … {:.2} s   ΔBIC {:.1}",
            f.effect, f.window_s[0], f.window_s[1], f.delta_bic
        );
        for (k, v) in &f.params {
            let sg = f.params_sigma.get(k).copied().unwrap_or(f64::INFINITY);
            let _ = writeln!(s, "      {k:<16} {v:>12.5} ± {sg:.2e}");
        }
        let _ = writeln!(
            s,
            "      RMS in window {:.2} A → {:.2} A",
            f.rms_before_a, f.rms_after_a
        );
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
            "\nCandidates tried (ΔBIC vs calibrated; held-out Δχ²; explained):"
        );
        for c in d.candidates.iter().take(12) {
            let _ = writeln!(
                s,
                "  {:<45} {:>10.1} {:>10.1} {:>6.2} {}",
                c.effects.join(" + "),
                c.delta_bic,
                c.heldout_delta_chi2,
                c.explained,
                if c.accepted { "accepted" } else { "" }
            );
        }
    }
    let _ = writeln!(
        s,
        "\nRMS error overall: nominal {:.2} A → calibrated {:.2} A → improved {:.2} A",
        d.rms_before_a, d.rms_calibrated_a, d.rms_after_a
    );
    let _ = writeln!(s, "({} model runs, {:.1} s)", d.simulations, d.runtime_s);
    s
}

/// Plot recording, nominal and improved model with the windows shaded, residual below.
pub fn plot(d: &Diagnosis, path: &Path) -> Result<(), String> {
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
