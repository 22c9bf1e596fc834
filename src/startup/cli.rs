//! `feeder startup`: options and the command.

use super::*;

/// Default scheme / extrapolation re-exported for the CLI.
pub fn parse_scheme(s: &str) -> std::result::Result<Scheme, String> {
    s.parse()
}

/// `hold` | `linear`.
pub fn parse_extrapolation(s: &str) -> std::result::Result<Extrapolation, String> {
    match s {
        "hold" | "none" => Ok(Extrapolation::Hold),
        "linear" => Ok(Extrapolation::Linear),
        _ => Err(format!("unknown extrapolation {s:?} (hold | linear)")),
    }
}

/// Command-line options of `feeder startup` (parsed by clap in `main.rs`).
#[derive(Debug, Clone, clap::Args)]
pub struct StartupArgs {
    /// Scenario TOML (default: the built-in CV014 after alteration, full hopper).
    pub scenario: Option<PathBuf>,
    /// Belt load: `surrogate` (the DEM-calibrated curve models/load_surrogate.toml, seconds)
    /// or `dem` (the feeder DEM stepped by the master; fill cached in out/dem-<scenario>).
    #[arg(long, default_value = "surrogate", value_parser = |s: &str| s.parse::<Fidelity>())]
    pub fidelity: Fidelity,
    /// Output folder for startup.csv, startup_empty.csv and startup.png.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Drive: `fmu` (FeederDrive.fmu through the Rust fmi crate), `inprocess`
    /// (drivetrain::Drive), or `auto` = fmu, built with `feeder fmu build` if missing or older
    /// than this program, else in process with a warning.
    #[arg(long, default_value = "auto", value_parser = |s: &str| s.parse::<DriveChoice>())]
    pub drive: DriveChoice,
    /// Step the load through its FMU: FeederLoadSurrogate.fmu, or with --fidelity dem
    /// FeederLoadDEM.fmu of the scenario (packaged next to its fill cache).
    #[arg(long)]
    pub load_fmu: bool,
    /// Folder of the .fmu files (default: target/fmu of the workspace).
    #[arg(long)]
    pub fmu_dir: Option<PathBuf>,
    /// Load curve table for `--fidelity surrogate` (default: load_surrogate.toml next to the
    /// scenario, else models/load_surrogate.toml), e.g. models/load_surrogate_site.toml.
    #[arg(long, value_name = "TOML")]
    pub load_curve: Option<PathBuf>,
    /// Do not also run the full hopper on the site-level curve (load_surrogate_site.toml,
    /// the drive check).
    #[arg(long)]
    pub no_site_curve: bool,
    /// Macro (communication) step [s]; default 2 ms (see feeder_cosim::DEFAULT_MACRO_STEP_S).
    #[arg(long, default_value_t = cosim::DEFAULT_MACRO_STEP_S)]
    pub macro_step: f64,
    /// Ordering: gauss-seidel or jacobi.
    #[arg(long, default_value = "gauss-seidel", value_parser = parse_scheme)]
    pub scheme: Scheme,
    /// Force signal to the drive: hold (zero-order) or linear (extrapolated to mid-step).
    #[arg(long, default_value = "hold", value_parser = parse_extrapolation)]
    pub extrapolation: Extrapolation,
    /// Length of the full-hopper run after switch-on [s].
    #[arg(long, default_value_t = 15.0)]
    pub t_end: f64,
    /// Length of the empty-belt run [s].
    #[arg(long, default_value_t = 8.0)]
    pub t_end_empty: f64,
    /// Also run with half the macro step and report the change of inrush peak, time to full
    /// speed and steady currents (< 1 % = converged).
    #[arg(long)]
    pub check_step: bool,
    /// Also run the full hopper with step rejection — a macro step across which the load's
    /// force changes by more than N newtons is undone through both sides' saved states and
    /// repeated as half steps (down to 1/64 of it) — and report the change of the figures
    /// against the fixed macro step.
    #[arg(long, value_name = "N")]
    pub check_rejection: Option<f64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `feeder startup`: run, print the report, write the files.
pub fn cli(a: &StartupArgs) -> std::result::Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let sc = match &a.scenario {
        Some(p) => Scenario::load(p)?,
        None => Scenario::default_builtin()?,
    };
    let opts = StartupOptions {
        fidelity: a.fidelity,
        drive: a.drive,
        load_fmu: a.load_fmu,
        fmu_dir: a.fmu_dir.clone(),
        load_curve: a.load_curve.clone(),
        compare_site_curve: !a.no_site_curve,
        master: MasterOptions {
            macro_step_s: a.macro_step,
            t_end_s: a.t_end,
            scheme: a.scheme,
            extrapolation: a.extrapolation,
            keep_every: 1,
            reject_force_jump_n: None,
        },
        empty_t_end_s: a.t_end_empty,
        check_step: a.check_step,
        check_rejection_n: a.check_rejection,
        progress: !a.quiet,
    };
    let r = run(&sc, &opts)?;
    let mut text = String::new();
    if a.scenario.is_none() {
        text.push_str(&format!(
            "(no SCENARIO given: using the default, {})\n\n",
            sc.file()
        ));
    }
    text.push_str(&table(&r).to_string());
    let files = write_outputs(&a.out, &r)?;
    for f in files {
        text.push_str(&format!("wrote {}\n", f.display()));
    }
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}
