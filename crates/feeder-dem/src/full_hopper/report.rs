//! The DEM at rest against Roberts / AS 3774 band by band: comparison, report, plot and the
//! `feeder dem --full-hopper` command.

use super::*;

/// One row of `full_hopper.csv`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CompareRow {
    /// Height above the outlet \[m\].
    pub z_m: f64,
    /// Interior width \[m\].
    pub width_m: f64,
    /// DEM pv \[kPa\].
    pub pv_dem_kpa: f64,
    /// Roberts flow pv \[kPa\].
    pub pv_roberts_flow_kpa: f64,
    /// Filling-state balance (K = Kj, kFm = 1) \[kPa\].
    pub pv_filling_kj_kpa: f64,
    /// Hydrostatic at the DEM bulk weight \[kPa\].
    pub pv_hydrostatic_kpa: f64,
    /// Weight above z \[kN\].
    pub weight_above_kn: f64,
    /// Wall support above z \[kN\].
    pub walls_above_kn: f64,
}

/// The DEM profile beside the analytic laws.
pub fn compare(
    r: &FullHopperResult,
    spec: &FullHopperSpec,
    laws: &AnalyticLaws,
) -> Vec<CompareRow> {
    r.profile
        .iter()
        .map(|p| {
            let (flow, fill) = laws.at(spec, p.z_m);
            CompareRow {
                z_m: p.z_m,
                width_m: p.width_m,
                pv_dem_kpa: p.pv_dem_pa / 1e3,
                pv_roberts_flow_kpa: flow / 1e3,
                pv_filling_kj_kpa: fill.unwrap_or(f64::NAN) / 1e3,
                pv_hydrostatic_kpa: p.pv_hydrostatic_pa / 1e3,
                weight_above_kn: p.weight_above_n / 1e3,
                walls_above_kn: p.walls_above_n / 1e3,
            }
        })
        .collect()
}

pub(super) fn pct(a: f64, b: f64) -> String {
    format!("{:+.1} %", 100.0 * (a - b) / b)
}

/// Writes the summary table (DEM against Roberts flow, the filling-state balance and the
/// hydrostatic head) at the outlet and at the slice-lid level.
pub fn print_report(
    r: &FullHopperResult,
    spec: &FullHopperSpec,
    laws: &AnalyticLaws,
    lid_z_m: f64,
    cached: bool,
    out: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    writeln!(
        out,
        "Full-hopper DEM (coarse, at rest): Lh {:.2} m, outlet {:.3} m, α {:.1}°, wedge {:.2} m to D {:.2} m, \
         vertical {:.2} m, heap {:.1}°; side walls {:?}, end walls {:?}",
        spec.length_m,
        spec.outlet_width_m,
        spec.half_angle_rad.to_degrees(),
        spec.wedge_height_m,
        spec.top_width_m(),
        spec.vertical_height_m,
        spec.surcharge_angle_rad.to_degrees(),
        spec.side_walls,
        spec.end_walls
    )?;
    writeln!(
        out,
        "  {} spheres R {:.3} m (±{:.0} %), {:.1} t; Δt {:.3e} s ({:.0} % of T_R); {:.2} s simulated, \
         wall {:.0} s{}; KE/(N·m·g·r) {:.1e}",
        r.particles,
        spec.radius_m,
        100.0 * spec.radius_spread,
        r.mass_kg / 1e3,
        r.time_step_s,
        100.0 * r.time_step_fraction,
        r.simulated_s,
        r.wall_time_s,
        if cached { " (from checkpoint)" } else { "" },
        r.ke_ratio
    )?;
    writeln!(
        out,
        "  balance: weight {:.1} kN = walls {:.1} (sides {:.1}, ends {:.1}) + floor {:.1} + residual {:.2} kN ({:+.2} %)",
        r.weight_n / 1e3,
        r.walls_n / 1e3,
        r.side_walls_n / 1e3,
        r.end_walls_n / 1e3,
        r.floor_n / 1e3,
        r.residual_n / 1e3,
        100.0 * r.residual_n / r.weight_n
    )?;
    writeln!(
        out,
        "  DEM bulk weight γ {:.0} N/m³ (Roberts γ {:.0}: {}); equivalent level {:.2} m above the outlet",
        r.bulk_weight_n_m3,
        laws.gamma_n_m3,
        pct(r.bulk_weight_n_m3, laws.gamma_n_m3),
        r.equivalent_level_m
    )?;
    writeln!(
        out,
        "  {:<38} {:>9} {:>12} {:>8} {:>12} {:>8} {:>11}",
        "quantity", "DEM", "Roberts flow", "diff", "filling Kj", "diff", "hydrostatic"
    )?;
    let row = |out: &mut dyn std::io::Write, name: &str, z: f64, dem: f64, scale: f64| {
        let (fl, fi) = laws.at(spec, z);
        let hyd = r.at(z).map(|p| p.pv_hydrostatic_pa).unwrap_or(f64::NAN);
        let fi = fi.unwrap_or(f64::NAN);
        writeln!(
            out,
            "  {name:<38} {:>9.2} {:>12.2} {:>8} {:>12.2} {:>8} {:>11.2}",
            dem * scale,
            fl * scale,
            pct(dem, fl),
            fi * scale,
            pct(dem, fi),
            hyd * scale
        )
    };
    row(out, "pvod at the outlet, floor [kPa]", 0.0, r.pvod_pa, 1e-3)?;
    if let Some(p) = r.at(lid_z_m) {
        row(
            out,
            &format!("pv at the slice lid, z {:.2} m [kPa]", p.z_m),
            p.z_m,
            p.pv_dem_pa,
            1e-3,
        )?;
    }
    let a = r.outlet_area_m2;
    let (fl, fi) = laws.at(spec, 0.0);
    writeln!(
        out,
        "  Vf [kN]: DEM {:.1}, Roberts flow {:.1} ({}), filling Kj {:.1} ({}); seed Method 2 (BF {:.3} m): pvod {:.2} kPa, Vf {:.1} kN",
        r.floor_n / 1e3,
        fl * a / 1e3,
        pct(r.floor_n, fl * a),
        fi.unwrap_or(f64::NAN) * a / 1e3,
        pct(r.floor_n, fi.unwrap_or(f64::NAN) * a),
        laws.method2_bf_m,
        laws.method2_pvod_pa / 1e3,
        laws.method2_vf_n / 1e3
    )?;
    let gr = r.bulk_weight_n_m3 / laws.gamma_n_m3;
    let fi = fi.unwrap_or(f64::NAN);
    writeln!(
        out,
        "  at the DEM's bulk weight (pv ∝ γ): Roberts flow pvod {:.2} kPa (DEM {}), filling Kj {:.2} kPa (DEM {})",
        fl * gr / 1e3,
        pct(r.pvod_pa, fl * gr),
        fi * gr / 1e3,
        pct(r.pvod_pa, fi * gr)
    )?;
    Ok(())
}

