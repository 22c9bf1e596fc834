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

/// Refuses run lengths too short for the steady figures and a step-rejection threshold the
/// master would refuse, before any run.
fn check_options(opts: &StartupOptions) -> Result<()> {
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
    Ok(())
}

/// The drive path: the folder of the FMUs (built when missing or older than this program)
/// when the drive or the load goes through one, and the drive FMU to run (None: the
/// in-process drive). With `--drive auto` and no load FMU, a drive FMU that cannot be had
/// falls back to the in-process drive with a warning.
fn drive_fmus(
    opts: &StartupOptions,
    warnings: &mut Vec<String>,
) -> Result<(Option<PathBuf>, Option<PathBuf>)> {
    let dir = fmu_dir(opts.fmu_dir.as_deref());
    let need_fmus = opts.drive != DriveChoice::InProcess || opts.load_fmu;
    let fmus = if need_fmus {
        match ensure_fmus(&dir, warnings) {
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
    Ok((fmus, drive_fmu))
}

/// Where the belt load of the full-hopper runs comes from: the load curve (or the feeder
/// DEM with its fill cache) of the scenario, in process or through its FMU.
struct LoadSource<'a> {
    /// The scenario run.
    sc: &'a Scenario,
    /// Options of the command.
    opts: &'a StartupOptions,
    /// Folder of the FMUs, when they are in use.
    fmus: Option<PathBuf>,
    /// The load curve table (`--load-curve`, else the scenario's surrogate table).
    curve: Option<PathBuf>,
    /// Whether a missing curve table falls back to the compiled-in copy.
    fallback: bool,
    /// Fill cache of the feeder DEM of the scenario.
    dem_cache: PathBuf,
}

impl<'a> LoadSource<'a> {
    /// The load of scenario `sc` under `opts`, with the FMU folder `fmus`.
    fn new(sc: &'a Scenario, opts: &'a StartupOptions, fmus: Option<PathBuf>) -> Self {
        let (curve, fallback) = match &opts.load_curve {
            Some(p) => (Some(p.clone()), false),
            None => surrogate_path(sc),
        };
        let dem_cache = feeder_dem::cli::default_out_dir(match &sc.origin {
            Origin::File(p) => Some(p.as_path()),
            Origin::Builtin(_) => None,
        });
        LoadSource {
            sc,
            opts,
            fmus,
            curve,
            fallback,
            dem_cache,
        }
    }

    /// The site-level load curve next to the curve in use, run beside it as the drive
    /// check: only with the surrogate, when asked for, present and not the curve in use.
    fn site_curve_path(&self) -> Option<PathBuf> {
        let sp = &self.curve;
        sp.as_ref()
            .and_then(|p| p.parent())
            .map(|d| d.join(SITE_CURVE_FILE))
            .filter(|d| {
                self.opts.compare_site_curve
                    && self.opts.fidelity == Fidelity::Surrogate
                    && d.exists()
                    && sp.as_deref() != Some(d.as_path())
            })
    }

    /// A fresh belt load for one full-hopper run.
    fn make(&self) -> Result<Box<dyn BeltLoad>> {
        let (sc, opts, dem_cache) = (self.sc, self.opts, &self.dem_cache);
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
                dem_cache,
                opts.progress && std::io::stderr().is_terminal(),
            )?)
        } else if opts.load_fmu {
            let d = self.fmus.as_ref().ok_or_else(|| {
                StartupError::Unavailable("FeederLoadSurrogate.fmu not available".into())
            })?;
            Box::new(FmuSurrogateLoad::new(&d.join("FeederLoadSurrogate.fmu"))?)
        } else {
            Box::new(SurrogateLoad::load(self.curve.as_deref(), self.fallback)?)
        })
    }
}

/// Simulated time of all the runs asked for \[s\], the length of the progress bar.
fn simulated_total_s(opts: &StartupOptions, cross_check: bool, site_curve: bool) -> f64 {
    let mut total = opts.master.t_end_s + opts.empty_t_end_s;
    if opts.check_step {
        total *= 2.0;
    }
    if opts.check_rejection_n.is_some() {
        total += opts.master.t_end_s;
    }
    if cross_check {
        total += opts.master.t_end_s;
    }
    if site_curve {
        total += opts.master.t_end_s;
    }
    total
}

/// The master settings at half the macro step.
fn half_step(m: &MasterOptions) -> MasterOptions {
    MasterOptions {
        macro_step_s: m.macro_step_s / 2.0,
        ..*m
    }
}

/// The runs of one `feeder startup`: the drive and the set-ups of both belts they share,
/// the load of the full hopper, and the progress bar over all of them.
struct Runs<'a> {
    /// The drive FMU (None: the in-process drive).
    drive_fmu: Option<&'a Path>,
    /// Drive set-up of the full hopper.
    loaded_setup: &'a DriveSetup,
    /// Drive set-up of the empty belt.
    empty_setup: &'a DriveSetup,
    /// The belt load of the full hopper.
    load: &'a LoadSource<'a>,
    /// Progress over every run.
    bar: Bar,
    /// Rated motor current \[A\].
    i_n: f64,
    /// Nominal belt speed \[m/s\].
    v_nom: f64,
}

