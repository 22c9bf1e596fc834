//! `feeder lab [SCENARIO] [--tests density,repose,tilt,shear,wall] [--scale S | --base]
//! [--out DIR] [--json]`: the laboratory tests of the feeder's particles, the table of DEM
//! against lab values, OUT/lab.csv, OUT/lab.json and the PNGs (heap profile, tilt).

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::density::{self, DensityOptions};
use super::repose::{self, ReposeOptions};
use super::shear_cell::{self, ShearCellOptions};
use super::tilt::{self, TiltOptions};
use super::{LabFigure, LabMaterial, figure_table};
use crate::calibrate::FrictionPath;
use crate::cli::load_scenario;
use crate::{DemSettings, FeederDemError, Friction, io_err};

/// One laboratory test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum LabTest {
    /// Poured bulk density.
    Density,
    /// Angle of repose.
    Repose,
    /// Tilting plate (steel, rubber).
    Tilt,
    /// Jenike shear cell, coal on coal (δ).
    Shear,
    /// Jenike shear cell, coal on a steel liner (φw).
    Wall,
}

impl LabTest {
    /// Every test, in the order run.
    pub const ALL: [LabTest; 5] = [
        LabTest::Density,
        LabTest::Repose,
        LabTest::Tilt,
        LabTest::Shear,
        LabTest::Wall,
    ];

    /// The name used by `--tests`.
    pub fn name(self) -> &'static str {
        match self {
            LabTest::Density => "density",
            LabTest::Repose => "repose",
            LabTest::Tilt => "tilt",
            LabTest::Shear => "shear",
            LabTest::Wall => "wall",
        }
    }
}

/// Parses `--tests a,b,c` (names of [`LabTest::name`]; order and repeats do not matter).
pub fn parse_tests(s: &str) -> Result<Vec<LabTest>, FeederDemError> {
    let mut out = vec![];
    for part in s.split(',').map(str::trim) {
        let t = LabTest::ALL
            .iter()
            .find(|t| t.name() == part)
            .ok_or_else(|| {
                FeederDemError::Invalid(format!(
                    "--tests {s:?}: unknown test {part:?}; available: density, repose, tilt, shear, wall"
                ))
            })?;
        if !out.contains(t) {
            out.push(*t);
        }
    }
    out.sort_by_key(|t| LabTest::ALL.iter().position(|a| a == t));
    Ok(out)
}

/// Options of `feeder lab`.
#[derive(Debug, Clone, Default)]
pub struct LabArgs {
    /// Scenario file (None: the built-in CV014 after alteration).
    pub scenario: Option<PathBuf>,
    /// `--tests` (None: all).
    pub tests: Option<String>,
    /// `--scale S`: μ = S × the base friction (the coefficients `[dem] calibration_held` names
    /// stay at base, as on the calibration path).
    pub scale: Option<f64>,
    /// `--base`: the uncalibrated base friction.
    pub base: bool,
    /// `--cohesion K`: coal–coal linear cohesion k \[J/m³\] instead of the scenario's.
    pub cohesion: Option<f64>,
    /// `--shape KEY`: the particle shape (a `[dem] fine_particles` value) instead of the
    /// scenario's.
    pub shape: Option<String>,
    /// `--dense-prep S`: shear-cell fill settled S seconds frictionless first
    /// ([`ShearCellOptions::dense_prep_time_s`]).
    pub dense_prep_s: Option<f64>,
    /// `--stage-time S`: shear time of each later level S, of the first 2 S \[s\]
    /// (default 2.5 and 5).
    pub stage_time_s: Option<f64>,
    /// Output folder (default out/lab-<stem>).
    pub out_dir: Option<PathBuf>,
    /// Print JSON instead of the table.
    pub json: bool,
    /// Worker threads (0: the scenario's).
    pub threads: usize,
    /// Show progress bars.
    pub progress: bool,
}

/// A test that failed (the others still run).
#[derive(Debug, Clone, Serialize)]
pub struct LabFailure {
    /// Test name.
    pub test: String,
    /// Error message.
    pub error: String,
}

