//! Every scenario shipped in `models/` and every fixture in `tests/fixtures/` loads and
//! validates (`feeder_model::scenario`), and those with a `[dem]` table resolve to DEM
//! settings (`feeder_dem::DemSettings`, with their calibration file): a key renamed in the
//! scenario format fails here, not in a run.

use std::path::{Path, PathBuf};

use feeder_dem::DemSettings;
use feeder_model::scenario::Scenario;

fn scenario_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            scenario_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "toml")
            && std::fs::read_to_string(&p)
                .unwrap()
                .lines()
                .any(|l| l.trim() == "[meta]")
        {
            out.push(p);
        }
    }
}

#[test]
fn every_shipped_scenario_and_fixture_loads_and_resolves() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = vec![];
    scenario_files(&root.join("models"), &mut files);
    // CV014, CV013 before, CV404 and the seed's soft-coal CV014
    assert!(
        files.len() >= 4,
        "{} scenario files in models/",
        files.len()
    );
    scenario_files(&root.join("tests/fixtures"), &mut files);
    for f in &files {
        let s = Scenario::load(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        if s.dem.is_some() {
            DemSettings::from_scenario(&s).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        }
    }
}
