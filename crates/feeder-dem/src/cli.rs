//! Text reports of `feeder dem SCENARIO` and `feeder calibrate` (the binary only parses
//! options and calls these).

use std::path::{Path, PathBuf};

use super::FeederDemError;
use super::run::{RunOptions, RunSummary, run_startup};
use feeder_model::scenario::Scenario;

/// Loads a scenario file, or the built-in default (CV014 after alteration).
pub fn load_scenario(path: Option<&Path>) -> Result<Scenario, FeederDemError> {
    Ok(match path {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default_builtin()?,
    })
}

/// Default output folder of a scenario run: `out/dem-<file stem>`.
pub fn default_out_dir(path: Option<&Path>) -> PathBuf {
    let stem = path
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "cv014".into());
    PathBuf::from(format!("out/dem-{stem}"))
}

/// The fill cache folder of `scenario` under the workspace `root`: the one `feeder dem`,
/// `feeder startup --fidelity dem` and the DEM FMU's packager share.
pub fn cache_dir(root: &Path, scenario: &Path) -> PathBuf {
    root.join(default_out_dir(Some(scenario)))
}

fn diff(model: f64, site: f64) -> String {
    format!("{:+.1} %", 100.0 * (model - site) / site)
}

/// The shear zone beside Roberts / AS 3774 Method 2: the load through the outlet, the
/// equivalent friction shear ÷ load, and the load at which the DEM's ratio would give the
/// site's shear.
fn print_shear_zone(
    z: &super::run::ShearZone,
    shear_kn: f64,
    site_shear_kn: Option<f64>,
    out: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    writeln!(
        out,
        "  shear zone beside Roberts / AS 3774 Method 2 (seed 8.4.2: Ff = μE·Vf) {:>10} {:>9}",
        "Method 2", "diff"
    )?;
    let target = match z.outlet_target_kn {
        Some(t) => format!(
            "; servo target {t:.2} kN = pv(b)·b·Lh at b {:.3} m × {:.4}",
            z.load_width_m, z.overburden_factor
        ),
        None => String::new(),
    };
    writeln!(
        out,
        "    {:<42} {:>10.2} {:>10.2} {:>9}  (Method 2 at BF {:.3} m{target})",
        "load through the outlet, steady [kN]",
        z.outlet_load_steady_kn,
        z.method2_vf_kn,
        diff(z.outlet_load_steady_kn, z.method2_vf_kn),
        z.method2_front_width_m,
    )?;
    writeln!(
        out,
        "    {:<42} {:>10.3} {:>10.3} {:>9}  (DEM: steady shear {shear_kn:.2} kN ÷ load)",
        "equivalent friction μE = shear / load",
        z.dem_mu_e,
        z.method2_mu_e,
        diff(z.dem_mu_e, z.method2_mu_e),
    )?;
    if let (Some(site), Some(t), Some(f)) =
        (site_shear_kn, z.outlet_target_kn, z.shear_at_target_kn())
    {
        writeln!(
            out,
            "    {:<42} {:>10.2} {:>10.2} {:>9}  (site; μE × the servo target {t:.2} kN: the load held exactly)",
            "shear at the target load [kN]",
            f,
            site,
            diff(f, site),
        )?;
    }
    if let Some(site) = site_shear_kn {
        writeln!(
            out,
            "    {:<42} {:>10.2} {:>10.2} {:>9}  (the load at which this μE gives {site:.2} kN)",
            "load the site shear needs [kN]",
            z.load_for_shear_kn(site),
            z.method2_vf_kn,
            diff(z.load_for_shear_kn(site), z.method2_vf_kn),
        )?;
    }
    Ok(())
}

