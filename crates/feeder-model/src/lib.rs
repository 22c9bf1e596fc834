//! The feeder as data: scenarios (the case study's machines as validated TOML, built in or
//! from a file), the analytic calculations that need no simulation (Bridgestone, Roberts /
//! AS 3774 seed-literal and corrected, DIN 22101 resistances, the site back-calculation,
//! plug-flow capacity), start-up recordings (`docs/reference-data.md` §7) and the report
//! tables that put every figure beside the case study's.
#![warn(missing_docs)]

pub mod atomic;
pub mod calc;
pub mod dem_table;
pub mod recording;
pub mod report;
pub mod scenario;

#[cfg(test)]
mod test_support {
    /// Runs the test from the workspace root, as the `feeder` command runs from a checkout: a
    /// built-in scenario names its drive and calibration files relative to it
    /// (`models/…`). Every test that reads them calls this first; they all set the same
    /// directory, so the order they run in does not matter.
    pub fn workspace_cwd() {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
            std::env::set_current_dir(root).expect("workspace root");
        });
    }
}