/// PNG: pv(z) of the DEM beside the analytic laws.
pub fn plot(path: &Path, rows: &[CompareRow], title: &str) -> Result<(), FeederDemError> {
    use plotters::prelude::*;
    let zmax = rows.iter().map(|r| r.z_m).fold(1.0, f64::max) * 1.05;
    let pmax = rows
        .iter()
        .flat_map(|r| {
            [
                r.pv_dem_kpa,
                r.pv_roberts_flow_kpa,
                r.pv_filling_kj_kpa,
                r.pv_hydrostatic_kpa,
            ]
        })
        .filter(|x| x.is_finite())
        .fold(1.0, f64::max)
        * 1.1;
    feeder_model::atomic::write_with(path, |tmp| -> std::io::Result<()> {
        // inside the write the messages alone; the error names the final path
        let e = |m: String| std::io::Error::other(m);
        let root = BitMapBackend::new(tmp, (1000, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(x.to_string()))?;
        let mut c = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..pmax, 0.0..zmax)
            .map_err(|x| e(x.to_string()))?;
        c.configure_mesh()
            .x_desc("mean vertical stress pv [kPa]")
            .y_desc("height above the outlet z [m]")
            .draw()
            .map_err(|x| e(x.to_string()))?;
        type Column = fn(&CompareRow) -> f64;
        let series: [(&str, RGBColor, Column); 4] = [
            ("DEM: (W above − walls above)/A", BLUE, |r| r.pv_dem_kpa),
            ("Roberts / AS 3774 flow (seed Method 2)", RED, |r| {
                r.pv_roberts_flow_kpa
            }),
            ("filling: wedge balance K = Kj, kFm = 1", MAGENTA, |r| {
                r.pv_filling_kj_kpa
            }),
            ("hydrostatic γ_DEM·(z_eq − z)", BLACK, |r| {
                r.pv_hydrostatic_kpa
            }),
        ];
        for (label, color, f) in series {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .map(|r| (f(r), r.z_m))
                .filter(|p| p.0.is_finite())
                .collect();
            c.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
                .map_err(|x| e(x.to_string()))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            if label.starts_with("DEM") {
                c.draw_series(pts.iter().map(|p| Circle::new(*p, 3, color.filled())))
                    .map_err(|x| e(x.to_string()))?;
            }
        }
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|x| e(x.to_string()))?;
        root.present().map_err(|x| e(x.to_string()))?;
        Ok(())
    })
    .map_err(|x| io_err(path, x))
}

