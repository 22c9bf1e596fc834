//! `startup.csv`, `startup_empty.csv` and `startup.png`.

use super::*;

/// Writes `path` (reference-data §7 columns + internal states).
pub fn write_csv(path: &Path, run: &CoSimRun) -> Result<()> {
    let file = path.display().to_string();
    let err = |m: String| StartupError::Output {
        file: file.clone(),
        message: m,
    };
    feeder_model::atomic::write_with(path, |tmp| -> csv::Result<()> {
        let mut w = csv::Writer::from_path(tmp)?;
        w.write_record([
            "t_s",
            "i_motor_a",
            "v_line_v",
            "n_motor_rpm",
            "v_belt_mps",
            "p_kw",
            "f_shear_kn",
            "i_rms_cycle_a",
            "i_phase_a_a",
            "i_peak_a",
            "q_kvar",
            "power_factor",
            "torque_em_nm",
            "torque_coupling_nm",
            "coupling_slip",
            "coupling_fill",
            "oil_temp_c",
            "n_turbine_rpm",
            "v_pulley_mps",
            "x_belt_m",
            "f_load_kn",
            "f_applied_kn",
            "f_resistance_kn",
            "f_drive_kn",
            "f_belt_kn",
            "stuck",
            "e_in_kj",
            "e_shear_drive_kj",
            "e_shear_load_kj",
        ])?;
        for x in &run.samples {
            let d = &x.drive;
            let rec = [
                x.t_s,
                d.i_rms_a,
                d.v_line_v,
                d.n_motor_rpm,
                d.v_belt_mps,
                d.p_w / 1e3,
                d.f_shear_acting_n / 1e3,
                d.i_rms_cycle_a,
                d.i_phase_a_a,
                d.i_peak_a,
                d.q_var / 1e3,
                d.power_factor,
                d.torque_em_nm,
                d.torque_coupling_nm,
                d.coupling_slip,
                d.coupling_fill,
                d.oil_temp_c,
                d.n_turbine_rpm,
                d.v_pulley_mps,
                d.x_belt_m,
                x.f_load_n / 1e3,
                x.f_applied_n / 1e3,
                d.f_resistance_acting_n / 1e3,
                d.f_drive_n / 1e3,
                d.f_belt_n / 1e3,
                if d.stuck { 1.0 } else { 0.0 },
                d.e_in_j / 1e3,
                d.e_shear_j / 1e3,
                x.e_load_j / 1e3,
            ];
            w.write_record(rec.iter().map(|v| format!("{v}")))?;
        }
        w.flush()?;
        Ok(())
    })
    .map_err(|e| err(e.to_string()))
}

