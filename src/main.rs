//! `feeder` command line. Each subcommand parses its options and calls one library function.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};

/// Belt feeder start-up co-simulation: DEM coal load coupled to a 110 kW drive model.
#[derive(Parser)]
#[command(name = "feeder", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Analytic feeder loads (Bridgestone, Roberts/AS 3774, DIN 22101) and the site back-calculation.
    Calc {
        /// Scenario TOML (default: the built-in CV014 after alteration).
        scenario: Option<PathBuf>,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// Present the case study's own chain as selected (Method 2 with hs added as metres,
        /// ηT as printed). Both chains are always computed; the default selects the corrected one.
        #[arg(long)]
        seed_literal: bool,
    },
    /// Direct-on-line start of the drive with a given belt load.
    Drive {
        /// Scenario TOML (default: the built-in CV014 after alteration).
        scenario: Option<PathBuf>,
        /// Hopper shear force [kN] (default: the site's 90.89 kN).
        #[arg(long, conflicts_with = "empty")]
        shear_kn: Option<f64>,
        /// Empty belt: no shear, resistance = the seed's site figure 47.01 kN unless --resistance-kn.
        #[arg(long)]
        empty: bool,
        /// Conveyor resistance [kN] (default: the scenario's, 45.82 kN for CV014).
        #[arg(long)]
        resistance_kn: Option<f64>,
        /// Simulated time after switch-on [s].
        #[arg(long, default_value_t = 30.0)]
        t_end: f64,
        /// Output sample interval [s].
        #[arg(long, default_value_t = 0.01)]
        dt: f64,
        /// Write the samples as CSV (reference-data §7 columns + internal states).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write a PNG plot of current and belt speed.
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// Run the DEM feeder model: `feeder dem SCENARIO` (fill, 4 s belt start-up, steady flow;
    /// CSV, shear-force PNG, VTK) or the engine example `feeder dem --example belt-heap`.
    Dem(DemArgs),
    /// Coupled DEM <-> drive start-up prediction (the main job).
    Startup(feeder::startup::StartupArgs),
    /// Build and check the FMUs.
    Fmu {
        #[command(subcommand)]
        action: FmuAction,
    },
    /// Calibrate DEM friction to the site shear force (CV014, 90.89 kN), write
    /// models/dem_calibration.toml, then predict the three capacities without re-tuning.
    Calibrate {
        /// Scenario TOML (default: the built-in CV014 after alteration).
        scenario: Option<PathBuf>,
        /// Output folder (fills, runs, calibration.json).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Most new search runs (each a fresh fill at its own friction + 4 s of belt, ≈ 12 s
        /// simulated, 5–13 min on 2 cores); 0: no runs, re-fit and rewrite the earlier runs
        /// of models/dem_calibration.toml (none: use its friction as it is).
        #[arg(long, default_value_t = 6)]
        max_runs: usize,
        /// Skip the three blind capacity predictions.
        #[arg(long)]
        no_capacities: bool,
        /// Also replace models/load_surrogate.toml with the DEM-calibrated curve (always
        /// written to OUT/load_surrogate_dem.toml).
        #[arg(long)]
        write_surrogate: bool,
        /// The force matched to the site's 90.89 kN: `plateau` (the steady shear), `peak`
        /// (the shear peak during the start-up ramp; seed 9.4 measured the start-up
        /// condition) or `target-load` (the plateau at the outlet servo's target load:
        /// shear × target / the window's load through the outlet; needs
        /// `overburden_at = "outlet"`). Default: the scenario's `[dem] calibration_match`
        /// (the shipped CV014: target-load), else plateau.
        #[arg(long = "match", value_name = "QUANTITY")]
        matched: Option<feeder_dem::calibrate::Matched>,
        /// Shorthand for `--match peak`.
        #[arg(long, conflicts_with = "matched")]
        peak: bool,
        /// Friction scale s of the first new run (μ = s × the scenario's base friction;
        /// default: s* of the pooled earlier runs, or 1 without them).
        #[arg(long)]
        start_scale: Option<f64>,
        /// Also pool the runs of this calibration file (repeatable; the runs already in
        /// models/dem_calibration.toml are always pooled unless --no-merge).
        #[arg(long, value_name = "FILE")]
        merge: Vec<PathBuf>,
        /// Fresh start: pool no earlier run (the old file is copied to OUT first).
        #[arg(long)]
        no_merge: bool,
        /// After the search, N replicate runs at the fitted s*, each a fresh fill from its own
        /// generator seed: the fill-to-fill scatter (pooled like every run; with
        /// --max-runs 0 only the replicates run).
        #[arg(long, default_value_t = 0, value_name = "N")]
        replicates: usize,
        /// Also pool runs recorded without a settings fingerprint (files before
        /// fingerprints), vouching they were made with the current model settings.
        #[arg(long)]
        merge_unfingerprinted: bool,
        /// Fit the particle density ρp together with the friction scale s: s to the site
        /// shear, ρp so that the stream past the gate has the site's bulk density
        /// (outlet.bulk_density_kg_m3, 860 kg/m³): each run at ρp = 860 / φ̂(s), φ = stream
        /// density / ρp fitted over the runs so far. Writes the fitted ρp to the calibration
        /// file (applied with its friction) and predicts the capacities with it. Its runs
        /// have their own settings fingerprint and never pool with the default mode's.
        #[arg(long)]
        match_stream_density: bool,
        /// Steady running of each blind capacity prediction after its 4 s ramp [s]; the
        /// capacity is the gate flow from 4 s after the ramp (once the stream past the gate
        /// has densified) to the end.
        #[arg(long, value_name = "S", default_value_t = feeder_dem::calibrate::PREDICTION_STEADY_S)]
        prediction_steady: f64,
    },
    /// DEM laboratory tests of the feeder's particles (poured bulk density, angle of
    /// repose, tilting plate, Jenike shear cell) beside the case study's lab values.
    Lab {
        /// Scenario TOML (default: the built-in CV014 after alteration).
        scenario: Option<PathBuf>,
        /// Tests to run, comma-separated: density,repose,tilt,shear,wall (default: all).
        #[arg(long, value_name = "LIST")]
        tests: Option<String>,
        /// Friction μ = S × the scenario's base friction, the coefficients its
        /// `[dem] calibration_held` names kept at base (default: the calibrated friction the
        /// scenario resolves to).
        #[arg(long, value_name = "S", conflicts_with = "base")]
        scale: Option<f64>,
        /// The uncalibrated base friction (the scenario's [dem] values or the defaults).
        #[arg(long)]
        base: bool,
        /// Coal–coal linear cohesion k [J/m³] instead of the scenario's
        /// `[dem] cohesion_energy_density_j_m3` (0: cohesionless).
        #[arg(long, value_name = "K")]
        cohesion: Option<f64>,
        /// Particle shape instead of the scenario's `[dem] fine_particles`: spheres, clumps
        /// (3 spheres on a triangle), tetra-clumps (4 on a tetrahedron), rod-clumps (3 in a
        /// line).
        #[arg(long, value_name = "KEY")]
        shape: Option<String>,
        /// Shear cell: settle the fill S seconds with frictionless coal first (a dense
        /// packing, e.g. 3 for clumps), then switch the friction on.
        #[arg(long, value_name = "S")]
        dense_prep: Option<f64>,
        /// Shear cell: shear time of each later stress level S, of the first 2 S [s]
        /// (default 2.5).
        #[arg(long, value_name = "S")]
        stage_time: Option<f64>,
        /// Output folder (default out/lab-<scenario stem>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// Worker threads (default: the scenario's).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Compare a recording with the model and name the missing physics.
    Diagnose(feeder::diagnose_cli::DiagnoseArgs),
    /// Benchmarks against peer tools.
    Bench {
        #[command(subcommand)]
        target: BenchTarget,
    },
}

/// `feeder dem` options.
#[derive(clap::Args)]
struct DemArgs {
    /// Scenario TOML (the feeder-scale DEM).
    scenario: Option<PathBuf>,
    /// Run a built-in engine example instead: `belt-heap` (a heap poured onto a belt that
    /// then starts; VTK frames for ParaView).
    #[arg(long, value_name = "NAME")]
    example: Option<String>,
    /// Output folder of the example.
    #[arg(long, default_value = BELT_HEAP_OUT)]
    out: PathBuf,
    /// Write a VTK frame every N steps.
    #[arg(long, default_value_t = 200)]
    every: u64,
    /// Simulated time [s].
    #[arg(long, default_value_t = 4.0)]
    time: f64,
    /// Threads (0 = all cores; scenario runs: the scenario's dem.threads, default 2).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Scenario runs: ignore the cached fill checkpoint (fill and settle again).
    #[arg(long)]
    no_cache: bool,
    /// Scenario runs: no VTK particle snapshots.
    #[arg(long)]
    no_vtk: bool,
    /// Scenario runs: steady running time after the ramp [s] (default: dem.steady_time_s).
    /// The steady window (capacity, shear, stream) starts 1 s after the ramp for up to 5 s,
    /// 4 s after it from 8 s on, once the stream past the gate has densified.
    #[arg(long)]
    steady: Option<f64>,
    /// Instead of the start-up: the coarse DEM of the whole hopper at rest, its vertical
    /// stress profile and outlet load against Roberts (out/dem-<stem>/full-hopper).
    #[arg(long)]
    full_hopper: bool,
    /// --full-hopper: sphere radius [m] (CV014: 19 766 spheres at 0.16).
    #[arg(long, default_value_t = feeder_dem::full_hopper::DEFAULT_RADIUS_M)]
    full_hopper_radius: f64,
    /// --full-hopper: end walls "steel" (as the feeder slice) or "frictionless" (Roberts'
    /// plane flow has no end walls).
    #[arg(long, default_value = "steel")]
    end_walls: String,
    /// --full-hopper: seed of the fill (another seed, another packing: the scatter).
    #[arg(long, default_value_t = 0)]
    full_hopper_seed: u64,
    /// Instead of a run: where the stream past the gate of an earlier run of SCENARIO falls
    /// short of the skirt channel full at belt speed, by zone, from its gate_section.csv
    /// (in --out, default out/dem-<stem>).
    #[arg(long)]
    zones: bool,
}

/// Default `--out` of `feeder dem --example belt-heap`.
const BELT_HEAP_OUT: &str = "out/belt-heap";

impl DemArgs {
    /// `--out` of a scenario run, `--full-hopper` or `--zones`: None when it is the example's
    /// default (scenario runs then use out/dem-<stem>).
    fn scenario_out(&self) -> Option<PathBuf> {
        (self.out != Path::new(BELT_HEAP_OUT)).then(|| self.out.clone())
    }
}

/// `feeder bench …` targets.
#[derive(Subcommand)]
enum BenchTarget {
    /// Our DEM engine vs LIGGGHTS on the shared deck bench_box.in (same case, back to back).
    Dem {
        /// Particle counts, comma separated (multiples of 20).
        #[arg(long, value_delimiter = ',', default_values_t = [10_000usize, 50_000])]
        n: Vec<usize>,
        /// Thread counts (LIGGGHTS: MPI ranks), comma separated.
        #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2])]
        threads: Vec<usize>,
        /// Steps per phase (settle and bed); the deck uses 3000.
        #[arg(long, default_value_t = 3000)]
        steps: u64,
        /// Do not run LIGGGHTS even when it is installed.
        #[arg(long)]
        no_peer: bool,
        /// Use another LIGGGHTS deck than the shipped copy of bench_box.in.
        #[arg(long)]
        deck: Option<PathBuf>,
        /// Runs per case, ours and LIGGGHTS alternately; prints the median of the
        /// back-to-back pair ratios and their min/max (the machine's speed drifts).
        #[arg(long, default_value_t = 1)]
        repeat: usize,
        /// Print our engine's per-phase wall-time breakdown after each run.
        #[arg(long)]
        phases: bool,
    },
    /// Wall time of `feeder diagnose` against its target (60 s per 35 s at 50 Hz).
    Diagnose {
        /// Built-in same-model cases to time, comma separated.
        #[arg(long, value_delimiter = ',', default_values_t = ["control_loaded".to_string(), "supply_voltage_sag".to_string()])]
        cases: Vec<String>,
        /// Recordings (CSV) to time as well.
        recordings: Vec<PathBuf>,
    },
}

fn run_dem(a: DemArgs) -> Result<()> {
    match (a.example.as_deref(), &a.scenario) {
        (Some("belt-heap"), _) => {
            let opts = feeder::dem_cli::BeltHeapOptions {
                out: a.out,
                every: a.every,
                t_end_s: a.time,
                threads: a.threads,
                ..Default::default()
            };
            let files = feeder::dem_cli::run_belt_heap(&opts, &mut std::io::stdout())?;
            println!(
                "wrote {} files; ParaView: open {}",
                files.len(),
                opts.out.join("particles.pvd").display()
            );
            Ok(())
        }
        (Some(other), _) => bail!("unknown example {other:?}; available: belt-heap"),
        (None, scenario) if a.full_hopper => {
            use feeder_dem::full_hopper as fh;
            let end_walls = fh::WallFriction::parse(&a.end_walls).ok_or_else(|| {
                anyhow::anyhow!(
                    "--end-walls {:?}: must be \"steel\" or \"frictionless\"",
                    a.end_walls
                )
            })?;
            let s = feeder_dem::cli::load_scenario(scenario.as_deref())?;
            let opts = fh::FullHopperOptions {
                out_dir: a.scenario_out(),
                radius_m: a.full_hopper_radius,
                end_walls,
                seed: a.full_hopper_seed,
                threads: a.threads,
                use_cache: !a.no_cache,
                write_vtk: !a.no_vtk,
                progress: true,
            };
            fh::run_cli(&s, &opts, &mut std::io::stdout())?;
            Ok(())
        }
        (None, scenario) if a.zones => {
            feeder_dem::cli::stream_zones_from_csv(
                scenario.as_deref(),
                a.scenario_out(),
                &mut std::io::stdout(),
            )?;
            Ok(())
        }
        (None, scenario) => {
            feeder_dem::cli::dem(
                scenario.as_deref(),
                a.scenario_out(),
                a.threads,
                a.no_cache,
                a.no_vtk,
                a.steady,
            )?;
            Ok(())
        }
    }
}

fn run_bench(t: BenchTarget) -> Result<()> {
    match t {
        BenchTarget::Dem {
            n,
            threads,
            steps,
            no_peer,
            deck,
            repeat,
            phases,
        } => {
            let opts = feeder::bench::BenchOptions {
                n,
                threads,
                settle_steps: steps,
                bed_steps: steps,
                peer: !no_peer,
                deck,
                repeat,
                phases,
            };
            feeder::bench::run(&opts, &mut std::io::stdout())
        }
        BenchTarget::Diagnose { cases, recordings } => {
            feeder::diagnose_cli::bench(&cases, &recordings, &mut std::io::stdout())
        }
    }
}

/// `feeder fmu …` actions.
#[derive(Subcommand)]
enum FmuAction {
    /// Build every .fmu: `cargo build --release` of the FMU libraries, then zip them with the
    /// generated modelDescription.xml and the model TOMLs (default folder: target/fmu), and
    /// the coupled feeder as the SSP 1.0 package FeederStartup.ssp (drive + surrogate load,
    /// one parameter set per scenario).
    /// FeederLoadDEM.fmu also ships the settled DEM fill, computed once (minutes) into the
    /// `feeder dem` cache out/dem-<scenario>/. Last, the FMI cross-check result sets of every
    /// archive into the sibling folder <out>-cross-check (target/fmu-cross-check).
    Build {
        /// Output folder.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Scenario that FeederLoadDEM.fmu ships (default: the built-in CV014 after
        /// alteration). The FMI tests use the cheaper models/seed_g/cv014.toml.
        #[arg(long)]
        dem_scenario: Option<PathBuf>,
    },
    /// Write the FMI cross-check result set of every archive (FMI 2.0 and 3.0):
    /// fmus/<version>/cs/<platform>/feeder/<version>/<Model>/ with the archive,
    /// <Model>_in.csv, <Model>_ref.csv, <Model>_ref.opt and ReadMe.md. FeederLoadDEM's set is
    /// written when its archive is in the folder (its reference runs on the archive's fill).
    CrossCheck {
        /// Folder of the built archives (default: build FeederDrive and FeederLoadSurrogate
        /// into target/fmu first; FeederLoadDEM if `feeder fmu build` left it there).
        #[arg(long)]
        fmu_dir: Option<PathBuf>,
        /// Root of the result set (default: target/fmu-cross-check).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Print the generated modelDescription.xml of one FMU (file name, e.g. FeederDrive.fmu).
    Describe {
        /// Archive name as listed by `feeder fmu build`.
        name: String,
    },
}

/// The FMI cross-check result sets of the archives in `fmu_dir`, below `out`: FeederDrive and
/// FeederLoadSurrogate from the library, FeederLoadDEM by its packager on the archive's own
/// fill (when it is there).
fn write_cross_check(
    root: &std::path::Path,
    fmu_dir: &std::path::Path,
    out: &std::path::Path,
) -> Result<Vec<PathBuf>> {
    let mut dirs = fmu::crosscheck::write_all(fmu_dir, &root.join("models"), out)?;
    let dem = fmu::package::cross_check_dem(root, fmu_dir, out)?;
    if dem.is_empty() {
        eprintln!(
            "no {} in {}: no DEM cross-check set (feeder fmu build writes it)",
            fmu::package::DEM_FMU,
            fmu_dir.display()
        );
    }
    for d in &dem {
        // both folders hold the archive as `<model identifier>.fmu`
        if let Ok(m) = std::fs::metadata(d.join(fmu::package::DEM_FMU))
            && m.len() as f64 > 10e6
        {
            eprintln!(
                "warning: {} is {:.1} MB, above the 10 MB of the FMI cross-check rules (a \
                 scenario with fewer spheres stays under; docs/fmu.md)",
                d.display(),
                m.len() as f64 * 1e-6
            );
        }
    }
    dirs.extend(dem);
    Ok(dirs)
}

/// Where `feeder fmu build` writes the cross-check sets of the archives in `dir`: the sibling
/// `<dir>-cross-check` (`target/fmu-cross-check` for the default `target/fmu`).
fn cross_check_dir(dir: &std::path::Path) -> PathBuf {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "fmu".into());
    dir.with_file_name(format!("{name}-cross-check"))
}

fn run_fmu(action: FmuAction) -> Result<()> {
    match action {
        FmuAction::Build { out, dem_scenario } => {
            let root = fmu::package::default_workspace_root();
            for p in fmu::package::build_all(&root, out.as_deref())? {
                println!("{}", p.display());
            }
            // FeederStartup.ssp: the drive and the surrogate load, coupled
            let dir = out
                .clone()
                .unwrap_or_else(|| fmu::package::target_dir(&root).join("fmu"));
            let (ssp, skipped) = feeder::ssp::write(&dir, &dir)?;
            println!("{}", ssp.display());
            for s in skipped {
                eprintln!("{}: no parameter set for {s}", feeder::ssp::SSP_NAME);
            }
            // FeederLoadDEM.fmu (ships the settled fill: computed once, then cached)
            let dem = fmu::package::build_dem(&root, out.as_deref(), dem_scenario.as_deref())?;
            println!("{}", dem.display());
            // FeederStartupDEM.ssp: the drive and the DEM of that scenario
            let sc = match &dem_scenario {
                Some(p) => feeder_model::scenario::Scenario::load(p)?,
                None => feeder_model::scenario::Scenario::default_builtin()?,
            };
            println!(
                "{}",
                feeder::ssp::write_dem(&dir, &dem, &sc, &dir)?.display()
            );
            // the FMI cross-check result sets of every archive, beside the archive folder
            let cc = cross_check_dir(&dir);
            for d in write_cross_check(&root, &dir, &cc)? {
                println!("{}", d.display());
            }
            Ok(())
        }
        FmuAction::CrossCheck { fmu_dir, out } => {
            let root = fmu::package::default_workspace_root();
            let fmu_dir = match fmu_dir {
                Some(d) => d,
                None => {
                    fmu::package::build_all(&root, None)?;
                    fmu::package::target_dir(&root).join("fmu")
                }
            };
            let out =
                out.unwrap_or_else(|| fmu::package::target_dir(&root).join("fmu-cross-check"));
            for d in write_cross_check(&root, &fmu_dir, &out)? {
                println!("{}", d.display());
            }
            Ok(())
        }
        FmuAction::Describe { name } => {
            // FeederLoadDEM.fmu: from its packager (built if needed; no DEM fill computed)
            let root = fmu::package::default_workspace_root();
            print!("{}", fmu::package::describe(&root, &name)?);
            Ok(())
        }
    }
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Calc {
            scenario,
            json,
            seed_literal,
        } => run_calc(scenario, json, seed_literal),
        Command::Drive {
            scenario,
            shear_kn,
            empty,
            resistance_kn,
            t_end,
            dt,
            out,
            plot,
        } => run_drive(
            scenario,
            shear_kn,
            empty,
            resistance_kn,
            t_end,
            dt,
            out,
            plot,
        ),
        Command::Dem(a) => run_dem(a),
        Command::Startup(a) => feeder::startup::cli(&a).map_err(|e| anyhow::anyhow!(e)),
        Command::Fmu { action } => run_fmu(action),
        Command::Calibrate {
            scenario,
            out,
            max_runs,
            no_capacities,
            write_surrogate,
            matched,
            peak,
            start_scale,
            merge,
            no_merge,
            merge_unfingerprinted,
            replicates,
            match_stream_density,
            prediction_steady,
        } => Ok(feeder_dem::calibrate::cli(
            &feeder_dem::calibrate::CalibrateArgs {
                scenario,
                out_dir: out,
                max_runs,
                skip_capacities: no_capacities,
                write_surrogate,
                matched: if peak {
                    Some(feeder_dem::calibrate::Matched::Peak)
                } else {
                    matched
                },
                start_scale,
                merge,
                no_merge,
                merge_unfingerprinted,
                replicates,
                match_stream_density,
                prediction_steady_s: Some(prediction_steady),
            },
            &mut std::io::stdout(),
        )?),
        Command::Lab {
            scenario,
            tests,
            scale,
            base,
            cohesion,
            shape,
            dense_prep,
            stage_time,
            out,
            json,
            threads,
        } => {
            feeder_dem::lab::cli::run(
                &feeder_dem::lab::cli::LabArgs {
                    scenario,
                    tests,
                    scale,
                    base,
                    cohesion,
                    shape,
                    dense_prep_s: dense_prep,
                    stage_time_s: stage_time,
                    out_dir: out,
                    progress: !json,
                    json,
                    threads,
                },
                &mut std::io::stdout(),
            )?;
            Ok(())
        }
        Command::Diagnose(args) => feeder::diagnose_cli::run(&args),
        Command::Bench { target } => run_bench(target),
    }
}

