//! Builds the `.fmu` archives: `cargo build --release -p <cdylib crates>`, then one zip per
//! FMU with `modelDescription.xml` (generated here from the variable table),
//! `binaries/<platform>/<modelIdentifier>.so` and `resources/` (the model TOMLs of `models/`).
//!
//! `FeederLoadDEM.fmu` is packaged by the binary [`DEM_PACKAGER`] of its own crate
//! ([`DEM_CRATE`], `fmu/feeder_load_dem`): its model wraps the application's feeder DEM, and
//! the application crate depends on this one, so its variable table is not visible here. It
//! also ships the settled-fill checkpoint, computed (or taken from the `feeder dem` cache) at
//! build time.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::Error;
use crate::model::{CoSimModel, ModelInfo};
use crate::models::{DriveModel, LoadSurrogate};
use crate::xml::{model_description_fmi2, model_description_fmi3};

/// FMI version of an archive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0: binaries in `binaries/linux64/`.
    V2,
    /// FMI 3.0: binaries in `binaries/x86_64-linux/`.
    V3,
}

impl FmiVersion {
    /// "2.0" or "3.0".
    pub fn label(self) -> &'static str {
        match self {
            FmiVersion::V2 => "2.0",
            FmiVersion::V3 => "3.0",
        }
    }

    /// Where the icon goes in the archive: `model.png` (FMI 2.0 §2.3),
    /// `terminalsAndIcons/icon.png` (FMI 3.0 §2.5).
    pub fn icon_path(self) -> &'static str {
        match self {
            FmiVersion::V2 => "model.png",
            FmiVersion::V3 => "terminalsAndIcons/icon.png",
        }
    }

    /// Platform folder inside `binaries/`.
    pub fn platform_dir(self) -> &'static str {
        match self {
            FmiVersion::V2 => "linux64",
            FmiVersion::V3 => "x86_64-linux",
        }
    }
}

/// One archive to produce.
#[derive(Debug, Clone)]
pub struct FmuTarget {
    /// File name of the archive (`FeederDrive.fmu`).
    pub file_name: &'static str,
    /// Cargo package of the cdylib.
    pub crate_name: &'static str,
    /// FMI version.
    pub version: FmiVersion,
    /// Identifiers, GUID, resources.
    pub info: ModelInfo,
    /// The generated `modelDescription.xml`.
    pub model_description: String,
    /// The generated `documentation/index.html` ([`crate::doc::index_html`]).
    pub documentation: String,
}

impl FmuTarget {
    /// The archive `file_name` of model `M` built from cargo package `crate_name`.
    pub fn new<M: CoSimModel>(
        file_name: &'static str,
        crate_name: &'static str,
        v: FmiVersion,
    ) -> Self {
        FmuTarget {
            file_name,
            crate_name,
            version: v,
            info: M::INFO,
            model_description: match v {
                FmiVersion::V2 => model_description_fmi2::<M>(),
                FmiVersion::V3 => model_description_fmi3::<M>(),
            },
            documentation: crate::doc::index_html::<M>(v.label()),
        }
    }

    /// `lib<crate>.so` as cargo names it.
    pub fn cargo_library_name(&self) -> String {
        format!("lib{}.so", self.crate_name)
    }
}

/// Every FMU this project ships.
pub fn targets() -> Vec<FmuTarget> {
    vec![
        FmuTarget::new::<LoadSurrogate>(
            "FeederLoadSurrogate.fmu",
            "feeder_load_surrogate",
            FmiVersion::V2,
        ),
        FmuTarget::new::<LoadSurrogate>(
            "FeederLoadSurrogate_fmi3.fmu",
            "feeder_load_surrogate",
            FmiVersion::V3,
        ),
        FmuTarget::new::<DriveModel>("FeederDrive.fmu", "feeder_drive", FmiVersion::V2),
        FmuTarget::new::<DriveModel>("FeederDrive_fmi3.fmu", "feeder_drive", FmiVersion::V3),
    ]
}

/// Opens an FMU or SSP archive (a zip file); errors name the file.
pub fn open_archive(archive: &Path) -> Result<zip::ZipArchive<std::fs::File>, Error> {
    let file = std::fs::File::open(archive).map_err(|e| Error::Io {
        path: archive.to_path_buf(),
        source: e,
    })?;
    zip::ZipArchive::new(file).map_err(|e| Error::Package(format!("{}: {e}", archive.display())))
}