/// PNG: current, belt speed and shear force against time, site values marked.
pub fn plot(path: &Path, r: &StartupReport) -> Result<()> {
    use plotters::prelude::*;
    let file = path.display().to_string();
    let e = |m: String| StartupError::Output {
        file: file.clone(),
        message: m,
    };
    // inside the write the messages alone; the error names the final path
    macro_rules! t {
        ($x:expr) => {
            $x.map_err(|x| std::io::Error::other(x.to_string()))?
        };
    }
    let ld = &r.loaded.samples;
    let em = &r.empty.samples;
    let t1 = ld.last().map(|x| x.t_s).unwrap_or(1.0);
    let i_n = r.params.motor.datasheet.rated_current_a;
    feeder_model::atomic::write_with(path, |tmp| -> std::io::Result<()> {
        let root = BitMapBackend::new(tmp, (1400, 1200)).into_drawing_area();
        t!(root.fill(&WHITE));
        let (title, rest) = root.split_vertically(50);
        t!(title.draw(&Text::new(
            format!(
                "feeder startup: {} - DOL start, full hopper and empty belt",
                r.scenario_file
            ),
            (20, 15),
            ("sans-serif", 26).into_font(),
        )));
        let areas = rest.split_evenly((3, 1));
        let orange = RGBColor(230, 120, 0);
        let green = RGBColor(0, 140, 60);
        let events: Vec<(f64, &str)> = [
            (r.loaded_fig.breakaway_s, "breakaway"),
            (r.loaded_fig.full_speed_s, "full speed"),
        ]
        .into_iter()
        .filter_map(|(t, n)| t.map(|t| (t, n)))
        .collect();

        // current
        let i_top = 2.5 * i_n;
        let x_desc = "time after switch-on [s]";
        let mut c = t!(plot::time_chart(
            &areas[0],
            t1,
            0.0..i_top,
            "motor current, RMS [A]",
            x_desc
        ));
        t!(plot::line(
            &mut c,
            em.iter().map(|x| (x.t_s, x.drive.i_rms_a.min(i_top))),
            orange,
            "empty belt"
        ));
        t!(plot::line(
            &mut c,
            ld.iter().map(|x| (x.t_s, x.drive.i_rms_a.min(i_top))),
            BLUE,
            format!(
                "full hopper (inrush {:.0} A RMS, clipped)",
                r.loaded_fig.inrush_peak_rms_a
            )
        ));
        for (v, lab, col) in [
            (SITE_LOADED_CURRENT_A, "site 132 A (loaded)", RED),
            (SITE_EMPTY_CURRENT_A, "site 45 A (empty)", MAGENTA),
        ] {
            t!(plot::dashed(&mut c, (0.0, v), (t1, v), col, lab));
        }
        t!(plot::legend(&mut c, SeriesLabelPosition::UpperRight));

        // belt speed
        let mut c = t!(plot::time_chart(
            &areas[1],
            t1,
            0.0..0.8,
            "belt speed [m/s]",
            x_desc
        ));
        t!(plot::line(
            &mut c,
            ld.iter().map(|x| (x.t_s, x.drive.v_belt_mps)),
            BLUE,
            "full hopper"
        ));
        t!(plot::line(
            &mut c,
            em.iter().map(|x| (x.t_s, x.drive.v_belt_mps)),
            orange,
            "empty belt"
        ));
        t!(plot::dashed(
            &mut c,
            (0.0, 0.70),
            (t1, 0.70),
            RED,
            "0.70 m/s (seed)"
        ));
        if let Some(b) = r.loaded_fig.breakaway_s {
            t!(plot::dashed(
                &mut c,
                (b, 0.0),
                (b + SEED_FULL_SPEED_S, 0.70),
                green,
                "seed 10.4: 0 -> 0.70 m/s in 4 s"
            ));
        }
        for (te, name) in &events {
            t!(c.draw_series(LineSeries::new(
                [(*te, 0.0), (*te, 0.8)],
                BLACK.mix(0.4).stroke_width(1),
            )));
            t!(c.draw_series(std::iter::once(Text::new(
                name.to_string(),
                (*te + 0.05, 0.06),
                plot::FONT.into_font(),
            ))));
        }
        t!(plot::legend(&mut c, SeriesLabelPosition::LowerRight));

        // shear force
        let f_top = (r.loaded_fig.shear_peak_n / 1e3 * 1.15).max(110.0);
        let mut c = t!(plot::time_chart(
            &areas[2],
            t1,
            0.0..f_top,
            "hopper shear force [kN]",
            x_desc
        ));
        t!(plot::line(
            &mut c,
            ld.iter().map(|x| (x.t_s, x.f_load_n / 1e3)),
            green,
            "belt load output (static level while held)"
        ));
        t!(plot::line(
            &mut c,
            ld.iter().map(|x| (x.t_s, x.drive.f_shear_acting_n / 1e3)),
            BLUE,
            "acting on the belt (holding share while stuck)"
        ));
        let site_kn = SITE_SHEAR_N / 1e3;
        t!(plot::dashed(
            &mut c,
            (0.0, site_kn),
            (t1, site_kn),
            RED,
            "site 90.89 kN"
        ));
        t!(plot::legend(&mut c, SeriesLabelPosition::LowerRight));
        t!(root.present());
        Ok(())
    })
    .map_err(|x| e(x.to_string()))
}

/// Writes `DIR/startup.csv`, `DIR/startup_empty.csv` and `DIR/startup.png`; returns the paths.
pub fn write_outputs(dir: &Path, r: &StartupReport) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| StartupError::Output {
        file: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let csv = dir.join("startup.csv");
    write_csv(&csv, &r.loaded)?;
    let csv_e = dir.join("startup_empty.csv");
    write_csv(&csv_e, &r.empty)?;
    let png = dir.join("startup.png");
    plot(&png, r)?;
    Ok(vec![csv, csv_e, png])
}