/// Prints the summary of a start-up run.
///
/// Long because flat: one printed line per figure, in the printed order.
pub fn print_summary(
    s: &Scenario,
    r: &RunSummary,
    out: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    writeln!(
        out,
        "DEM start-up: {} (fidelity {})",
        r.scenario, r.fidelity
    )?;
    writeln!(
        out,
        "  particles {} ({:.2} t), time step {:.3e} s = {:.0} % of the Rayleigh time",
        r.particles,
        r.inserted_t,
        r.time_step_s,
        100.0 * r.time_step_fraction
    )?;
    writeln!(
        out,
        "  coal particle density: {}",
        super::config::particle_density_label(r.particle_density_kg_m3)
    )?;
    writeln!(
        out,
        "  wall time: fill {:.0} s{}, ramp + steady {:.0} s",
        r.wall_fill_s,
        if r.fill_from_cache {
            " (from checkpoint)"
        } else {
            ""
        },
        r.wall_run_s
    )?;
    writeln!(
        out,
        "  friction: μs coal-coal {:.3}, coal-steel {:.3}, coal-rubber {:.3}, μr {:.3} ({})",
        r.friction.mu_s_coal_coal,
        r.friction.mu_s_coal_steel,
        r.friction.mu_s_coal_rubber,
        r.friction.mu_r,
        r.friction_source
    )?;
    if let Some(p) = r.pvod_kpa {
        let law = match s.dem.as_ref().and_then(|d| d.overburden.as_deref()) {
            Some("full-hopper") => "coarse full-hopper DEM at rest",
            Some("roberts-seed-literal") => "Roberts, seed-literal surcharge",
            _ => "Roberts",
        };
        writeln!(
            out,
            "  overburden: pvod at the outlet {p:.2} kPa ({law}); lid at rest {:.2} kPa",
            r.lid_pressure_kpa
        )?;
    }
    writeln!(
        out,
        "  {:<44} {:>10} {:>10} {:>9}",
        "quantity", "DEM", "site", "diff"
    )?;
    let site_shear = s.seed.site_shear_kn;
    let row = |out: &mut dyn std::io::Write,
               name: &str,
               v: f64,
               site: Option<f64>|
     -> std::io::Result<()> {
        match site {
            Some(x) => writeln!(out, "  {name:<44} {v:>10.2} {x:>10.2} {:>9}", diff(v, x)),
            None => writeln!(out, "  {name:<44} {v:>10.2} {:>10} {:>9}", "-", "-"),
        }
    };
    row(out, "shear force at rest [kN]", r.shear_at_rest_kn, None)?;
    row(
        out,
        "shear force, peak during the ramp [kN]",
        r.shear_peak_kn,
        site_shear,
    )?;
    row(
        out,
        "shear force, steady running [kN]",
        r.shear_steady_kn,
        site_shear,
    )?;
    row(
        out,
        "Fx on liners + skirts + gate, steady [kN]",
        r.liners_steady_kn,
        None,
    )?;
    row(
        out,
        "vertical load on the belt, steady [kN]",
        r.belt_load_steady_kn,
        None,
    )?;
    if let Some(z) = &r.shear_zone {
        print_shear_zone(z, r.shear_steady_kn, site_shear, out)?;
    }
    let cap = s.outlet.measured_capacity_kg_s.map(|q| q * 3.6);
    row(out, "capacity through the gate [t/h]", r.capacity_tph, cap)?;
    let fb = &r.capacity_blocks;
    if fb.blocks > 0 {
        writeln!(
            out,
            "  gate flow in {} 1-s blocks of the window: {:.0} ± {:.0} t/h (SE), trend {:+.1} ± {:.1} t/h per s: {}",
            fb.blocks,
            fb.mean_tph,
            fb.se_tph,
            fb.trend_tph_per_s,
            fb.trend_se_tph_per_s,
            if fb.steady() {
                "steady (no trend at 95 %)"
            } else {
                "NOT steady (a trend at 95 %: run longer, `--steady S`)"
            }
        )?;
    }
    row(
        out,
        "capacity into the discharge region [t/h]",
        r.capacity_discharge_tph,
        cap,
    )?;
    if let Some(q) = s.seed.capacity_estimate_tph {
        row(out, "plug-flow estimate (reference-data §5) [t/h]", q, cap)?;
    }
    row(
        out,
        "skirt channel full, side height × Bs × v × ρ [t/h]",
        feeder_model::calc::skirt_channel_capacity(&s.outlet) * 3.6,
        cap,
    )?;
    let g = &r.gate_stream_steady;
    let o = &s.outlet;
    writeln!(
        out,
        "  stream past the gate, Q = ρ̄·Bs·h·v̄ (plug flow: ρ {:.0} kg/m³, h = gate {:.3} m, v = belt {:.2} m/s):\n    \
         bed height {:.3} m ({:.0} % of the gate, {:.0} % of the side height {:.3} m), mean speed {:.3} m/s ({:.0} % of the belt), \
         bulk density {:.0} kg/m³ ({:.0} % of the site's)",
        o.bulk_density_kg_m3,
        o.front_height_m,
        o.belt_speed_m_s,
        g.bed_height_m,
        100.0 * g.bed_height_m / o.front_height_m,
        100.0 * g.bed_height_m / o.side_height_m,
        o.side_height_m,
        g.mean_speed_m_s,
        100.0 * g.mean_speed_m_s / o.belt_speed_m_s,
        g.bulk_density_kg_m3,
        100.0 * g.bulk_density_kg_m3 / o.bulk_density_kg_m3,
    )?;
    if !r.gate_zones.is_empty() {
        writeln!(
            out,
            "  flow through the opening 0.3 m in front of the gate, by height (gate_section.png):"
        )?;
        for z in &r.gate_zones {
            writeln!(
                out,
                "    z {:.3}–{:.3} m {:<27} {:>7.0} t/h of plug flow {:>5.0} t/h ({:>3.0} %; open area {:.3} m²)",
                z.z_m.0,
                z.z_m.1,
                z.name,
                z.flow_tph,
                z.plug_tph,
                100.0 * z.flow_tph / z.plug_tph.max(1e-9),
                z.area_m2
            )?;
        }
    }
    print_stream_zones(&r.stream_zones, out)?;
    writeln!(
        out,
        "  steady window {:.1}–{:.1} s; seed Fig 29 DEM: 96.03 kN (Table 16: 94.59 kN)",
        r.steady_window_s.0, r.steady_window_s.1
    )?;
    let (a, b, c) = r.mass_balance_kg;
    writeln!(
        out,
        "  mass: {:.1} kg inserted = {:.1} in system + {:.1} discharged + {:.1} lost{}",
        r.inserted_t * 1e3,
        a,
        b,
        c,
        [
            (r.topped_up_t, "topped up in the fill"),
            (r.resupplied_t, "resupplied from above")
        ]
        .iter()
        .filter(|(t, _)| *t > 0.0)
        .map(|(t, what)| format!(" ({:.1} kg of it {what})", t * 1e3))
        .collect::<String>()
    )?;
    for w in &r.warnings {
        writeln!(out, "  warning: {w}")?;
    }
    for f in r
        .files
        .iter()
        .filter(|f| !f.to_string_lossy().contains("particles_"))
    {
        writeln!(out, "  wrote {}", f.display())?;
    }
    let n_vtk = r
        .files
        .iter()
        .filter(|f| f.to_string_lossy().contains("particles_"))
        .count();
    if n_vtk > 0 {
        writeln!(
            out,
            "  wrote {n_vtk} VTK particle snapshots in vtk/ (ParaView; geometry in geometry/*.vtk)"
        )?;
    }
    Ok(())
}

