//! The runs: full hopper, empty belt and the site-level curve through the co-simulation
//! master, with the step-halving and step-rejection checks.

use super::*;

/// The surrogate table path of a scenario: `load_surrogate.toml` next to the scenario file,
/// or `models/` of the repository for a built-in (falling back to the compiled-in copy).
pub(super) fn surrogate_path(sc: &Scenario) -> (Option<PathBuf>, bool) {
    match &sc.origin {
        Origin::File(p) => {
            let q = p.parent().unwrap_or(Path::new(".")).join(SURROGATE_FILE);
            (Some(q), true)
        }
        Origin::Builtin(_) => (
            Some(
                fmu::package::default_workspace_root()
                    .join("models")
                    .join(SURROGATE_FILE),
            ),
            true,
        ),
    }
}

/// Stage of the start-up timeline for the progress bar.
pub(super) fn stage(t: f64, s: &cosim::DriveSignals, i_n: f64, v_nom: f64) -> &'static str {
    if t < 1.0 && s.i_rms_cycle_a > 2.0 * i_n {
        "motor switch-on, DOL inrush"
    } else if s.stuck || s.v_belt_mps <= 1e-4 {
        "coupling fills, belt held by the static shear"
    } else if s.v_belt_mps < 0.95 * v_nom {
        "belt broke away, accelerating"
    } else {
        "steady flow"
    }
}

pub(super) struct Bar {
    bar: Option<indicatif::ProgressBar>,
    done_ms: u64,
}