/// The workspace root this crate was built in (two levels above `crates/fmu/`).
pub fn default_workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// `CARGO_TARGET_DIR` if set, else `<root>/target`.
pub fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .map(|p| if p.is_absolute() { p } else { root.join(p) })
        .unwrap_or_else(|| root.join("target"))
}

/// Cargo package of `FeederLoadDEM.fmu` (cdylib + the packaging binary).
pub const DEM_CRATE: &str = "feeder_load_dem";
/// Binary of [`DEM_CRATE`] that writes `FeederLoadDEM.fmu`
/// (`feeder-load-dem-package --root ROOT --out DIR --lib LIBRARY`).
pub const DEM_PACKAGER: &str = "feeder-load-dem-package";
/// Archive name of the DEM load FMU.
pub const DEM_FMU: &str = "FeederLoadDEM.fmu";
/// Archive name of the DEM load FMU in FMI 3.0 (the same library, written beside it).
pub const DEM_FMU3: &str = "FeederLoadDEM_fmi3.fmu";

/// Every archive `feeder fmu build` writes: [`targets`], [`DEM_FMU`] and [`DEM_FMU3`].
pub fn fmu_names() -> Vec<&'static str> {
    let mut v: Vec<&'static str> = targets().iter().map(|t| t.file_name).collect();
    v.push(DEM_FMU);
    v.push(DEM_FMU3);
    v
}

