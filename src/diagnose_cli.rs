//! `feeder diagnose` command line: options (clap) and the one function `main.rs` calls.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use drivetrain::DriveParams;

use feeder_model::recording::{Averaging, LoadMode, Recording};

use feeder_diagnose::drive::DriveModel;
use feeder_diagnose::method::{Options, diagnose};
use feeder_diagnose::{generate, output, site};

/// Options of `feeder diagnose`.
#[derive(Debug, Clone, clap::Args)]
pub struct DiagnoseArgs {
    /// Recording CSV (reference-data §7: t_s plus any of i_motor_a, v_line_v, n_motor_rpm, v_belt_mps,
    /// p_kw, f_shear_kn). A sidecar `RECORDING.toml` may give the device and start offset.
    #[arg(required_unless_present_any = ["seed_site", "generate"])]
    pub recording: Option<PathBuf>,
    /// Scenario TOML whose `drive_file` gives the drive (default: models/drive_110kw.toml).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Write the result as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write a PNG: recording, nominal and improved model, windows shaded, residual below.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// The recording is of an empty belt (overrides sidecar and detection).
    #[arg(long, conflicts_with = "loaded")]
    pub empty: bool,
    /// The recording is of a loaded start (full hopper).
    #[arg(long)]
    pub loaded: bool,
    /// Switch-on instant on the recorder clock [s] (default: sidecar, else estimated).
    #[arg(long)]
    pub switch_on_s: Option<f64>,
    /// How a sample was formed: rms | mean | instant (default: sidecar, else rms).
    #[arg(long)]
    pub averaging: Option<String>,
    /// Averaging window of one sample [s] (default: sidecar, else the sample interval).
    #[arg(long)]
    pub window_s: Option<f64>,
    /// Fit single effects only, no pairs.
    #[arg(long)]
    pub no_pairs: bool,
    /// Check the seed's own site figures (Table 16: 132 A / 45 A at 525 V, cos φ 0.85) against
    /// the drive model, from models/recordings/seed_site.toml or the given file.
    #[arg(long, num_args = 0..=1, default_missing_value = "models/recordings/seed_site.toml")]
    pub seed_site: Option<PathBuf>,
    /// Write the concealed test recordings (CSV + sidecar) to this directory and exit.
    #[arg(long, hide = true)]
    pub generate: Option<PathBuf>,
}

/// Load the drive model: the scenario's `drive_file`, or the built-in data sheet.
pub fn load_model(scenario: Option<&Path>) -> Result<DriveModel> {
    let params = match scenario {
        None => DriveParams::from_toml(
            drivetrain::params::BUILTIN_DRIVE_TOML,
            Some(drivetrain::params::BUILTIN_COUPLING_TOML),
        )
        .context("built-in models/drive_110kw.toml")?,
        Some(p) => {
            let sc = feeder_model::scenario::Scenario::load(p)
                .with_context(|| format!("scenario {}", p.display()))?;
            let f = &sc.drive_file;
            let text = std::fs::read_to_string(f)
                .with_context(|| format!("drive file {} (from {})", f.display(), p.display()))?;
            let coupling = coupling_text(&text, f)?;
            DriveParams::from_toml(&text, coupling.as_deref())
                .with_context(|| format!("drive file {}", f.display()))?
        }
    };
    DriveModel::new(params).context("drive model (data-sheet fit)")
}

fn coupling_text(drive_toml: &str, drive_path: &Path) -> Result<Option<String>> {
    let v: toml::Table = toml::from_str(drive_toml)
        .with_context(|| format!("{}: not valid TOML", drive_path.display()))?;
    match v.get("coupling_file").and_then(|x| x.as_str()) {
        None => Ok(None),
        Some(c) => {
            let p = drive_path.parent().unwrap_or(Path::new(".")).join(c);
            Ok(Some(std::fs::read_to_string(&p).with_context(|| {
                format!(
                    "{}: coupling_file `{c}` → {}",
                    drive_path.display(),
                    p.display()
                )
            })?))
        }
    }
}