/// The report of `feeder lab`.
#[derive(Debug, Clone, Serialize)]
pub struct LabReport {
    /// Scenario file.
    pub scenario: String,
    /// Friction used.
    pub friction: Friction,
    /// Where it comes from.
    pub friction_source: String,
    /// Particles and contact law.
    pub material: LabMaterial,
    /// Δt \[s\].
    pub time_step_s: f64,
    /// Measured figures.
    pub figures: Vec<LabFigure>,
    /// Tests that failed.
    pub failures: Vec<LabFailure>,
    /// Wall time of each test \[s\].
    pub wall_s: Vec<(String, f64)>,
    /// Total wall time \[s\].
    pub total_wall_s: f64,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// Resolves the material: the scenario's fine particles and its calibrated friction, the
/// base friction (`base`: the scenario's `[dem]` values with the calibration file
/// ignored), or `scale` × base. Returns the material and the friction's source.
pub fn resolve_material(
    s: &feeder_model::scenario::Scenario,
    scale: Option<f64>,
    base: bool,
) -> Result<(LabMaterial, String), FeederDemError> {
    if scale.is_some() && base {
        return Err(FeederDemError::Invalid(
            "--scale and --base: give one of them (--scale S is S × the base friction)".into(),
        ));
    }
    let st = DemSettings::from_scenario(s)?;
    let m = LabMaterial::from_settings(&st);
    if !(base || scale.is_some()) {
        return Ok((m, st.friction_source.clone()));
    }
    let mut plain = s.clone();
    let mut d = plain.dem.clone().unwrap_or_default();
    d.calibration_file = Some(String::new());
    plain.dem = Some(d);
    let fr = DemSettings::from_scenario(&plain)?.friction;
    // --scale follows the calibration's path: the coefficients `calibration_held` names stay
    let held = s
        .dem
        .as_ref()
        .and_then(|d| d.calibration_held.clone())
        .unwrap_or_default();
    let path = FrictionPath::new(fr, &held)?;
    match scale {
        None => Ok((
            m.with_friction(fr),
            format!(
                "--base: uncalibrated base μ of {} [dem] (or defaults)",
                s.file()
            ),
        )),
        Some(k) if k.is_finite() && k > 0.0 => Ok((
            m.with_friction(path.at(k)),
            format!(
                "--scale {k}: the calibration path of {} [dem] at s = {k}: {}",
                s.file(),
                path.text()
            ),
        )),
        Some(k) => Err(FeederDemError::Invalid(format!(
            "--scale {k}: must be a number > 0"
        ))),
    }
}

/// Default output folder: `out/lab-<scenario stem>`.
pub fn default_out_dir(path: Option<&Path>) -> PathBuf {
    let stem = path
        .and_then(|p| p.file_stem())
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "cv014".into());
    PathBuf::from(format!("out/lab-{stem}"))
}

/// The material of the run: [`resolve_material`] with `--threads`, `--cohesion` and
/// `--shape` applied over it, checked.
fn material_of(
    args: &LabArgs,
    s: &feeder_model::scenario::Scenario,
) -> Result<(LabMaterial, String), FeederDemError> {
    let (mut m, source) = resolve_material(s, args.scale, args.base)?;
    if args.threads > 0 {
        m.threads = args.threads;
    }
    if let Some(k) = args.cohesion {
        m.cohesion_energy_density_j_m3 = k;
    }
    if let Some(k) = &args.shape {
        m.shape = crate::FineShape::from_key(k).ok_or_else(|| {
            FeederDemError::Invalid(format!(
                "--shape {k:?}: unknown particle shape; available: {}",
                crate::FineShape::key_list()
            ))
        })?;
    }
    m.check()?;
    Ok((m, source))
}

/// The coal–coal cohesion line of the header: the law and k, with the overlap at which it
/// alone holds two spheres together (flagged above 5 % of R), or "none".
fn cohesion_text(
    m: &LabMaterial,
    table: &dem::MaterialTable,
    coal: dem::MaterialId,
) -> Result<String, FeederDemError> {
    Ok(if m.cohesion_energy_density_j_m3 > 0.0 {
        let d0 = super::cohesive_overlap_m(
            table.material(coal)?,
            m.radius_m,
            m.cohesion_energy_density_j_m3,
        );
        format!(
            "linear, k {:.3e} J/m³ (F = k·A on the overlap area); two spheres held by it alone overlap {:.2} mm = {:.1} % of R{}",
            m.cohesion_energy_density_j_m3,
            1e3 * d0,
            100.0 * d0 / m.radius_m,
            if d0 > 0.05 * m.radius_m {
                " — more than 5 %: the cohesion squeezes the spheres into one another (k too large for this G)"
            } else {
                ""
            }
        )
    } else {
        "none".to_string()
    })
}