/// Options of `feeder dem SCENARIO --full-hopper`.
#[derive(Debug, Clone)]
pub struct FullHopperOptions {
    /// Output folder (default [`default_dir`]).
    pub out_dir: Option<PathBuf>,
    /// Sphere radius \[m\].
    pub radius_m: f64,
    /// End walls (steel as the slice, or frictionless = Roberts' plane flow).
    pub end_walls: WallFriction,
    /// Seed of the fill ([`FullHopperSpec::seed`]).
    pub seed: u64,
    /// Threads (0: the scenario's).
    pub threads: usize,
    /// Reuse the checkpoint.
    pub use_cache: bool,
    /// Write the VTK of the settled hopper.
    pub write_vtk: bool,
    /// Progress bar.
    pub progress: bool,
}

impl Default for FullHopperOptions {
    fn default() -> Self {
        Self {
            out_dir: None,
            radius_m: DEFAULT_RADIUS_M,
            end_walls: WallFriction::Steel,
            seed: 0,
            threads: 0,
            use_cache: true,
            write_vtk: true,
            progress: true,
        }
    }
}

/// `feeder dem SCENARIO --full-hopper`: runs (or loads) the settled full hopper, prints the
/// comparison and writes `full_hopper.csv`, `full_hopper.png`, `full_hopper.json`, the
/// VTK of the particles and walls. Returns the result and the files.
pub fn run_cli(
    s: &Scenario,
    opts: &FullHopperOptions,
    out: &mut dyn std::io::Write,
) -> Result<(FullHopperResult, Vec<PathBuf>), FeederDemError> {
    let mut settings = DemSettings::from_scenario(s)?;
    if opts.threads > 0 {
        settings.threads = opts.threads;
    }
    let mut spec = FullHopperSpec::from_scenario(s, &settings, opts.radius_m)?;
    spec.end_walls = opts.end_walls;
    spec.seed = opts.seed;
    let laws = AnalyticLaws::from_scenario(s)?;
    let dir = opts.out_dir.clone().unwrap_or_else(|| default_dir(s));
    let bar = if opts.progress {
        let t = spec.round_time_s * (spec.top_up_rounds + 1) as f64
            + spec.settle_max_s
            + spec.average_s;
        let b = ProgressBar::new((t * 1e3) as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] sim {pos:>6}/{len} ms  ETA {eta} (upper bound)  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        Some(b)
    } else {
        None
    };
    let (m, r, cached) = run_or_load(&spec, &dir, opts.use_cache, opts.write_vtk, bar.as_ref())?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let mut files = vec![];
    let rows = compare(&r, &spec, &laws);
    let csv_path = dir.join("full_hopper.csv");
    feeder_model::atomic::write_with(&csv_path, |tmp| -> csv::Result<()> {
        let mut w = csv::Writer::from_path(tmp)?;
        for row in &rows {
            w.serialize(row)?;
        }
        w.flush()?;
        Ok(())
    })
    .map_err(|e| io_err(&csv_path, e))?;
    files.push(csv_path);
    let png = dir.join("full_hopper.png");
    plot(
        &png,
        &rows,
        &format!(
            "{}: vertical stress in the full hopper at rest (DEM, {} spheres R {:.2} m)",
            s.meta.name, r.particles, spec.radius_m
        ),
    )?;
    files.push(png);
    let json = dir.join("full_hopper.json");
    let text = serde_json::to_string_pretty(&(&spec, &laws, &r)).map_err(|e| io_err(&json, e))?;
    feeder_model::atomic::write(&json, text).map_err(|e| io_err(&json, e))?;
    files.push(json);
    if opts.write_vtk
        && let Some(m) = &m
    {
        let p = dir.join("full_hopper_particles.vtk");
        feeder_model::atomic::write(&p, crate::output::particles_vtk(&m.world))
            .map_err(|e| io_err(&p, e))?;
        files.push(p);
        let g = dir.join("full_hopper_walls.vtk");
        feeder_model::atomic::write(
            &g,
            crate::output::mesh_vtk(&m.walls_mesh()?, "full hopper walls"),
        )
        .map_err(|e| io_err(&g, e))?;
        files.push(g);
    }
    print_report(&r, &spec, &laws, settings.slice_height_m, cached, out)
        .map_err(|e| io_err(Path::new("stdout"), e))?;
    for f in &files {
        writeln!(out, "  wrote {}", f.display()).map_err(|e| io_err(Path::new("stdout"), e))?;
    }
    Ok((r, files))
}
