//! `feeder calibrate`: the options, the earlier runs it reuses, the matched quantity and the
//! command itself (calibration, capacities, load surrogate).

use super::*;

/// One line of the blind-capacity table.
pub(super) struct CapacityLine {
    /// Case name.
    name: String,
    /// Site capacity \[t/h\].
    site_tph: Option<f64>,
    /// reference-data §5 plug-flow estimate \[t/h\].
    plug_tph: Option<f64>,
    /// Skirt channel full at belt speed \[t/h\].
    channel_tph: f64,
    /// Side height at the gate \[m\].
    side_m: f64,
    /// The start-up run (capacity, stream past the gate).
    run: RunSummary,
}

/// Options of `feeder calibrate`.
#[derive(Debug, Clone, Default)]
pub struct CalibrateArgs {
    /// Scenario TOML (None: the built-in CV014 after alteration).
    pub scenario: Option<PathBuf>,
    /// Output folder (default out/calibrate).
    pub out_dir: Option<PathBuf>,
    /// Most new search runs; 0: re-fit the earlier runs (none: the calibration file's
    /// friction as it is).
    pub max_runs: usize,
    /// Skip the three blind capacity predictions.
    pub skip_capacities: bool,
    /// Also replace models/load_surrogate.toml with the DEM-calibrated curve.
    pub write_surrogate: bool,
    /// The force matched to the site shear (None: the scenario's `[dem] calibration_match`,
    /// else the plateau).
    pub matched: Option<Matched>,
    /// Friction scale s of the first new run (None: s* of the pooled earlier runs, or 1 =
    /// the scenario's base friction without them).
    pub start_scale: Option<f64>,
    /// More calibration files whose runs are merged (besides the calibration file itself).
    pub merge: Vec<PathBuf>,
    /// Fresh start: pool no earlier run; the file written holds only the new runs (the old
    /// file is copied to OUT/dem_calibration.before-no-merge.toml).
    pub no_merge: bool,
    /// Also pool runs without a settings fingerprint (older files) — the user vouches they
    /// were made with the current settings; they must still lie on the friction path.
    pub merge_unfingerprinted: bool,
    /// Replicate runs at the fitted s* after the search ([`SearchOptions::replicates`]).
    pub replicates: usize,
    /// Fit the particle density together with the friction scale: each run's ρp is
    /// ρ_site / φ̂(s) ([`stream_matched_density`]), so that the stream past the gate has the
    /// site's bulk density (`outlet.bulk_density_kg_m3`) while s matches the shear; the runs
    /// get their own fingerprint ([`Fingerprint::with_stream_matching`]).
    pub match_stream_density: bool,
    /// Steady running of each blind capacity prediction after the ramp \[s\] (None:
    /// [`PREDICTION_STEADY_S`]).
    pub prediction_steady_s: Option<f64>,
}

/// Steady running of a blind capacity prediction after its ramp \[s\]: its gate flow is
/// measured over the last 4 s ([`crate::run::steady_window`]), after the ≈ 4 s in which the
/// stream past the gate densifies (the shipped scenarios' own 4 s measure from 1 s after the
/// ramp, inside that transient).
pub const PREDICTION_STEADY_S: f64 = 8.0;

/// The merged earlier runs, the seeds of the fills already made with the current settings,
/// and the settings of every fingerprint named.
pub type EarlierRuns = (
    Merged,
    BTreeSet<String>,
    BTreeMap<String, BTreeMap<String, String>>,
);

