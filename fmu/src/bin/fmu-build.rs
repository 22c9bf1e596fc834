//! `fmu-build [OUT_DIR]`: builds every FMU into OUT_DIR (default `target/fmu`). The same as
//! `feeder fmu build`, without building the whole application.
fn main() {
    let out = std::env::args_os().nth(1).map(std::path::PathBuf::from);
    let root = fmu::package::default_workspace_root();
    match fmu::package::build_all(&root, out.as_deref()) {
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
