//! `feeder-load-dem-master --drive-fmu FeederDrive.fmu --resistance-n R --load-mass-kg-m M
//! [--t-end T] [--macro-step H] [--root ROOT] [--scenario FILE] [--out CSV]
//! [--expect-fill-key KEY]`:
//! the Rust co-simulation master (`feeder_cosim::run`, Gauss–Seidel, force held over the
//! step) of `FeederDrive.fmu` and the feeder DEM in process (`feeder_cosim::DemLoad`, the
//! fill from the `feeder dem` cache), for a short run after switch-on. The reference of the
//! fmpy test of `FeederLoadDEM.fmu` (tests/python/test_load_dem_fmu.py); `feeder startup
//! --fidelity dem` does the same over ≥ 2 s.
//!
//! `--expect-fill-key`: refuse to run (before any fill is computed) unless the scenario's DEM
//! settings give this fill key (the `fill_key` of the FMU's `resources/fill.toml`).
//!
//! CSV columns: t_s, i_rms_a, i_rms_cycle_a, v_belt_mps, f_load_n, f_applied_n.
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use feeder_cosim::{self as cosim, DemLoad, DriveSetup, FmuDrive, MasterOptions};
use feeder_model::scenario::Scenario;

struct Args {
    drive_fmu: PathBuf,
    t_end_s: f64,
    macro_step_s: f64,
    resistance_n: Option<f64>,
    load_mass_kg_m: Option<f64>,
    root: PathBuf,
    scenario: Option<PathBuf>,
    out: Option<PathBuf>,
    expect_key: Option<String>,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        drive_fmu: PathBuf::new(),
        t_end_s: 0.4,
        macro_step_s: cosim::DEFAULT_MACRO_STEP_S,
        resistance_n: None,
        load_mass_kg_m: None,
        root: fmu::package::default_workspace_root(),
        scenario: None,
        out: None,
        expect_key: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let v = it.next().ok_or_else(|| format!("{k} needs a value"))?;
        let num = |v: &str| v.parse::<f64>().map_err(|e| format!("{k} {v}: {e}"));
        match k.as_str() {
            "--drive-fmu" => a.drive_fmu = v.into(),
            "--t-end" => a.t_end_s = num(&v)?,
            "--macro-step" => a.macro_step_s = num(&v)?,
            "--resistance-n" => a.resistance_n = Some(num(&v)?),
            "--load-mass-kg-m" => a.load_mass_kg_m = Some(num(&v)?),
            "--root" => a.root = v.into(),
            "--scenario" => a.scenario = Some(v.into()),
            "--out" => a.out = Some(v.into()),
            "--expect-fill-key" => a.expect_key = Some(v),
            _ => return Err(format!("unknown argument {k}")),
        }
    }
    if a.drive_fmu.as_os_str().is_empty() {
        return Err("--drive-fmu FeederDrive.fmu is required".into());
    }
    Ok(a)
}

fn run(a: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let scen = a
        .scenario
        .clone()
        .unwrap_or_else(|| a.root.join(feeder_model::scenario::DEFAULT_BUILTIN));
    let sc = Scenario::load(&scen)?;
    let cache = feeder_dem::cli::cache_dir(&a.root, &scen);
    if let Some(want) = &a.expect_key {
        let settings = feeder_dem::DemSettings::from_scenario(&sc)?;
        let law = feeder_dem::overburden_law(&sc, &settings)?.map(|l| l.0);
        let key = feeder_dem::run::fill_key_hex(&settings, law.as_ref());
        if &key != want {
            return Err(format!(
                "the DEM settings of {} give fill key {key}, the FMU was built with {want}: \
                 rebuild the FMU and this program from the same sources (feeder fmu build)",
                scen.display()
            )
            .into());
        }
    }
    let t0 = Instant::now();
    let mut load = DemLoad::prepare(&sc, &cache, false)?;
    let t_prep = t0.elapsed().as_secs_f64();
    let setup = DriveSetup {
        params: drivetrain::DriveParams::default(),
        resistance_n: a.resistance_n.ok_or("--resistance-n is required")?,
        load_mass_kg_m: a.load_mass_kg_m.ok_or("--load-mass-kg-m is required")?,
    };
    let mut drive = FmuDrive::new(&a.drive_fmu, &setup)?;
    let opts = MasterOptions {
        macro_step_s: a.macro_step_s,
        t_end_s: a.t_end_s,
        ..MasterOptions::default()
    };
    let t1 = Instant::now();
    let r = cosim::run(&mut drive, &mut load, &opts, None)?;
    let t_run = t1.elapsed().as_secs_f64();
    let mut text = String::from("t_s,i_rms_a,i_rms_cycle_a,v_belt_mps,f_load_n,f_applied_n\n");
    for s in &r.samples {
        text.push_str(&format!(
            "{:?},{:?},{:?},{:?},{:?},{:?}\n",
            s.t_s,
            s.drive.i_rms_a,
            s.drive.i_rms_cycle_a,
            s.drive.v_belt_mps,
            s.f_load_n,
            s.f_applied_n
        ));
    }
    match &a.out {
        Some(p) => std::fs::write(p, text)?,
        None => print!("{text}"),
    }
    eprintln!(
        "feeder-load-dem-master: {} ({} particles, cache {}), prepare {t_prep:.2} s, \
         {} macro steps in {t_run:.2} s wall",
        r.load,
        load.particles(),
        cache.display(),
        r.steps
    );
    Ok(())
}

fn main() -> ExitCode {
    match parse() {
        Err(e) => {
            eprintln!("feeder-load-dem-master: {e}");
            ExitCode::from(2)
        }
        Ok(a) => match run(&a) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("feeder-load-dem-master: {e}");
                ExitCode::FAILURE
            }
        },
    }
}