/// The earlier runs of a calibration: read from the calibration file (unless `no_merge`)
/// and every `merge` file, merged by [`merge_runs`]; with the seeds of every fill in them
/// made with the current (or no recorded) settings, which a new run must not repeat, and
/// the settings of every fingerprint named. `made_by`: this invocation.
pub fn earlier_runs(
    a: &CalibrateArgs,
    matched: Matched,
    setup: &CalSetup,
    made_by: &str,
) -> Result<EarlierRuns, FeederDemError> {
    if a.no_merge && !a.merge.is_empty() {
        return Err(FeederDemError::Invalid(
            "--no-merge and --merge FILE contradict each other: --no-merge pools no earlier run"
                .into(),
        ));
    }
    if a.no_merge && a.merge_unfingerprinted {
        return Err(FeederDemError::Invalid(
            "--no-merge and --merge-unfingerprinted contradict each other: --no-merge pools no earlier run"
                .into(),
        ));
    }
    let mut sources = vec![];
    let same = |p: &Path| std::fs::canonicalize(p).ok() == std::fs::canonicalize(&setup.file).ok();
    if !a.no_merge && setup.file.exists() {
        sources.push(read_runs(&setup.file, &setup.path.base, true)?);
    }
    for f in &a.merge {
        if !f.exists() {
            return Err(FeederDemError::Invalid(format!(
                "--merge {}: no such file",
                f.display()
            )));
        }
        if same(f) && setup.file.exists() {
            continue; // the calibration file itself is read above
        }
        sources.push(read_runs(f, &setup.path.base, false)?);
    }
    let merged = merge_runs(
        &sources,
        &setup.fingerprint,
        &setup.path,
        a.merge_unfingerprinted.then_some(made_by),
        matched,
    );
    let used = sources
        .iter()
        .flat_map(|s| &s.records)
        .filter(|r| {
            r.fingerprint
                .as_ref()
                .is_none_or(|h| *h == setup.fingerprint.hash)
        })
        .map(|r| r.fill_seed.clone())
        .collect();
    let mut fps: BTreeMap<String, BTreeMap<String, String>> =
        sources.into_iter().flat_map(|s| s.fingerprints).collect();
    fps.insert(
        setup.fingerprint.hash.clone(),
        setup.fingerprint.fields.clone(),
    );
    Ok((merged, used, fps))
}

/// The report lines of the skipped runs: runs of one file skipped for the same reason share
/// a line that lists their scales (a file of another model's runs prints one line, not one
/// per run).
pub(super) fn skipped_lines(skipped: &[(String, RunRecord)]) -> Vec<String> {
    let mut groups: Vec<(&str, &str, Vec<f64>)> = vec![];
    for (file, r) in skipped {
        match groups
            .iter_mut()
            .find(|g| g.0 == file.as_str() && g.1 == r.skipped_because.as_str())
        {
            Some(g) => g.2.push(r.scale),
            None => groups.push((file.as_str(), r.skipped_because.as_str(), vec![r.scale])),
        }
    }
    groups
        .into_iter()
        .map(|(file, why, s)| {
            let scales = s
                .iter()
                .map(|x| format!("{x:.4}"))
                .collect::<Vec<_>>()
                .join(", ");
            match s.len() {
                1 => format!("skipped s {scales} ({file}): {why}"),
                n => format!("skipped {n} runs, s {scales} ({file}): {why}"),
            }
        })
        .collect()
}

/// The force matched: `--match` when given, else the scenario's `[dem] calibration_match`,
/// else the plateau; with where it came from, for the report.
pub fn matched_quantity(
    given: Option<Matched>,
    s: &Scenario,
) -> Result<(Matched, &'static str), FeederDemError> {
    if let Some(m) = given {
        return Ok((m, ""));
    }
    let stated = match &s.dem {
        Some(d) => d.calibration_match().map_err(|e| {
            FeederDemError::Invalid(format!("{} = {}: {}", e.key, e.value, e.reason))
        })?,
        None => None,
    };
    Ok(match stated {
        Some(m) => (m, " (`[dem] calibration_match` of the scenario)"),
        None => (Matched::Plateau, ""),
    })
}

