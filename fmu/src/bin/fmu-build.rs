//! `fmu-build [OUT_DIR]`: builds every FMU into OUT_DIR (default `target/fmu`), including
//! `FeederLoadDEM.fmu`. The same as `feeder fmu build`.
fn main() {
    let out = std::env::args_os().nth(1).map(std::path::PathBuf::from);
    let root = fmu::package::default_workspace_root();
    let r = fmu::package::build_all(&root, out.as_deref()).and_then(|mut paths| {
        paths.push(fmu::package::build_dem(&root, out.as_deref())?);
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
