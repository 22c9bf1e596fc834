//! `fmu-build [--no-dem] [OUT_DIR]`: builds every FMU into OUT_DIR (default `target/fmu`),
//! including `FeederLoadDEM.fmu` — the same as `feeder fmu build`. `--no-dem` builds only
//! the light FMUs ([`fmu::package::targets`]: no DEM fill is computed), for quick checks.
fn main() {
    let mut no_dem = false;
    let mut out = None;
    for a in std::env::args_os().skip(1) {
        if a == "--no-dem" {
            no_dem = true;
        } else if out.is_none() {
            out = Some(std::path::PathBuf::from(a));
        } else {
            eprintln!(
                "fmu-build: unexpected argument {a:?} (usage: fmu-build [--no-dem] [OUT_DIR])"
            );
            std::process::exit(2);
        }
    }
    let root = fmu::package::default_workspace_root();
    let r = fmu::package::build_all(&root, out.as_deref()).and_then(|mut paths| {
        if !no_dem {
            paths.push(fmu::package::build_dem(&root, out.as_deref(), None)?);
        }
        Ok(paths)
    });
    match r {
        Ok(paths) => {
            for p in paths {
                println!("{}", p.display());
            }
        }
        Err(e) => {
            eprintln!("fmu-build: {e}");
            std::process::exit(1);
        }
    }
}
