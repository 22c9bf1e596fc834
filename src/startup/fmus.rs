//! The FeederDrive and FeederLoadSurrogate archives the run loads: where they are, built
//! with `feeder fmu build` when missing or older than this program.

use super::*;

/// Where the .fmu files are looked for and built.
pub fn fmu_dir(opt: Option<&Path>) -> PathBuf {
    match opt {
        Some(p) => p.to_path_buf(),
        None => fmu::package::target_dir(&fmu::package::default_workspace_root()).join("fmu"),
    }
}

/// The .fmu files, built with the fmu crate's packager (`feeder fmu build`) when
/// `FeederDrive.fmu` is missing or older than this executable. Returns the folder.
pub fn ensure_fmus(dir: &Path, warnings: &mut Vec<String>) -> Result<PathBuf> {
    let drive = dir.join("FeederDrive.fmu");
    let stale = match (
        std::fs::metadata(&drive).and_then(|m| m.modified()),
        std::env::current_exe()
            .and_then(std::fs::metadata)
            .and_then(|m| m.modified()),
    ) {
        (Ok(f), Ok(e)) => f < e,
        (Ok(_), Err(_)) => false,
        (Err(_), _) => true,
    };
    if !stale {
        return Ok(dir.to_path_buf());
    }
    let root = fmu::package::default_workspace_root();
    if !root.join("Cargo.toml").exists() {
        if drive.exists() {
            warnings.push(format!(
                "{} may be older than this program and the workspace {} to rebuild it is gone",
                drive.display(),
                root.display()
            ));
            return Ok(dir.to_path_buf());
        }
        return Err(StartupError::Unavailable(format!(
            "{} is missing and the workspace {} to build it is not there",
            drive.display(),
            root.display()
        )));
    }
    eprintln!(
        "building the FMUs into {} (`feeder fmu build`; {} them)…",
        dir.display(),
        if drive.exists() {
            "this program is newer than"
        } else {
            "first run, no"
        }
    );
    fmu::package::build_all(&root, Some(dir))
        .map_err(|e| StartupError::Unavailable(format!("building the FMUs failed: {e}")))?;
    Ok(dir.to_path_buf())
}