/// The steady running of each blind capacity prediction \[s\] (`--prediction-steady`, else
/// [`PREDICTION_STEADY_S`]), refused unless a positive number of seconds.
fn checked_prediction_steady_s(a: &CalibrateArgs) -> Result<f64, FeederDemError> {
    let prediction_steady_s = a.prediction_steady_s.unwrap_or(PREDICTION_STEADY_S);
    if !(prediction_steady_s.is_finite() && prediction_steady_s > 0.0) {
        return Err(FeederDemError::Invalid(format!(
            "--prediction-steady {prediction_steady_s}: the steady running of a capacity prediction must be a positive number of seconds"
        )));
    }
    Ok(prediction_steady_s)
}

/// Prints what is calibrated to what: the scenario and the site shear, the force matched
/// (refused for `--match target-load` without an outlet servo) and, with
/// `--match-stream-density`, the site's stream density.
fn write_intro(
    out: &mut dyn std::io::Write,
    s: &Scenario,
    matched: Matched,
    matched_from: &str,
    setup: &CalSetup,
) -> Result<(), FeederDemError> {
    let _ = writeln!(
        out,
        "calibrating {} to the site shear force {TARGET_SHEAR_KN} kN ± 2 % (reference-data §4)",
        s.meta.name
    );
    if matched == Matched::TargetLoad && !setup.settings.overburden_at_outlet {
        return Err(FeederDemError::Invalid(format!(
            "--match target-load: {} has no outlet servo (`[dem] overburden_at = \"outlet\"`), so no target load to match at",
            s.meta.name
        )));
    }
    let _ = writeln!(out, "matched quantity: {}{matched_from}", matched.text());
    if setup.match_stream_density {
        let _ = writeln!(
            out,
            "--match-stream-density: and the stream's bulk density past the gate to the site's {:.0} kg/m³ ± 2 % (seed 9.1/9.4), each run at ρp = {:.0} / φ̂(s) (φ = ρ_stream / ρp of the runs so far)",
            setup.site_density_kg_m3, setup.site_density_kg_m3
        );
    }
    Ok(())
}

/// Prints the earlier runs: each pooled run with its force, and the skipped ones grouped
/// by file and reason (`--no-merge`: that none is pooled).
fn write_earlier_runs(
    out: &mut dyn std::io::Write,
    no_merge: bool,
    matched: Matched,
    merged: &Merged,
) {
    if no_merge {
        let _ = writeln!(out, "--no-merge: no earlier run pooled");
        return;
    }
    let _ = writeln!(
        out,
        "earlier runs: {} merged, {} skipped",
        merged.pooled.len(),
        merged.skipped.len()
    );
    for r in &merged.pooled {
        // the matched force beside the plateau when they differ (--match peak / target-load)
        let also = match (matched, r.point(matched)) {
            (Matched::Plateau, _) | (_, None) => String::new(),
            (m, Some((_, f, se))) => format!(", {} {f:.2} ± {se:.2} kN", m.short()),
        };
        let _ = writeln!(
            out,
            "  merged  s {:.4}: {:.2} ± {:.2} kN{also} (fill {}; {})",
            r.scale, r.shear_kn, r.shear_se_kn, r.fill_seed, r.made_by
        );
    }
    for line in skipped_lines(&merged.skipped) {
        let _ = writeln!(out, "  {line}");
    }
}

/// The friction search of the scenario (its runs in `dir`/cv014), pooled with the earlier
/// runs `prior`; every new run is saved to `dir`/calibration_runs.toml as soon as it is done.
fn search(
    setup: &CalSetup,
    dir: &Path,
    opts: &SearchOptions,
    prior: &[RunRecord],
    used: &BTreeSet<String>,
    made_by: &str,
    out: &mut dyn std::io::Write,
) -> Result<Calibration, FeederDemError> {
    // every new run is saved as soon as it is done, so that a failure later in the search
    // loses none: `--max-runs 0 --merge OUT/calibration_runs.toml` pools them
    let partial = dir.join("calibration_runs.toml");
    let mut done: Vec<RunRecord> = vec![];
    let mut save = |r: &CalRun| {
        done.push(record_of(r, &setup.fingerprint.hash, made_by));
        let f = CalibrationFile {
            mu_s_coal_coal: round4(r.friction.mu_s_coal_coal),
            mu_s_coal_steel: round4(r.friction.mu_s_coal_steel),
            mu_s_coal_rubber: round4(r.friction.mu_s_coal_rubber),
            mu_r: round4(r.friction.mu_r),
            note: format!(
                "the new runs of `{made_by}` so far (μ above: its last run, not a fit); pool them with `feeder calibrate --max-runs 0 --merge {}`",
                partial.display()
            ),
            run: done.clone(),
            fingerprints: [(
                setup.fingerprint.hash.clone(),
                setup.fingerprint.fields.clone(),
            )]
            .into(),
            ..Default::default()
        };
        if let Ok(t) = toml::to_string(&f) {
            let _ = feeder_model::atomic::write(&partial, t);
        }
    };
    calibrate(setup, &dir.join("cv014"), opts, prior, used, &mut save, out)
}