/// Prints the header of the table: the scenario, the particles and time step, the particle
/// density, the cohesion and the friction with its source.
fn write_header(
    out: &mut dyn Write,
    s: &feeder_model::scenario::Scenario,
    m: &LabMaterial,
    source: &str,
    table: &dem::MaterialTable,
    coal: dem::MaterialId,
    dt: f64,
) -> Result<(), FeederDemError> {
    let w = |e: std::io::Error| io_err(Path::new("stdout"), e);
    writeln!(
        out,
        "DEM laboratory tests of the feeder's particles: {}",
        s.file()
    )
    .map_err(w)?;
    writeln!(
        out,
        "  particles: R {:.3} m (radii {:.3}–{:.3} m), {}, coal G {:.1e} Pa, Δt {:.3e} s ({:.0} % of the Rayleigh time), {} threads",
        m.radius_m,
        m.min_radius_m(),
        m.radius_m,
        m.shape.text(),
        m.coal_shear_modulus_pa,
        dt,
        100.0 * m.time_step_fraction,
        m.threads
    )
    .map_err(w)?;
    writeln!(
        out,
        "  coal particle density: {}",
        crate::config::particle_density_label(m.particle_density_kg_m3)
    )
    .map_err(w)?;
    writeln!(
        out,
        "  coal–coal cohesion: {}",
        cohesion_text(m, table, coal)?
    )
    .map_err(w)?;
    let f = &m.friction;
    writeln!(
        out,
        "  friction: μs coal-coal {:.3}, coal-steel {:.3}, coal-rubber {:.3}, μr {:.3} ({source})",
        f.mu_s_coal_coal, f.mu_s_coal_steel, f.mu_s_coal_rubber, f.mu_r
    )
    .map_err(w)?;
    Ok(())
}

/// What the tests gave: the figures, the failed tests, the wall time of each test and the
/// plots written.
#[derive(Default)]
struct TestResults {
    /// Measured figures.
    figures: Vec<LabFigure>,
    /// Tests that failed.
    failures: Vec<LabFailure>,
    /// Wall time of each test \[s\].
    wall: Vec<(String, f64)>,
    /// Plots written.
    files: Vec<PathBuf>,
}

impl TestResults {
    /// Records a failed test (the others still run).
    fn record(&mut self, name: &str, e: FeederDemError) {
        self.failures.push(LabFailure {
            test: name.into(),
            error: e.to_string(),
        })
    }
}

/// The shear-cell options of the run: only the cell(s) asked for, coal on coal (δ) and/or
/// the steel plate (φw), with `--dense-prep` and `--stage-time` over the sizes for `m`.
fn shear_cell_options(args: &LabArgs, tests: &[LabTest], m: &LabMaterial) -> ShearCellOptions {
    let sized = ShearCellOptions::sized_for(m);
    ShearCellOptions {
        internal: tests.contains(&LabTest::Shear),
        wall: tests.contains(&LabTest::Wall),
        dense_prep_time_s: args.dense_prep_s.unwrap_or(sized.dense_prep_time_s),
        first_stage_time_s: args
            .stage_time_s
            .map_or(sized.first_stage_time_s, |t| 2.0 * t),
        stage_time_s: args.stage_time_s.unwrap_or(sized.stage_time_s),
        ..sized
    }
}