/// The stream past the gate against the skirt channel full at belt speed, by zone
/// ([`super::section::GateSection::stream_zones`]).
pub fn print_stream_zones(
    zones: &[super::section::Zone],
    out: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    if zones.is_empty() {
        return Ok(());
    }
    let plug: f64 = zones.iter().map(|z| z.plug_tph).sum();
    let flow: f64 = zones.iter().map(|z| z.flow_tph).sum();
    writeln!(
        out,
        "  the stream past the gate against the skirt channel full at belt speed ({plug:.0} t/h; the site capacities are within −1…+4 % of it), by zone:"
    )?;
    for z in zones {
        writeln!(
            out,
            "    {:<42} {:>6.0} t/h of plug flow {:>5.0} t/h ({}) shortfall {:>+5.0} t/h = {:>+5.1} % of channel-full",
            z.name,
            z.flow_tph,
            z.plug_tph,
            if z.plug_tph > 0.0 {
                format!("{:>3.0} %", 100.0 * z.flow_tph / z.plug_tph)
            } else {
                "  —  ".to_string()
            },
            z.plug_tph - z.flow_tph,
            100.0 * (z.plug_tph - z.flow_tph) / plug.max(1e-9)
        )?;
    }
    writeln!(
        out,
        "    total                                      {flow:>6.0} t/h of {plug:.0} t/h: {:+.1} %",
        100.0 * (flow - plug) / plug.max(1e-9)
    )?;
    Ok(())
}