/// The scenario note of the calibration file: the coal stiffness, the particle model and
/// where the overburden acts.
fn calibration_note(st: &DemSettings) -> String {
    format!(
        "coal G {:.0e} Pa, {}, overburden at the {}",
        st.coal_shear_modulus_pa,
        particle_model_text(st),
        overburden_text(st)
    )
}

/// Prints the fit: the friction, s* and the matched force against the site's, the response
/// line and, with `--match-stream-density`, the fitted particle density.
fn write_fit(out: &mut dyn std::io::Write, c: &Calibration, match_stream_density: bool) {
    let _ = writeln!(
        out,
        "fitted: μs coal-coal {:.4}, coal-steel {:.4}, coal-rubber {:.4}, μr {:.4} (s = {:.4}{}) -> {} {:.2} ± {:.2} kN vs site {TARGET_SHEAR_KN} kN ({}); {}",
        c.friction.mu_s_coal_coal,
        c.friction.mu_s_coal_steel,
        c.friction.mu_s_coal_rubber,
        c.friction.mu_r,
        c.scale,
        if c.scale_se.is_finite() {
            format!(" ± {:.4}", c.scale_se)
        } else {
            String::new()
        },
        if c.scale_se.is_finite() {
            "line at s*"
        } else if c.shear_kn.is_finite() {
            "nearest run"
        } else {
            "the calibration file's friction, no run:"
        },
        c.shear_kn,
        c.shear_se_kn,
        if c.within_tolerance {
            "within ± 2 %"
        } else {
            "NOT within ± 2 %"
        },
        if c.slope_kn_per_scale.is_finite() {
            format!("dF/ds (secant) {:.1} kN", c.slope_kn_per_scale)
        } else {
            "no dF/ds (one run: no secant)".into()
        }
    );
    let _ = writeln!(out, "{}", response_text(c.response.as_ref()));
    if let (Some(rho), Some(m)) = (c.particle_density_kg_m3, c.stream_match) {
        let _ = writeln!(out, "fitted: {}", stream_match_text(rho, &m));
    } else if match_stream_density {
        let _ = writeln!(
            out,
            "--match-stream-density: no run recorded its stream density, no ρp fitted"
        );
    }
}