/// Runs the tests in order, plotting the heap profile and the tilting plate into
/// `out_dir`; the shear cell runs once for δ and φw. A failing test is recorded and the
/// others still run; a plot that cannot be written stops the run.
fn run_tests(
    args: &LabArgs,
    tests: &[LabTest],
    m: &LabMaterial,
    s: &feeder_model::scenario::Scenario,
    out_dir: &Path,
) -> Result<TestResults, FeederDemError> {
    let mut res = TestResults::default();
    let title = |what: &str| {
        format!(
            "{what}: {} (μs cc {:.2}, cs {:.2}, cr {:.2}, μr {:.2})",
            s.file(),
            m.friction.mu_s_coal_coal,
            m.friction.mu_s_coal_steel,
            m.friction.mu_s_coal_rubber,
            m.friction.mu_r
        )
    };
    let shear_done = &mut false;
    for t in tests {
        let t0 = std::time::Instant::now();
        match t {
            LabTest::Density => {
                let o = DensityOptions {
                    progress: args.progress,
                    ..Default::default()
                };
                match density::run(m, &o) {
                    Ok(r) => res.figures.extend(r.figures(m)),
                    Err(e) => res.record("density", e),
                }
            }
            LabTest::Repose => {
                let o = ReposeOptions {
                    progress: args.progress,
                    ..Default::default()
                };
                match repose::run(m, &o) {
                    Ok(r) => {
                        res.figures.extend(r.figures(m, &o));
                        let p = out_dir.join("lab_repose.png");
                        repose::plot(&p, &r, &title("heap profile"))?;
                        res.files.push(p);
                    }
                    Err(e) => res.record("repose", e),
                }
            }
            LabTest::Tilt => {
                let o = TiltOptions {
                    progress: args.progress,
                    ..Default::default()
                };
                match tilt::run(m, &o) {
                    Ok(r) => {
                        res.figures.extend(r.figures(m, &o));
                        let p = out_dir.join("lab_tilt.png");
                        tilt::plot(&p, &r, &title("tilting plate"))?;
                        res.files.push(p);
                    }
                    Err(e) => res.record("tilt", e),
                }
            }
            LabTest::Shear | LabTest::Wall => {
                // one call gives both δ and φw; run it once
                if *shear_done {
                    continue;
                }
                *shear_done = true;
                let want: Vec<&str> = tests
                    .iter()
                    .filter(|t| matches!(t, LabTest::Shear | LabTest::Wall))
                    .map(|t| t.name())
                    .collect();
                let name = format!("shear cell ({})", want.join(", "));
                match shear_cell::figures(m, &shear_cell_options(args, tests, m)) {
                    Ok(f) => res.figures.extend(f),
                    Err(e) => res.record(&name, e),
                }
            }
        }
        let name = if matches!(t, LabTest::Shear | LabTest::Wall) {
            "shear cell"
        } else {
            t.name()
        };
        res.wall
            .push((name.to_string(), t0.elapsed().as_secs_f64()));
    }
    Ok(res)
}

/// Writes lab.csv: one row per figure, DEM beside the lab value with the difference.
fn write_csv(csv_path: &Path, figures: &[LabFigure]) -> Result<(), FeederDemError> {
    feeder_model::atomic::write_with(csv_path, |tmp| -> csv::Result<()> {
        let mut wr = csv::Writer::from_path(tmp)?;
        wr.write_record([
            "test",
            "quantity",
            "unit",
            "dem",
            "dem_se",
            "lab",
            "dem_minus_lab",
            "dem_minus_lab_pct",
            "lab_source",
            "detail",
        ])?;
        let num = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v}"));
        for f in figures {
            let d = f.difference();
            wr.write_record([
                f.test.clone(),
                f.quantity.clone(),
                f.unit.clone(),
                format!("{}", f.dem),
                num(f.dem_se),
                num(f.lab),
                num(d.map(|x| x.0)),
                num(d.map(|x| x.1)),
                f.lab_source.clone(),
                f.detail.clone(),
            ])?;
        }
        wr.flush()?;
        Ok(())
    })
    .map_err(|e| io_err(csv_path, e))
}

/// Prints the table of DEM against lab values, the details, the failed tests, the wall
/// times and the files written.
fn print_report(out: &mut dyn Write, report: &LabReport) -> Result<(), FeederDemError> {
    let w = |e: std::io::Error| io_err(Path::new("stdout"), e);
    write!(out, "{}", figure_table(&report.figures)).map_err(w)?;
    for f in &report.figures {
        if !f.detail.is_empty() {
            writeln!(out, "  {} {}: {}", f.test, f.quantity, f.detail).map_err(w)?;
        }
    }
    for f in &report.failures {
        writeln!(out, "  FAILED: {}: {}", f.test, f.error).map_err(w)?;
    }
    let times: Vec<String> = report
        .wall_s
        .iter()
        .map(|(n, t)| format!("{n} {t:.0} s"))
        .collect();
    writeln!(
        out,
        "  wall time: {} — total {:.0} s",
        times.join(", "),
        report.total_wall_s
    )
    .map_err(w)?;
    for f in &report.files {
        writeln!(out, "  wrote {}", f.display()).map_err(w)?;
    }
    Ok(())
}

