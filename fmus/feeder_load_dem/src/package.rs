//! Writes `FeederLoadDEM.fmu`: the generated `modelDescription.xml`, the cdylib, and
//! `resources/` with the scenario, its calibration file and the settled fill.
//!
//! The fill comes from the cache folder `feeder dem SCENARIO` and `feeder startup --fidelity
//! dem` use (`<root>/out/dem-<scenario stem>/fill-<key>.ckpt`), so it is computed once for
//! all three; when the settings (e.g. the calibrated friction) change, the key changes and
//! the fill is recomputed (≈ 2–3 min on 2 cores).

use std::path::{Path, PathBuf};
use std::time::Instant;

use feeder_dem::{self, DemSettings};
use feeder_model::scenario::Scenario;
use fmu::Error;
use fmu::package::{FmiVersion, FmuTarget, write_fmu_with};

use crate::{CHECKPOINT_FILE, FILL_INFO_FILE, FeederLoadDem, FillInfo, SCENARIO_FILE};

/// Default scenario of the FMU, relative to the workspace root.
pub const DEFAULT_SCENARIO: &str = feeder_model::scenario::DEFAULT_BUILTIN;

/// What [`package`] did.
#[derive(Debug, Clone)]
pub struct Packaged {
    /// The archive (FMI 2.0).
    pub path: PathBuf,
    /// The FMI 3.0 archive of the same library and resources.
    pub path_fmi3: PathBuf,
    /// The fill description written to `resources/fill.toml`.
    pub info: FillInfo,
    /// The fill came from the cache.
    pub fill_cached: bool,
    /// Wall time of the fill [s] (0 if cached).
    pub fill_wall_s: f64,
    /// The cache folder used.
    pub cache_dir: PathBuf,
}

fn dem(e: feeder_dem::FeederDemError) -> Error {
    Error::Model(e.to_string())
}

/// Builds the archives `out_dir/FeederLoadDEM.fmu` and `FeederLoadDEM_fmi3.fmu` from the
/// compiled library `lib` and the
/// scenario file `scenario` (its calibration file next to it). `progress`: show the DEM's
/// progress bar while a fill is computed.
pub fn package(
    root: &Path,
    scenario: &Path,
    lib: &Path,
    out_dir: &Path,
    progress: bool,
) -> Result<Packaged, Error> {
    let sc = Scenario::load(scenario).map_err(|e| Error::Parse {
        file: scenario.display().to_string(),
        msg: e.to_string(),
    })?;
    let settings = DemSettings::from_scenario(&sc).map_err(dem)?;
    let law = feeder_dem::overburden_law(&sc, &settings)
        .map_err(dem)?
        .map(|l| l.0);
    let cache = feeder_dem::cli::cache_dir(root, scenario);
    let key = feeder_dem::run::fill_key_hex(&settings, law.as_ref());
    let ckpt = cache.join(format!("fill-{key}.ckpt"));
    let t0 = Instant::now();
    if !ckpt.exists() {
        eprintln!(
            "FeederLoadDEM.fmu: computing the settled fill of {} into {} (once; ≈ 2–3 min)…",
            scenario.display(),
            cache.display()
        );
    }
    let bar = feeder_dem::run::progress_bar(settings.fill_time_s, progress);
    // restores the cached fill (or recomputes it if missing or unreadable) and writes `ckpt`
    let (m, cached, _, fill_wall_s) =
        feeder_dem::run::prepare(&settings, law, &cache, true, bar.as_ref()).map_err(dem)?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if !cached {
        eprintln!(
            "FeederLoadDEM.fmu: fill computed in {:.0} s",
            t0.elapsed().as_secs_f64()
        );
    }
    let fr = settings.friction;
    let info = FillInfo {
        fill_key: key,
        scenario: format!("{} ({})", sc.meta.name, scenario.display()),
        friction_source: settings.friction_source.clone(),
        friction: [
            fr.mu_s_coal_coal,
            fr.mu_s_coal_steel,
            fr.mu_s_coal_rubber,
            fr.mu_r,
        ],
        particles: m.world.sphere_count(),
        t_switch_on_s: m.time_s(),
        time_step_s: m.time_step_s(),
    };
    drop(m);
    let staging = out_dir.join(".feeder_load_dem");
    std::fs::create_dir_all(&staging).map_err(|e| Error::Io {
        path: staging.clone(),
        source: e,
    })?;
    let info_path = staging.join(FILL_INFO_FILE);
    let text = toml::to_string(&info).map_err(|e| Error::Package(e.to_string()))?;
    std::fs::write(&info_path, text).map_err(|e| Error::Io {
        path: info_path.clone(),
        source: e,
    })?;
    let mut resources = vec![
        (SCENARIO_FILE.to_string(), scenario.to_path_buf()),
        (CHECKPOINT_FILE.to_string(), ckpt),
        (FILL_INFO_FILE.to_string(), info_path),
    ];
    let cal_name = sc
        .dem
        .as_ref()
        .and_then(|d| d.calibration_file.clone())
        .unwrap_or_else(|| feeder_dem::CALIBRATION_FILE.into());
    if !cal_name.is_empty() {
        let p = feeder_dem::scenario_relative(&sc, &cal_name);
        if p.exists() {
            if Path::new(&cal_name).file_name() != Some(std::ffi::OsStr::new(&cal_name)) {
                return Err(Error::Package(format!(
                    "{}: dem.calibration_file = {cal_name:?} must be a plain file name next to \
                     the scenario to be shipped in the FMU",
                    scenario.display()
                )));
            }
            resources.push((cal_name, p));
        }
    }
    let t = FmuTarget::new::<FeederLoadDem>(
        fmu::package::DEM_FMU,
        fmu::package::DEM_CRATE,
        FmiVersion::V2,
    );
    let path = write_fmu_with(&t, lib, &resources, out_dir)?;
    let t3 = FmuTarget::new::<FeederLoadDem>(
        fmu::package::DEM_FMU3,
        fmu::package::DEM_CRATE,
        FmiVersion::V3,
    );
    let path_fmi3 = write_fmu_with(&t3, lib, &resources, out_dir)?;
    let _ = std::fs::remove_dir_all(&staging);
    Ok(Packaged {
        path,
        path_fmi3,
        info,
        fill_cached: cached,
        fill_wall_s,
        cache_dir: cache,
    })
}