impl Runs<'_> {
    /// The full hopper on the scenario's load with the drive in use.
    fn full_hopper(&mut self, label: &str, master: &MasterOptions) -> Result<CoSimRun> {
        let mut load = self.load.make()?;
        run_one(
            label,
            self.drive_fmu,
            self.loaded_setup,
            load.as_mut(),
            master,
            &mut self.bar,
            self.i_n,
            self.v_nom,
        )
    }

    /// The empty belt (no material load) with the drive in use.
    fn empty_belt(&mut self, label: &str, master: &MasterOptions) -> Result<CoSimRun> {
        let mut zero = ConstantLoad { force_n: 0.0 };
        run_one(
            label,
            self.drive_fmu,
            self.empty_setup,
            &mut zero,
            master,
            &mut self.bar,
            self.i_n,
            self.v_nom,
        )
    }

    /// The figures of a run against the rated current and nominal speed.
    fn figures(&self, r: &CoSimRun) -> RunFigures {
        figures(r, self.i_n, self.v_nom)
    }

    /// The full hopper again with the in-process drive: the relative differences of the
    /// steady current and the inrush peak from the FMU run's `loaded_fig`, with a warning
    /// when either exceeds 0.5 % (a stale FMU).
    fn in_process_cross_check(
        &mut self,
        loaded_fig: &RunFigures,
        master: &MasterOptions,
        warnings: &mut Vec<String>,
    ) -> Result<(f64, f64)> {
        let mut load = self.load.make()?;
        let r = run_one(
            "in-process cross-check",
            None,
            self.loaded_setup,
            load.as_mut(),
            master,
            &mut self.bar,
            self.i_n,
            self.v_nom,
        )?;
        let f = self.figures(&r);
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
        Ok((d_i, d_pk))
    }

    /// The full hopper on the site-level load curve `p` (the drive check): the curve's
    /// file and the run's figures.
    fn site_curve(&mut self, p: &Path, master: &MasterOptions) -> Result<(String, RunFigures)> {
        let mut load = SurrogateLoad::load(Some(p), false)?;
        let r = run_one(
            "full hopper, site-level load curve",
            self.drive_fmu,
            self.loaded_setup,
            &mut load,
            master,
            &mut self.bar,
            self.i_n,
            self.v_nom,
        )?;
        Ok((p.display().to_string(), self.figures(&r)))
    }

    /// The full hopper and the empty belt again at half the macro step.
    fn step_check(
        &mut self,
        master: &MasterOptions,
        empty_master: &MasterOptions,
    ) -> Result<StepCheck> {
        let lh = self.full_hopper("full hopper, h/2", &half_step(master))?;
        let eh = self.empty_belt("empty belt, h/2", &half_step(empty_master))?;
        Ok(StepCheck {
            macro_step_s: master.macro_step_s,
            loaded_half: self.figures(&lh),
            empty_half: self.figures(&eh),
        })
    }

    /// The full hopper again with step rejection at force jumps above `jump` \[N\].
    fn rejection_check(&mut self, jump: f64, master: &MasterOptions) -> Result<RejectionCheck> {
        let m = MasterOptions {
            reject_force_jump_n: Some(jump),
            ..*master
        };
        let r = self.full_hopper("full hopper, step rejection", &m)?;
        Ok(RejectionCheck {
            force_jump_n: jump,
            loaded: self.figures(&r),
            sub_steps: r.sub_steps,
            rejected: r.rejected,
            smallest_step_s: r.smallest_step_s,
        })
    }

    /// Clears the progress bar once every run is done.
    fn finish(self) {
        if let Some(b) = &self.bar.bar {
            b.finish_and_clear();
        }
    }
}

/// Runs `feeder startup` on a scenario.
pub fn run(sc: &Scenario, opts: &StartupOptions) -> Result<StartupReport> {
    let wall = Instant::now();
    let mut warnings = Vec::new();
    check_options(opts)?;
    let Setups {
        params_file,
        loaded: loaded_setup,
        empty: empty_setup,
        resistance_source,
    } = setups(sc)?;
    let params = loaded_setup.params.clone();
    let empty_resistance_n = empty_setup.resistance_n;

    let (fmus, drive_fmu) = drive_fmus(opts, &mut warnings)?;
    let load = LoadSource::new(sc, opts, fmus);
    let site_curve_path = load.site_curve_path();
    let cross_check = drive_fmu.is_some() && opts.fidelity == Fidelity::Surrogate;
    let total = simulated_total_s(opts, cross_check, site_curve_path.is_some());
    let mut runs = Runs {
        drive_fmu: drive_fmu.as_deref(),
        loaded_setup: &loaded_setup,
        empty_setup: &empty_setup,
        load: &load,
        bar: Bar::new(opts.progress && std::io::stderr().is_terminal(), total),
        i_n: params.motor.datasheet.rated_current_a,
        v_nom: params.conveyor.nominal_speed_mps,
    };
    let empty_master = MasterOptions {
        t_end_s: opts.empty_t_end_s,
        ..opts.master
    };

    let loaded = runs.full_hopper("full hopper", &opts.master)?;
    let empty = runs.empty_belt("empty belt", &empty_master)?;
    let loaded_fig = runs.figures(&loaded);
    let empty_fig = runs.figures(&empty);
    let fmu_vs_inprocess = if cross_check {
        Some(runs.in_process_cross_check(&loaded_fig, &opts.master, &mut warnings)?)
    } else {
        None
    };
    let site_curve = match &site_curve_path {
        Some(p) => Some(runs.site_curve(p, &opts.master)?),
        None => None,
    };
    let step_check = if opts.check_step {
        Some(runs.step_check(&opts.master, &empty_master)?)
    } else {
        None
    };
    let rejection_check = match opts.check_rejection_n {
        Some(jump) => Some(runs.rejection_check(jump, &opts.master)?),
        None => None,
    };
    runs.finish();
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