/// Re-tabulates models/load_surrogate.toml from the last CV014 start-up of `feeder
/// calibrate` in `dir`/cv014, at the fitted friction (`--no-capacities --write-surrogate`).
fn retabulate_surrogate(
    dir: &Path,
    c: &Calibration,
    out: &mut dyn std::io::Write,
) -> Result<(), FeederDemError> {
    let sc = Scenario::builtin(feeder_model::scenario::DEFAULT_BUILTIN)?;
    let mut st = DemSettings::from_scenario(&sc)?;
    st.friction = as_stored(&c.friction);
    let csv = dir.join("cv014").join("feeder_dem.csv");
    let rows = crate::output::read_csv(&csv)?;
    // the run's own steady time (a prediction runs PREDICTION_STEADY_S, not the
    // scenario's), so the curve's source states what was run
    if let Some(last) = rows.last() {
        st.steady_time_s = (last.s.t_s - st.fill_time_s - st.ramp_time_s).max(0.0);
    }
    let sur = crate::surrogate::tabulate(&rows, st.belt_speed_m_s, st.ramp_time_s);
    let steady = std::fs::read(dir.join("cv014").join("summary.json"))
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .and_then(|v| v["shear_steady_kn"].as_f64())
        .unwrap_or(sur.dynamic_shear_kn);
    let src = surrogate_source(&st, &st.friction, &csv, steady);
    let m = crate::scenario_relative(&sc, "load_surrogate.toml");
    crate::surrogate::write(&m, &sur, &src)?;
    let _ = writeln!(
        out,
        "wrote {} from {} (steady {:.2} kN, breakaway × {:.3})",
        m.display(),
        csv.display(),
        sur.dynamic_shear_kn,
        sur.breakaway_factor
    );
    Ok(())
}

/// The blind capacity predictions: every built-in case at the calibrated friction (as the
/// file stores it) and particle model of the calibrated scenario, no re-tuning.
struct Predictions<'a> {
    /// The calibrated scenario's `[dem]` table, carried to every feeder.
    calibrated: DemTable,
    /// The friction as the calibration file stores it.
    friction: Friction,
    /// The fitted particle density (`--match-stream-density`).
    particle_density_kg_m3: Option<f64>,
    /// Output folder: one sub-folder per case.
    dir: &'a Path,
    /// Steady running of each prediction after its ramp \[s\].
    steady_s: f64,
    /// Also replace models/load_surrogate.toml with the CV014 prediction's curve.
    write_surrogate: bool,
}

impl Predictions<'_> {
    /// Runs the start-up of built-in case `b` and prints its summary; for CV014 also writes
    /// the DEM-calibrated load curve. Returns the case's line of the capacity table.
    fn run_case(
        &self,
        b: &feeder_model::scenario::Builtin,
        out: &mut dyn std::io::Write,
    ) -> Result<CapacityLine, FeederDemError> {
        let mut sc = Scenario::builtin(b.file)?;
        let (d, carried) = prediction_dem(
            &self.calibrated,
            &self.friction,
            self.particle_density_kg_m3,
            &sc.dem.clone().unwrap_or_default(),
        );
        for k in &carried {
            let _ = writeln!(out, "  {}: [dem] {k} (carried)", b.file);
        }
        sc.dem = Some(d);
        let stem = std::path::Path::new(b.file)
            .file_stem()
            .map(|x| x.to_string_lossy().to_string())
            .unwrap_or_default();
        let opts = RunOptions {
            out_dir: self.dir.join(&stem),
            use_cache: true,
            progress: false,
            write_vtk: false,
            steady_time_s: Some(self.steady_s),
        };
        let (r, rows) = run::run_startup_rows(&sc, &opts)?;
        let _ = print_summary(&sc, &r, out);
        if b.file == feeder_model::scenario::DEFAULT_BUILTIN {
            self.write_load_curve(&sc, &rows, &r, &opts.out_dir, out)?;
        }
        Ok(CapacityLine {
            name: sc.meta.name.clone(),
            site_tph: sc.outlet.measured_capacity_kg_s.map(|q| q * 3.6),
            plug_tph: sc.seed.capacity_estimate_tph,
            channel_tph: feeder_model::calc::skirt_channel_capacity(&sc.outlet) * 3.6,
            side_m: sc.outlet.side_height_m,
            run: r,
        })
    }

    /// Tabulates the load curve of the CV014 prediction (`rows`, run in `run_dir`) to
    /// OUT/load_surrogate_dem.toml, and with `--write-surrogate` to
    /// models/load_surrogate.toml.
    fn write_load_curve(
        &self,
        sc: &Scenario,
        rows: &[Row],
        r: &RunSummary,
        run_dir: &Path,
        out: &mut dyn std::io::Write,
    ) -> Result<(), FeederDemError> {
        let mut st = DemSettings::from_scenario(sc)?;
        st.steady_time_s = self.steady_s;
        let sur = crate::surrogate::tabulate(rows, st.belt_speed_m_s, st.ramp_time_s);
        let src = surrogate_source(
            &st,
            &self.friction,
            &run_dir.join("feeder_dem.csv"),
            r.shear_steady_kn,
        );
        let p = self.dir.join("load_surrogate_dem.toml");
        crate::surrogate::write(&p, &sur, &src)?;
        let _ = writeln!(
            out,
            "wrote {} (steady {:.2} kN, breakaway × {:.3})",
            p.display(),
            sur.dynamic_shear_kn,
            sur.breakaway_factor
        );
        if self.write_surrogate {
            let m = crate::scenario_relative(sc, "load_surrogate.toml");
            crate::surrogate::write(&m, &sur, &src)?;
            let _ = writeln!(out, "wrote {}", m.display());
        }
        Ok(())
    }
}