/// `feeder dem SCENARIO --zones`: no run; the zones of the stream past the gate again, from
/// the `gate_section.csv` of an earlier run of the scenario in `out_dir` (default
/// out/dem-<stem>), for runs made before the zones were printed.
pub fn stream_zones_from_csv(
    scenario: Option<&Path>,
    out_dir: Option<PathBuf>,
    out: &mut dyn std::io::Write,
) -> Result<(), FeederDemError> {
    let s = load_scenario(scenario)?;
    let settings = super::DemSettings::from_scenario(&s)?;
    let g = super::geometry::generate(&settings)?;
    let csv = out_dir
        .unwrap_or_else(|| default_out_dir(scenario))
        .join("gate_section.csv");
    let mut sec = super::section::GateSection::new(&g);
    sec.read_past_csv(&csv)?;
    let zones = sec.stream_zones(s.outlet.bulk_density_kg_m3, settings.belt_speed_m_s);
    let stdout = Path::new("stdout");
    writeln!(out, "{} — from {}:", s.meta.name, csv.display())
        .map_err(|e| super::io_err(stdout, e))?;
    print_stream_zones(&zones, out).map_err(|e| super::io_err(stdout, e))
}

/// `feeder dem [SCENARIO]`.
pub fn dem(
    scenario: Option<&Path>,
    out_dir: Option<PathBuf>,
    threads: usize,
    no_cache: bool,
    no_vtk: bool,
    steady_time_s: Option<f64>,
) -> Result<(), FeederDemError> {
    let mut s = load_scenario(scenario)?;
    if threads > 0 {
        let mut d = s.dem.clone().unwrap_or_default();
        d.threads = Some(threads);
        s.dem = Some(d);
    }
    let opts = RunOptions {
        out_dir: out_dir.unwrap_or_else(|| default_out_dir(scenario)),
        use_cache: !no_cache,
        progress: true,
        write_vtk: !no_vtk,
        steady_time_s,
    };
    let r = run_startup(&s, &opts)?;
    print_summary(&s, &r, &mut std::io::stdout())
        .map_err(|e| super::io_err(Path::new("stdout"), e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shear-zone rows: the DEM's μE is shear ÷ load, and the load the site shear needs
    /// is the site shear ÷ that μE (held-steel CV014: 80.35 kN on ≈ 110 kN).
    #[test]
    fn shear_zone_rows_set_the_dem_beside_method_2() {
        let z = super::super::run::ShearZone {
            outlet_load_steady_kn: 110.0,
            outlet_target_kn: Some(110.25),
            load_width_m: 0.89,
            overburden_factor: 1.0,
            method2_vf_kn: 123.38,
            method2_front_width_m: 0.95,
            method2_mu_e: 0.7037,
            dem_mu_e: 80.35 / 110.0,
        };
        assert!((z.load_for_shear_kn(90.89) - 90.89 * 110.0 / 80.35).abs() < 1e-9);
        assert!((z.shear_at_target_kn().unwrap() - 80.35 * 110.25 / 110.0).abs() < 1e-9);
        let mut out = Vec::new();
        print_shear_zone(&z, 80.35, Some(90.89), &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        for want in [
            "load through the outlet, steady [kN]",
            "123.38",
            "-10.8 %",
            "0.730",
            "0.704",
            "+3.8 %",
            "load the site shear needs [kN]",
            "124.43",
            "at b 0.890 m × 1.0000",
            // μE × the target: 80.35 / 110 × 110.25 = 80.53 kN, −11.4 % of 90.89
            "shear at the target load [kN]",
            "80.53",
            "-11.4 %",
        ] {
            assert!(text.contains(want), "missing {want:?} in\n{text}");
        }
    }
}