impl Bar {
    fn new(show: bool, total_s: f64) -> Self {
        let bar = show.then(|| {
            let b = indicatif::ProgressBar::new((total_s * 1e3).round() as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{spinner} {bar:30} {pos:>6}/{len} ms simulated  ETA {eta}  {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b
        });
        Bar { bar, done_ms: 0 }
    }
}

/// Runs one co-simulation with the chosen drive and load.
#[allow(clippy::too_many_arguments)]
pub(super) fn run_one(
    label: &str,
    drive_fmu: Option<&Path>,
    setup: &DriveSetup,
    load: &mut dyn BeltLoad,
    master: &MasterOptions,
    bar: &mut Bar,
    i_n: f64,
    v_nom: f64,
) -> Result<CoSimRun> {
    let mut drive: Box<dyn DriveSide> = match drive_fmu {
        Some(p) => Box::new(FmuDrive::new(p, setup)?),
        None => Box::new(InProcessDrive::new(setup)?),
    };
    let base = bar.done_ms;
    let mut count = 0u64;
    let b = bar.bar.clone();
    let mut cb = |t: f64, _t_end: f64, s: &cosim::DriveSignals| {
        count += 1;
        if count % 25 == 0 {
            if let Some(b) = &b {
                b.set_position(base + (t * 1e3) as u64);
                b.set_message(format!("{label}: {}", stage(t, s, i_n, v_nom)));
            }
        }
    };
    let run = cosim::run(drive.as_mut(), load, master, Some(&mut cb))?;
    bar.done_ms = base + (master.t_end_s * 1e3).round() as u64;
    if let Some(b) = &bar.bar {
        b.set_position(bar.done_ms);
    }
    Ok(run)
}

/// Runs `feeder startup` on a scenario.
pub fn run(sc: &Scenario, opts: &StartupOptions) -> Result<StartupReport> {
    let wall = Instant::now();
    let mut warnings = Vec::new();
    if !(opts.empty_t_end_s.is_finite() && opts.empty_t_end_s > 2.0) {
        return Err(StartupError::CoSim(CoSimError::Option(format!(
            "empty-belt run length must be > 2 s, got {}",
            opts.empty_t_end_s
        ))));
    }
    if opts.master.t_end_s <= 2.0 {
        return Err(StartupError::CoSim(CoSimError::Option(format!(
            "--t-end must be > 2 s (the steady figures are the mean of the last 2 s), got {}",
            opts.master.t_end_s
        ))));
    }
    // the step-rejection run comes last: refuse a bad threshold before the others run
    if let Some(jump) = opts.check_rejection_n {
        MasterOptions {
            reject_force_jump_n: Some(jump),
            ..opts.master
        }
        .validate()?;
    }
    let Setups {
        params_file,
        loaded: loaded_setup,
        empty: empty_setup,
        resistance_source,
    } = setups(sc)?;
    let params = loaded_setup.params.clone();
    let i_n = params.motor.datasheet.rated_current_a;
    let v_nom = params.conveyor.nominal_speed_mps;
    let empty_resistance_n = empty_setup.resistance_n;

    // drive path
    let dir = fmu_dir(opts.fmu_dir.as_deref());
    let need_fmus = opts.drive != DriveChoice::InProcess || opts.load_fmu;
    let fmus = if need_fmus {
        match ensure_fmus(&dir, &mut warnings) {
            Ok(d) => Some(d),
            Err(e) if opts.drive == DriveChoice::Auto && !opts.load_fmu => {
                warnings.push(format!(
                    "FeederDrive.fmu not available ({e}): using the in-process drive \
                     (drivetrain::Drive, the same model the FMU wraps)"
                ));
                None
            }
            Err(e) => return Err(e),
        }
    } else {
        None
    };
    let drive_fmu = match (opts.drive, &fmus) {
        (DriveChoice::InProcess, _) => None,
        (_, Some(d)) => Some(d.join("FeederDrive.fmu")),
        (_, None) => None,
    };
    let (sp, fallback) = match &opts.load_curve {
        Some(p) => (Some(p.clone()), false),
        None => surrogate_path(sc),
    };
    let site_curve_path = sp
        .as_ref()
        .and_then(|p| p.parent())
        .map(|d| d.join(SITE_CURVE_FILE))
        .filter(|d| {
            opts.compare_site_curve
                && opts.fidelity == Fidelity::Surrogate
                && d.exists()
                && sp.as_deref() != Some(d.as_path())
        });
    let dem_cache = feeder_dem::cli::default_out_dir(match &sc.origin {
        Origin::File(p) => Some(p.as_path()),
        Origin::Builtin(_) => None,
    });
    let make_load = |fmus: &Option<PathBuf>| -> Result<Box<dyn BeltLoad>> {
        Ok(if opts.fidelity == Fidelity::Dem && opts.load_fmu {
            // FeederLoadDEM.fmu of this scenario, packaged next to its fill cache (the fill
            // comes from that cache, so this costs seconds once the fill exists)
            let root = fmu::package::default_workspace_root();
            let out = dem_cache.join("fmu");
            eprintln!(
                "feeder DEM through FeederLoadDEM.fmu: packaging it into {} (fill from the cache {}, computed once if missing)…",
                out.display(),
                dem_cache.display()
            );
            let scen = match &sc.origin {
                Origin::File(p) => Some(p.as_path()),
                Origin::Builtin(_) => None,
            };
            let p = fmu::package::build_dem(&root, Some(&out), scen).map_err(|e| {
                StartupError::Unavailable(format!("building FeederLoadDEM.fmu failed: {e}"))
            })?;
            Box::new(FmuSurrogateLoad::new(&p)?)
        } else if opts.fidelity == Fidelity::Dem {
            eprintln!(
                "feeder DEM: restoring or computing the filled hopper (cache {})…",
                dem_cache.display()
            );
            Box::new(cosim::DemLoad::prepare(
                sc,
                &dem_cache,
                opts.progress && std::io::stderr().is_terminal(),
            )?)
        } else if opts.load_fmu {
            let d = fmus.as_ref().ok_or_else(|| {
                StartupError::Unavailable("FeederLoadSurrogate.fmu not available".into())
            })?;
            Box::new(FmuSurrogateLoad::new(&d.join("FeederLoadSurrogate.fmu"))?)
        } else {
            Box::new(SurrogateLoad::load(sp.as_deref(), fallback)?)
        })
    };
    let empty_master = MasterOptions {
        t_end_s: opts.empty_t_end_s,
        ..opts.master
    };
    let half = |m: &MasterOptions| MasterOptions {
        macro_step_s: m.macro_step_s / 2.0,
        ..*m
    };
    let mut total = opts.master.t_end_s + opts.empty_t_end_s;
    if opts.check_step {
        total *= 2.0;
    }
    if opts.check_rejection_n.is_some() {
        total += opts.master.t_end_s;
    }
    if drive_fmu.is_some() && opts.fidelity == Fidelity::Surrogate {
        total += opts.master.t_end_s;
    }
    if site_curve_path.is_some() {
        total += opts.master.t_end_s;
    }

    let mut bar = Bar::new(opts.progress && std::io::stderr().is_terminal(), total);

    let mut load = make_load(&fmus)?;
    let loaded = run_one(
        "full hopper",
        drive_fmu.as_deref(),
        &loaded_setup,
        load.as_mut(),
        &opts.master,
        &mut bar,
        i_n,
        v_nom,
    )?;
    let mut zero = ConstantLoad { force_n: 0.0 };
    let empty = run_one(
        "empty belt",
        drive_fmu.as_deref(),
        &empty_setup,
        &mut zero,
        &empty_master,
        &mut bar,
        i_n,
        v_nom,
    )?;
    let loaded_fig = figures(&loaded, i_n, v_nom);
    let empty_fig = figures(&empty, i_n, v_nom);

    let fmu_vs_inprocess = if drive_fmu.is_some() && opts.fidelity == Fidelity::Surrogate {
        let mut load = make_load(&fmus)?;
        let r = run_one(
            "in-process cross-check",
            None,
            &loaded_setup,
            load.as_mut(),
            &opts.master,
            &mut bar,
            i_n,
            v_nom,
        )?;
        let f = figures(&r, i_n, v_nom);
        let d_i = (loaded_fig.current_a / f.current_a - 1.0).abs();
        let d_pk = (loaded_fig.inrush_peak_rms_a / f.inrush_peak_rms_a - 1.0).abs();
        if d_i.max(d_pk) > 0.005 {
            warnings.push(format!(
                "FeederDrive.fmu and the in-process drive differ by {:.2} % (steady current) / \
                 {:.2} % (inrush): the FMU may be stale or built from other data — run `feeder \
                 fmu build`",
                100.0 * d_i,
                100.0 * d_pk
            ));
        }
        Some((d_i, d_pk))
    } else {
        None
    };

    let site_curve = match &site_curve_path {
        Some(p) => {
            let mut load = SurrogateLoad::load(Some(p), false)?;
            let r = run_one(
                "full hopper, site-level load curve",
                drive_fmu.as_deref(),
                &loaded_setup,
                &mut load,
                &opts.master,
                &mut bar,
                i_n,
                v_nom,
            )?;
            Some((p.display().to_string(), figures(&r, i_n, v_nom)))
        }
        None => None,
    };

    let step_check = if opts.check_step {
        let mut load = make_load(&fmus)?;
        let lh = run_one(
            "full hopper, h/2",
            drive_fmu.as_deref(),
            &loaded_setup,
            load.as_mut(),
            &half(&opts.master),
            &mut bar,
            i_n,
            v_nom,
        )?;
        let mut zero = ConstantLoad { force_n: 0.0 };
        let eh = run_one(
            "empty belt, h/2",
            drive_fmu.as_deref(),
            &empty_setup,
            &mut zero,
            &half(&empty_master),
            &mut bar,
            i_n,
            v_nom,
        )?;
        Some(StepCheck {
            macro_step_s: opts.master.macro_step_s,
            loaded_half: figures(&lh, i_n, v_nom),
            empty_half: figures(&eh, i_n, v_nom),
        })
    } else {
        None
    };
    let rejection_check = match opts.check_rejection_n {
        Some(jump) => {
            let mut load = make_load(&fmus)?;
            let m = MasterOptions {
                reject_force_jump_n: Some(jump),
                ..opts.master
            };
            let r = run_one(
                "full hopper, step rejection",
                drive_fmu.as_deref(),
                &loaded_setup,
                load.as_mut(),
                &m,
                &mut bar,
                i_n,
                v_nom,
            )?;
            Some(RejectionCheck {
                force_jump_n: jump,
                loaded: figures(&r, i_n, v_nom),
                sub_steps: r.sub_steps,
                rejected: r.rejected,
                smallest_step_s: r.smallest_step_s,
            })
        }
        None => None,
    };
    if let Some(b) = &bar.bar {
        b.finish_and_clear();
    }
    let consistency = consistency(&params);
    Ok(StartupReport {
        scenario_file: sc.file(),
        params_file,
        params,
        resistance_n: loaded_setup.resistance_n,
        resistance_source,
        empty_resistance_n,
        loaded,
        empty,
        loaded_fig,
        empty_fig,
        fmu_vs_inprocess,
        step_check,
        rejection_check,
        site_curve,
        consistency,
        warnings,
        wall_s: wall.elapsed().as_secs_f64(),
        fidelity: opts.fidelity,
    })
}