/// Prints the blind-capacity table: each case's DEM capacity over its steady window beside
/// the site's, the plug-flow estimate and the full skirt channel, and the bed height past
/// the gate as a share of the side height.
fn write_capacity_table(
    out: &mut dyn std::io::Write,
    table: &[CapacityLine],
    prediction_steady_s: f64,
) {
    let _ = writeln!(
        out,
        "\n{:<30} {:>8} {:>10} {:>6} {:>10} {:>10} {:>8} {:>12} {:>8} {:>12} {:>8} {:>10}",
        "case",
        "ρp kg/m³",
        "window s",
        "DEM t/h",
        "± SE",
        "site t/h",
        "diff",
        "plug t/h",
        "diff",
        "channel t/h",
        "diff",
        "bed/side"
    );
    for l in table {
        let d = |x: Option<f64>, y: Option<f64>| match (x, y) {
            (Some(a), Some(b)) => format!("{:+.1} %", 100.0 * (a - b) / b),
            _ => "-".into(),
        };
        let q = l.run.capacity_tph;
        // the DEM bed past the gate as a share of the side height
        let bed = l.run.gate_stream_steady.bed_height_m / l.side_m;
        let fb = &l.run.capacity_blocks;
        let _ = writeln!(
            out,
            "{:<30} {:>8.1} {:>10} {q:>10.0} {:>6.0} {:>10} {:>8} {:>12} {:>8} {:>12.0} {:>8} {:>10}",
            l.name,
            l.run.coal_density_kg_m3,
            format!(
                "{:.0}–{:.0}{}",
                l.run.steady_window_s.0,
                l.run.steady_window_s.1,
                if fb.steady() { "" } else { " (!)" }
            ),
            fb.se_tph,
            l.site_tph.map(|x| format!("{x:.0}")).unwrap_or("-".into()),
            d(Some(q), l.site_tph),
            l.plug_tph.map(|x| format!("{x:.0}")).unwrap_or("-".into()),
            d(l.plug_tph, l.site_tph),
            l.channel_tph,
            d(Some(l.channel_tph), l.site_tph),
            format!("{:.0} %", 100.0 * bed),
        );
    }
    let _ = writeln!(
        out,
        "DEM t/h: the gate flow over the window (each run: its ramp, then {prediction_steady_s:.0} s steady), ± the SE of its 1-s blocks; (!): the blocks trend at 95 % (not steady)"
    );
}