/// `feeder calc`: load the scenario (built-in CV014 by default), run the analytic calculation,
/// print the table or the JSON.
fn run_calc(scenario: Option<PathBuf>, json: bool, seed_literal: bool) -> Result<()> {
    use feeder_model::calc::{CalcOptions, Chain, run};
    use feeder_model::scenario::Scenario;
    use std::io::Write;
    let sc = match &scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default_builtin()?,
    };
    let options = CalcOptions {
        chain: if seed_literal {
            Chain::SeedLiteral
        } else {
            Chain::Corrected
        },
    };
    let report = run(&sc, &options)?;
    let text = if json {
        format!("{}\n", serde_json::to_string_pretty(&report.to_json())?)
    } else {
        let mut t = String::new();
        if scenario.is_none() {
            t.push_str(&format!(
                "(no SCENARIO given: using the default, {})\n\n",
                sc.file()
            ));
        }
        t.push_str(&report.table().to_string());
        t
    };
    // A closed pipe (`feeder calc | head`) is not an error.
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}

/// `feeder drive`: simulate a DOL start, print the figures beside the site's, write CSV/PNG.
#[allow(clippy::too_many_arguments)]
fn run_drive(
    scenario: Option<PathBuf>,
    shear_kn: Option<f64>,
    empty: bool,
    resistance_kn: Option<f64>,
    t_end: f64,
    dt: f64,
    out: Option<PathBuf>,
    plot: Option<PathBuf>,
) -> Result<()> {
    use feeder_model::scenario::Scenario;
    let sc = match &scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default_builtin()?,
    };
    let opts = feeder::drive::DriveOptions {
        shear_kn,
        empty,
        resistance_kn,
        t_end_s: t_end,
        dt_out_s: dt,
    };
    let run = feeder::drive::run(&sc, &opts)?;
    if scenario.is_none() {
        println!("(no SCENARIO given: using the default, {})\n", sc.file());
    }
    print!("{}", feeder::drive::table(&run));
    if let Some(p) = &out {
        feeder::drive::write_csv(p, &run.samples)?;
        println!("wrote {}", p.display());
    }
    if let Some(p) = &plot {
        feeder::drive::plot(p, &run)?;
        println!("wrote {}", p.display());
    }
    Ok(())
}
