//! `feeder-load-dem-package --root ROOT --out DIR --lib LIBRARY [--scenario FILE]`: writes
//! `DIR/FeederLoadDEM.fmu` and `DIR/FeederLoadDEM_fmi3.fmu` (run by `feeder fmu build` after building this crate). The fill
//! is computed once into `ROOT/out/dem-<scenario>/` (the `feeder dem` cache) if missing.
//!
//! `feeder-load-dem-package --describe` (`--describe3`): prints the FMI 2.0 (3.0)
//! `modelDescription.xml` only (no fill, no archive; `feeder fmu describe FeederLoadDEM.fmu`).
//!
//! `feeder-load-dem-package --cross-check OUT --fmu-dir DIR`: writes the FMI cross-check
//! folders of `DIR/FeederLoadDEM.fmu` and `DIR/FeederLoadDEM_fmi3.fmu` below `OUT` and prints
//! them (`feeder fmu cross-check`).
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

fn main() -> ExitCode {
    let mut root: Option<PathBuf> = None;
    let mut out: Option<PathBuf> = None;
    let mut lib: Option<PathBuf> = None;
    let mut scenario: Option<PathBuf> = None;
    match std::env::args_os().nth(1) {
        Some(a) if a == "--describe" => {
            print!("{}", feeder_load_dem::model_description());
            return ExitCode::SUCCESS;
        }
        Some(a) if a == "--describe3" => {
            print!("{}", feeder_load_dem::model_description_fmi3());
            return ExitCode::SUCCESS;
        }
        Some(a) if a == "--cross-check" => return cross_check(),
        _ => {}
    }
    let mut args = std::env::args_os().skip(1);
    while let Some(a) = args.next() {
        let slot = match a.to_str() {
            Some("--root") => &mut root,
            Some("--out") => &mut out,
            Some("--lib") => &mut lib,
            Some("--scenario") => &mut scenario,
            _ => {
                eprintln!(
                    "feeder-load-dem-package: unknown argument {a:?} \
                     (--root ROOT --out DIR --lib LIBRARY [--scenario FILE])"
                );
                return ExitCode::from(2);
            }
        };
        match args.next() {
            Some(v) => *slot = Some(PathBuf::from(v)),
            None => {
                eprintln!("feeder-load-dem-package: {a:?} needs a value");
                return ExitCode::from(2);
            }
        }
    }
    let root = root.unwrap_or_else(fmu::package::default_workspace_root);
    let out = out.unwrap_or_else(|| fmu::package::target_dir(&root).join("fmu"));
    let lib = lib.unwrap_or_else(|| {
        fmu::package::target_dir(&root)
            .join("release")
            .join(format!("lib{}.so", fmu::package::DEM_CRATE))
    });
    let scenario =
        scenario.unwrap_or_else(|| root.join(feeder_load_dem::package::DEFAULT_SCENARIO));
    let t0 = Instant::now();
    let progress = std::io::IsTerminal::is_terminal(&std::io::stderr());
    match feeder_load_dem::package::package(&root, &scenario, &lib, &out, progress) {
        Ok(p) => {
            eprintln!("{}", p.path_fmi3.display());
            eprintln!(
                "{}: {} particles, fill {} ({}), packaged in {:.1} s",
                p.path.display(),
                p.info.particles,
                if p.fill_cached {
                    "from the cache".to_string()
                } else {
                    format!("computed in {:.0} s", p.fill_wall_s)
                },
                p.cache_dir.display(),
                t0.elapsed().as_secs_f64()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("feeder-load-dem-package: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `--cross-check OUT --fmu-dir DIR`.
fn cross_check() -> ExitCode {
    let args: Vec<_> = std::env::args_os().skip(1).collect();
    let (Some(out), Some(flag), Some(dir), None) =
        (args.get(1), args.get(2), args.get(3), args.get(4))
    else {
        eprintln!("feeder-load-dem-package: usage: --cross-check OUT --fmu-dir DIR");
        return ExitCode::from(2);
    };
    if flag != "--fmu-dir" {
        eprintln!(
            "feeder-load-dem-package: unknown argument {flag:?} (--cross-check OUT --fmu-dir DIR)"
        );
        return ExitCode::from(2);
    }
    match feeder_load_dem::write_cross_check(std::path::Path::new(dir), std::path::Path::new(out)) {
        Ok(dirs) => {
            for d in dirs {
                println!("{}", d.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("feeder-load-dem-package: {e}");
            ExitCode::FAILURE
        }
    }
}