/// `feeder lab`: runs the selected tests, prints the table (or JSON) and writes the files.
/// A failing test is reported by name and the others still run.
pub fn run(args: &LabArgs, out: &mut dyn Write) -> Result<LabReport, FeederDemError> {
    let tests = match &args.tests {
        Some(t) => parse_tests(t)?,
        None => LabTest::ALL.to_vec(),
    };
    let s = load_scenario(args.scenario.as_deref())?;
    let (m, source) = material_of(args, &s)?;
    let out_dir = args
        .out_dir
        .clone()
        .unwrap_or_else(|| default_out_dir(args.scenario.as_deref()));
    std::fs::create_dir_all(&out_dir).map_err(|e| io_err(&out_dir, e))?;
    let (table, [coal, ..]) = crate::model::materials(
        &m.friction,
        m.coal_shear_modulus_pa,
        m.coal_density_kg_m3(),
        m.cohesion_energy_density_j_m3,
    )?;
    let dt = m.time_step_s(&table, coal)?;
    if !args.json {
        write_header(out, &s, &m, &source, &table, coal, dt)?;
    }
    let t_all = std::time::Instant::now();
    let TestResults {
        figures,
        failures,
        wall,
        mut files,
    } = run_tests(args, &tests, &m, &s, &out_dir)?;
    let total = t_all.elapsed().as_secs_f64();
    let csv_path = out_dir.join("lab.csv");
    write_csv(&csv_path, &figures)?;
    files.push(csv_path);
    let json_path = out_dir.join("lab.json");
    files.push(json_path.clone());
    let report = LabReport {
        scenario: s.file(),
        friction: m.friction,
        friction_source: source,
        material: m,
        time_step_s: dt,
        figures,
        failures,
        wall_s: wall,
        total_wall_s: total,
        files,
    };
    let js = serde_json::to_string_pretty(&report).map_err(|e| io_err(&json_path, e))?;
    feeder_model::atomic::write(&json_path, &js).map_err(|e| io_err(&json_path, e))?;
    if args.json {
        writeln!(out, "{js}").map_err(|e| io_err(Path::new("stdout"), e))?;
        return Ok(report);
    }
    print_report(out, &report)?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tests_list() {
        assert_eq!(
            parse_tests("tilt, density,tilt").unwrap(),
            vec![LabTest::Density, LabTest::Tilt]
        );
        let e = parse_tests("density,heap").unwrap_err().to_string();
        assert!(e.contains("--tests") && e.contains("heap"), "{e}");
    }

    #[test]
    fn friction_choices() {
        crate::test_support::workspace_cwd();
        let s = feeder_model::scenario::Scenario::default_builtin().unwrap();
        let (b, src) = resolve_material(&s, None, true).unwrap();
        assert!(src.contains("--base"));
        // the default holds coal–coal, coal–rubber and μr (`calibration_held`): --scale
        // moves the coal–steel μs only, as on its calibration path
        let (k, src) = resolve_material(&s, Some(2.0), false).unwrap();
        assert!((k.friction.mu_s_coal_steel - 2.0 * b.friction.mu_s_coal_steel).abs() < 1e-12);
        assert_eq!(k.friction.mu_r, b.friction.mu_r);
        assert_eq!(k.friction.mu_s_coal_coal, b.friction.mu_s_coal_coal);
        assert!(src.contains("held"), "{src}");
        let e = resolve_material(&s, Some(-1.0), false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--scale"), "{e}");
        let e = resolve_material(&s, Some(1.0), true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("--base"), "{e}");
        // nothing held: every coefficient scales
        let mut h = s.clone();
        h.dem.as_mut().unwrap().calibration_held = None;
        let (k, src) = resolve_material(&h, Some(2.0), false).unwrap();
        assert!((k.friction.mu_r - 2.0 * b.friction.mu_r).abs() < 1e-12);
        assert!((k.friction.mu_s_coal_coal - 2.0 * b.friction.mu_s_coal_coal).abs() < 1e-12);
        assert!(!src.contains("held"), "{src}");
    }
}