/// The blind capacity predictions of the three built-in cases at the fitted friction (and
/// particle density), printed as they run and then as the table.
fn predict_capacities(
    a: &CalibrateArgs,
    s: &Scenario,
    c: &Calibration,
    dir: &Path,
    prediction_steady_s: f64,
    out: &mut dyn std::io::Write,
) -> Result<(), FeederDemError> {
    let _ = writeln!(
        out,
        "\nblind capacity predictions (calibrated friction{}, the particle model of {} carried to every feeder, no re-tuning):",
        match c.particle_density_kg_m3 {
            Some(r) => format!(" and calibrated ρp {r:.1} kg/m³ (stream-matched)"),
            None => String::new(),
        },
        s.file()
    );
    let p = Predictions {
        calibrated: s.dem.clone().unwrap_or_default(),
        // at the friction the file ships, so `feeder dem` on a built-in reruns its prediction
        friction: as_stored(&c.friction),
        particle_density_kg_m3: c.particle_density_kg_m3,
        dir,
        steady_s: prediction_steady_s,
        write_surrogate: a.write_surrogate,
    };
    let mut table: Vec<CapacityLine> = vec![];
    for b in &feeder_model::scenario::BUILTINS {
        table.push(p.run_case(b, out)?);
    }
    write_capacity_table(out, &table, prediction_steady_s);
    Ok(())
}

/// `feeder calibrate [SCENARIO]`: calibration on CV014 (or the given scenario), pooled with
/// the earlier runs, the calibration file, then the blind capacity predictions of the three
/// built-in cases.
pub fn cli(a: &CalibrateArgs, out: &mut dyn std::io::Write) -> Result<(), FeederDemError> {
    // checked before any run, so a bad value costs no calibration time
    let prediction_steady_s = checked_prediction_steady_s(a)?;
    let s = crate::cli::load_scenario(a.scenario.as_deref())?;
    let (matched, matched_from) = matched_quantity(a.matched, &s)?;
    let setup = CalSetup::with_mode(&s, a.match_stream_density)?;
    let made_by = format!(
        "{} UTC: feeder {}",
        now_utc(),
        std::env::args().skip(1).collect::<Vec<_>>().join(" ")
    );
    let (merged, used, fingerprints) = earlier_runs(a, matched, &setup, &made_by)?;
    let dir = a
        .out_dir
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/calibrate"));
    std::fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
    write_intro(out, &s, matched, matched_from, &setup)?;
    write_earlier_runs(out, a.no_merge, matched, &merged);
    let opts = SearchOptions {
        max_runs: a.max_runs,
        matched,
        start_scale: a.start_scale,
        replicates: a.replicates,
    };
    let c = search(&setup, &dir, &opts, &merged.pooled, &used, &made_by, out)?;
    let mut records = merged.keep.clone();
    records.extend(
        c.runs
            .iter()
            .map(|r| record_of(r, &setup.fingerprint.hash, &made_by)),
    );
    // new runs: always written; no new runs: rewritten when the pooled earlier runs re-fit
    let write = !c.runs.is_empty() || (!merged.pooled.is_empty() && c.response.is_some());
    let path = &setup.file;
    if write {
        if a.no_merge && path.exists() {
            let bak = dir.join("dem_calibration.before-no-merge.toml");
            std::fs::copy(path, &bak).map_err(|e| io_err(&bak, e))?;
            let _ = writeln!(
                out,
                "--no-merge: the earlier {} copied to {}",
                path.display(),
                bak.display()
            );
        }
        let note = calibration_note(&setup.settings);
        write_calibration(path, &c, &note, &records, &fingerprints)?;
    }
    write_fit(out, &c, setup.match_stream_density);
    if write {
        let _ = writeln!(
            out,
            "wrote {} ({} runs listed, {} pooled: {} earlier + {} new)",
            path.display(),
            records.len(),
            records.iter().filter(|r| r.pooled).count(),
            merged.pooled.len(),
            c.runs.len()
        );
    } else {
        let _ = writeln!(out, "{} left as it is", path.display());
    }
    let js = dir.join("calibration.json");
    feeder_model::atomic::write(
        &js,
        serde_json::to_string_pretty(&c).map_err(|e| io_err(&js, e))?,
    )
    .map_err(|e| io_err(&js, e))?;
    if a.skip_capacities {
        if a.write_surrogate {
            retabulate_surrogate(&dir, &c, out)?;
        }
        return Ok(());
    }
    predict_capacities(a, &s, &c, &dir, prediction_steady_s, out)
}