/// The `modelDescription.xml` of the archive `name` (one of [`fmu_names`]), generated from the
/// variable table as `feeder fmu build` writes it, without building the archive. For
/// [`DEM_FMU`] it builds [`DEM_CRATE`] (a no-op when up to date) and asks its packager
/// (`--describe`): no DEM fill is computed. An unknown name is an error listing the known ones.
pub fn describe(root: &Path, name: &str) -> Result<String, Error> {
    if let Some(t) = targets().into_iter().find(|t| t.file_name == name) {
        return Ok(t.model_description);
    }
    if name != DEM_FMU && name != DEM_FMU3 {
        return Err(Error::Package(format!(
            "unknown FMU {name:?}; known: {}",
            fmu_names().join(", ")
        )));
    }
    cargo_build_crates(root, &[DEM_CRATE])?;
    let exe = target_dir(root).join("release").join(DEM_PACKAGER);
    let out = Command::new(&exe)
        .arg(if name == DEM_FMU3 {
            "--describe3"
        } else {
            "--describe"
        })
        .output()
        .map_err(|e| Error::Package(format!("cannot run {}: {e}", exe.display())))?;
    if !out.status.success() {
        return Err(Error::Package(format!(
            "{} --describe failed ({}): {}",
            exe.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    String::from_utf8(out.stdout)
        .map_err(|e| Error::Package(format!("{} --describe: {e}", exe.display())))
}

/// Runs `cargo build --release -p …` for the cdylib crates of `targets`.
pub fn cargo_build(root: &Path, targets: &[FmuTarget]) -> Result<(), Error> {
    let crates: Vec<&str> = targets.iter().map(|t| t.crate_name).collect();
    cargo_build_crates(root, &crates)
}

/// Runs `cargo build --release -p …` for the given packages.
pub fn cargo_build_crates(root: &Path, crates: &[&str]) -> Result<(), Error> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(root).args(["build", "--release"]);
    let mut crates = crates.to_vec();
    crates.sort_unstable();
    crates.dedup();
    for c in crates {
        cmd.args(["-p", c]);
    }
    let status = cmd
        .status()
        .map_err(|e| Error::Package(format!("cannot run cargo: {e}")))?;
    if !status.success() {
        return Err(Error::Package(format!("cargo build failed ({status})")));
    }
    Ok(())
}

/// Writes one archive to `out_dir`, taking the library from `lib_dir` and resources from
/// `models_dir`. Returns the archive path.
pub fn write_fmu(
    t: &FmuTarget,
    lib_dir: &Path,
    models_dir: &Path,
    out_dir: &Path,
) -> Result<PathBuf, Error> {
    let resources: Vec<(String, PathBuf)> = t
        .info
        .resource_files
        .iter()
        .map(|r| (r.to_string(), models_dir.join(r)))
        .collect();
    write_fmu_with(
        t,
        &lib_dir.join(t.cargo_library_name()),
        &resources,
        out_dir,
    )
}

/// Where a file is written before it is renamed to `path`: `.<name>.part` beside it.
pub(crate) fn part_path(path: &Path) -> PathBuf {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    path.with_file_name(format!(".{name}.part"))
}

/// Writes one archive to `out_dir` with the library `lib_path` and the `resources`
/// (name inside `resources/`, file to copy). Returns the archive path.
pub fn write_fmu_with(
    t: &FmuTarget,
    lib_path: &Path,
    resources: &[(String, PathBuf)],
    out_dir: &Path,
) -> Result<PathBuf, Error> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |e: std::io::Error| Error::Io { path, source: e }
    };
    let lib = std::fs::read(lib_path).map_err(io(lib_path))?;
    std::fs::create_dir_all(out_dir).map_err(io(out_dir))?;
    let out = out_dir.join(t.file_name);
    // written beside and renamed into place: an interrupted build leaves no half archive
    let part = part_path(&out);
    let file = File::create(&part).map_err(io(&part))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let zerr = |e: zip::result::ZipError| Error::Package(format!("{}: {e}", t.file_name));
    let mut add = |name: &str, data: &[u8]| -> Result<(), Error> {
        zip.start_file(name, opts).map_err(zerr)?;
        zip.write_all(data).map_err(io(&part))?;
        Ok(())
    };
    add("modelDescription.xml", t.model_description.as_bytes())?;
    add("documentation/index.html", t.documentation.as_bytes())?;
    add(
        t.version.icon_path(),
        &crate::doc::icon_png(t.info.icon_rgb),
    )?;
    add(
        &format!(
            "binaries/{}/{}.so",
            t.version.platform_dir(),
            t.info.model_identifier
        ),
        &lib,
    )?;
    for (r, p) in resources {
        let data = std::fs::read(p).map_err(io(p))?;
        add(&format!("resources/{r}"), &data)?;
    }
    zip.finish().map_err(zerr)?;
    std::fs::rename(&part, &out).map_err(io(&out))?;
    Ok(out)
}

/// Builds the libraries and writes every archive of [`targets`] to `out_dir`
/// (default `<root>/target/fmu`). Returns the archive paths. `FeederLoadDEM.fmu` is not among
/// them (its first build computes the DEM fill): see [`build_dem`]; `feeder fmu build` runs
/// both.
pub fn build_all(root: &Path, out_dir: Option<&Path>) -> Result<Vec<PathBuf>, Error> {
    build_targets(root, &targets(), out_dir)
}

/// Builds [`DEM_CRATE`] and writes `FeederLoadDEM.fmu` to `out_dir` (default
/// `<root>/target/fmu`). The first build computes the settled fill (minutes); later builds
/// take it from the cache that `feeder dem` and `feeder startup --fidelity dem` share.
///
/// `scenario`: the scenario the FMU ships (None: the packager's default, the built-in CV014).
pub fn build_dem(
    root: &Path,
    out_dir: Option<&Path>,
    scenario: Option<&Path>,
) -> Result<PathBuf, Error> {
    cargo_build_crates(root, &[DEM_CRATE])?;
    let out = out_dir
        .map(Path::to_path_buf)
        .unwrap_or_else(|| target_dir(root).join("fmu"));
    // the packager runs in `root`: a relative scenario path is the caller's
    let scenario = scenario
        .map(|p| {
            std::path::absolute(p).map_err(|e| Error::Io {
                path: p.to_path_buf(),
                source: e,
            })
        })
        .transpose()?;
    package_dem(root, &out, scenario.as_deref())
}

/// Writes the FMI cross-check folders of the DEM archives in `fmu_dir` below `out` (built
/// [`DEM_PACKAGER`], `--cross-check`). Returns the folders; none if `fmu_dir` holds no DEM
/// archive.
pub fn cross_check_dem(root: &Path, fmu_dir: &Path, out: &Path) -> Result<Vec<PathBuf>, Error> {
    if !fmu_dir.join(DEM_FMU).exists() && !fmu_dir.join(DEM_FMU3).exists() {
        return Ok(Vec::new());
    }
    cargo_build_crates(root, &[DEM_CRATE])?;
    let abs = |p: &Path| {
        std::path::absolute(p).map_err(|e| Error::Io {
            path: p.to_path_buf(),
            source: e,
        })
    };
    let exe = target_dir(root).join("release").join(DEM_PACKAGER);
    let output = Command::new(&exe)
        .current_dir(root)
        .arg("--cross-check")
        .arg(abs(out)?)
        .arg("--fmu-dir")
        .arg(abs(fmu_dir)?)
        .stderr(std::process::Stdio::inherit())
        .output()
        .map_err(|e| Error::Package(format!("cannot run {}: {e}", exe.display())))?;
    if !output.status.success() {
        return Err(Error::Package(format!(
            "{} --cross-check failed ({})",
            exe.display(),
            output.status
        )));
    }
    Ok(String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter(|l| !l.is_empty())
        .map(PathBuf::from)
        .collect())
}

/// Runs the (already built) [`DEM_PACKAGER`].
fn package_dem(root: &Path, out_dir: &Path, scenario: Option<&Path>) -> Result<PathBuf, Error> {
    let out_dir = std::path::absolute(out_dir).map_err(|e| Error::Io {
        path: out_dir.to_path_buf(),
        source: e,
    })?;
    let rel = target_dir(root).join("release");
    let exe = rel.join(DEM_PACKAGER);
    let lib = rel.join(format!("lib{DEM_CRATE}.so"));
    let status = Command::new(&exe)
        .current_dir(root)
        .arg("--root")
        .arg(root)
        .arg("--out")
        .arg(&out_dir)
        .arg("--lib")
        .arg(&lib)
        .args(
            scenario
                .map(|p| [std::ffi::OsStr::new("--scenario"), p.as_os_str()])
                .into_iter()
                .flatten(),
        )
        .status()
        .map_err(|e| Error::Package(format!("cannot run {}: {e}", exe.display())))?;
    if !status.success() {
        return Err(Error::Package(format!(
            "{} failed ({status})",
            exe.display()
        )));
    }
    Ok(out_dir.join(DEM_FMU))
}

fn write_targets(
    root: &Path,
    targets: &[FmuTarget],
    out_dir: &Path,
) -> Result<Vec<PathBuf>, Error> {
    let lib_dir = target_dir(root).join("release");
    let models = root.join("models");
    targets
        .iter()
        .map(|t| write_fmu(t, &lib_dir, &models, out_dir))
        .collect()
}

/// [`build_all`] for a given list of targets.
pub fn build_targets(
    root: &Path,
    targets: &[FmuTarget],
    out_dir: Option<&Path>,
) -> Result<Vec<PathBuf>, Error> {
    cargo_build(root, targets)?;
    let out_dir = out_dir
        .map(Path::to_path_buf)
        .unwrap_or_else(|| target_dir(root).join("fmu"));
    write_targets(root, targets, &out_dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn archive_layout() {
        let dir = tempfile::tempdir().unwrap();
        let lib_dir = dir.path().join("lib");
        std::fs::create_dir_all(&lib_dir).unwrap();
        let models = default_workspace_root().join("models");
        for t in targets() {
            std::fs::write(lib_dir.join(t.cargo_library_name()), b"\x7fELF fake").unwrap();
            let out = write_fmu(&t, &lib_dir, &models, &dir.path().join("out")).unwrap();
            let mut z = zip::ZipArchive::new(File::open(&out).unwrap()).unwrap();
            let names: Vec<String> = (0..z.len())
                .map(|i| z.by_index(i).unwrap().name().to_string())
                .collect();
            let bin = format!(
                "binaries/{}/{}.so",
                t.version.platform_dir(),
                t.info.model_identifier
            );
            assert!(
                names.contains(&"modelDescription.xml".to_owned()),
                "{names:?}"
            );
            assert!(names.contains(&bin), "{names:?}");
            assert!(names.contains(&"documentation/index.html".to_owned()));
            assert!(names.contains(&t.version.icon_path().to_owned()));
            assert!(
                !out.with_file_name(format!(".{}.part", t.file_name))
                    .exists()
            );
            for r in t.info.resource_files {
                assert!(names.contains(&format!("resources/{r}")), "{names:?}");
            }
            let mut xml = String::new();
            std::io::Read::read_to_string(
                &mut z.by_name("modelDescription.xml").unwrap(),
                &mut xml,
            )
            .unwrap();
            assert_eq!(xml, t.model_description);
            assert!(xml.contains(t.info.guid));
        }
    }

    #[test]
    fn describe_knows_the_light_fmus_and_lists_all_four_otherwise() {
        let root = default_workspace_root();
        for t in targets() {
            assert_eq!(describe(&root, t.file_name).unwrap(), t.model_description);
        }
        let e = describe(&root, "Nope.fmu").unwrap_err().to_string();
        for n in [
            "FeederDrive.fmu",
            "FeederDrive_fmi3.fmu",
            "FeederLoadSurrogate.fmu",
            "FeederLoadDEM.fmu",
        ] {
            assert!(e.contains(n), "{e}");
        }
        assert!(e.contains("Nope.fmu"), "{e}");
    }

    #[test]
    fn missing_library_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let t = &targets()[0];
        let e = write_fmu(t, dir.path(), dir.path(), dir.path()).unwrap_err();
        assert!(e.to_string().contains(&t.cargo_library_name()), "{e}");
    }
}