/// Run `feeder diagnose`.
pub fn run(a: &DiagnoseArgs) -> Result<()> {
    let model = load_model(a.scenario.as_deref())?;
    if let Some(dir) = &a.generate {
        std::fs::create_dir_all(dir).with_context(|| format!("create {}", dir.display()))?;
        for case in generate::cases() {
            let rec = generate::generate(&model, &case).map_err(anyhow::Error::msg)?;
            let csv = dir.join(format!("{}.csv", case.name));
            feeder_model::atomic::write(&csv, rec.to_csv())
                .with_context(|| format!("write {}", csv.display()))?;
            let side = csv.with_extension("toml");
            feeder_model::atomic::write(&side, feeder_model::recording::sidecar_toml(&rec.meta))
                .with_context(|| format!("write {}", side.display()))?;
            println!("wrote {} ({} samples)", csv.display(), rec.len());
        }
        return Ok(());
    }
    if let Some(p) = &a.seed_site {
        let path = if p.as_os_str().is_empty() {
            PathBuf::from("models/recordings/seed_site.toml")
        } else {
            p.clone()
        };
        let figures = site::SiteFigures::read(&path)?;
        let check = site::check(&model, &figures)?;
        print!("{}", site::report(&check));
        if let Some(j) = &a.json {
            feeder_model::atomic::write(j, serde_json::to_string_pretty(&check)?)
                .with_context(|| format!("write {}", j.display()))?;
            println!("wrote {}", j.display());
        }
        if a.recording.is_none() {
            return Ok(());
        }
    }
    let Some(path) = &a.recording else {
        bail!("give a RECORDING.csv")
    };
    let rec = Recording::read(path)?;
    for w in &rec.warnings {
        eprintln!("warning: {w}");
    }
    let averaging = match a.averaging.as_deref() {
        None => None,
        Some("rms") => Some(Averaging::Rms),
        Some("mean") => Some(Averaging::Mean),
        Some("instant") => Some(Averaging::Instant),
        Some(o) => bail!("--averaging: `{o}` is not one of rms, mean, instant"),
    };
    if let Some(w) = a.window_s
        && !(w.is_finite() && w > 0.0)
    {
        bail!("--window-s: {w} must be a positive number of seconds");
    }
    let opts = Options {
        mode: if a.empty {
            Some(LoadMode::Empty)
        } else if a.loaded {
            Some(LoadMode::Loaded)
        } else {
            None
        },
        switch_on_s: a.switch_on_s,
        averaging,
        window_s: a.window_s,
        pairs: !a.no_pairs,
        ..Options::default()
    };
    let d = diagnose(&rec, &model, &opts)?;
    print!("{}", output::report(&d));
    if let Some(j) = &a.json {
        feeder_model::atomic::write(j, serde_json::to_string_pretty(&d)?)
            .with_context(|| format!("write {}", j.display()))?;
        println!("wrote {}", j.display());
    }
    if let Some(p) = &a.plot {
        // written atomically by the plot itself
        output::plot(&d, p)
            .map_err(|e| anyhow::anyhow!("plot: {e}"))
            .with_context(|| format!("write {}", p.display()))?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// The wall-time target of one diagnosis of a 35 s recording at 50 Hz on a 2-core machine.
pub const WALL_TARGET_S: f64 = 60.0;

/// `feeder bench diagnose`: time the diagnosis of built-in cases of the same-model suite
/// (generated, [`generate::cases`]) and of recordings given, against [`WALL_TARGET_S`].
pub fn bench(cases: &[String], recordings: &[PathBuf], out: &mut dyn std::io::Write) -> Result<()> {
    let model = load_model(None)?;
    let mut recs: Vec<(String, Recording)> = Vec::new();
    for name in cases {
        let c = generate::cases()
            .into_iter()
            .find(|c| c.name == *name)
            .with_context(|| {
                format!("no built-in case `{name}` (see feeder diagnose --generate)")
            })?;
        recs.push((
            name.clone(),
            generate::generate(&model, &c).map_err(anyhow::Error::msg)?,
        ));
    }
    for p in recordings {
        recs.push((p.display().to_string(), Recording::read(p)?));
    }
    writeln!(
        out,
        "{:<34} {:>7} {:>8} {:>7} {:>8} {:>7} {:>8}",
        "recording", "samples", "span s", "rate Hz", "runs", "wall s", "/ target"
    )?;
    for (name, rec) in &recs {
        let t0 = std::time::Instant::now();
        let d = diagnose(rec, &model, &Options::default())?;
        let wall = t0.elapsed().as_secs_f64();
        let span = rec.t_s[rec.t_s.len() - 1] - rec.t_s[0];
        // the target is for 35 s at 50 Hz: scale it with the recording's span
        let target = WALL_TARGET_S * (span / 35.0).max(1.0);
        writeln!(
            out,
            "{:<34} {:>7} {:>8.1} {:>7.1} {:>8} {:>7.1} {:>8.2}",
            name,
            rec.len(),
            span,
            1.0 / rec.mean_interval_s(),
            d.simulations,
            wall,
            wall / target
        )?;
    }
    writeln!(
        out,
        "target: {WALL_TARGET_S} s per 35 s of recording at 50 Hz ({} threads)",
        rayon::current_num_threads()
    )?;
    Ok(())
}
