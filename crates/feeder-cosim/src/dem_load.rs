//! The feeder DEM (`feeder_dem`) as a [`BeltLoad`]: the filled and settled
//! hopper (cached checkpoint, the same one `feeder dem` writes) is restored, then at every
//! macro step the belt speed from the drive is imposed on the DEM belt surface, the DEM runs
//! its own steps over the macro step, and the shear force averaged over those steps goes
//! back to the drive.

use std::path::Path;

use feeder_dem::{self, DemSettings, FeederDem};
use feeder_model::scenario::Scenario;

use super::CoSimError;
use super::load::BeltLoad;

/// The coupled feeder DEM.
#[derive(Debug)]
pub struct DemLoad {
    dem: FeederDem,
    /// The fill came from the cache.
    pub cached: bool,
    /// Wall time of the fill and settle [s] (0 if cached).
    pub fill_wall_s: f64,
    /// DEM time at switch-on [s] (end of the fill).
    pub t_switch_on_s: f64,
    /// Last DEM sample.
    pub last: feeder_dem::Sample,
}

fn dem_err(e: feeder_dem::FeederDemError) -> CoSimError {
    CoSimError::Load(format!("feeder DEM: {e}"))
}

impl DemLoad {
    /// Fills and settles the hopper of `sc` (or restores the cached fill from `cache_dir`).
    /// `progress`: show the DEM's own progress bar during the fill.
    pub fn prepare(sc: &Scenario, cache_dir: &Path, progress: bool) -> Result<Self, CoSimError> {
        let settings = DemSettings::from_scenario(sc).map_err(dem_err)?;
        let law = feeder_dem::overburden_law(sc, &settings).map_err(dem_err)?;
        let bar = feeder_dem::run::progress_bar(settings.fill_time_s, progress);
        let (mut dem, cached, _rows, fill_wall_s) =
            feeder_dem::run::prepare(&settings, law.map(|l| l.0), cache_dir, true, bar.as_ref())
                .map_err(dem_err)?;
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        let last = dem.take_sample().map_err(dem_err)?;
        Ok(DemLoad {
            t_switch_on_s: dem.time_s(),
            dem,
            cached,
            fill_wall_s,
            last,
        })
    }

    /// Particles in the DEM.
    pub fn particles(&self) -> usize {
        self.last.particles
    }
}

impl BeltLoad for DemLoad {
    fn describe(&self) -> String {
        format!(
            "feeder DEM in process ({} particles in the fill, {} left at the last step, DEM step {:.2e} s, fill {})",
            self.dem.inserted_count,
            self.last.particles,
            self.dem.time_step_s(),
            if self.cached {
                "from the cache".to_string()
            } else {
                format!("computed in {:.0} s", self.fill_wall_s)
            }
        )
    }
    fn initialize(&mut self, _t0_s: f64, v: f64) -> Result<f64, CoSimError> {
        self.dem.set_belt_speed(v).map_err(dem_err)?;
        Ok(self.last.shear_belt_n.max(0.0))
    }
    /// Runs whole DEM steps up to the master time `t_s + h_s` (the DEM clock follows the
    /// master's; a macro step shorter than half a DEM step returns the last force).
    fn step(&mut self, t_s: f64, h_s: f64, v: f64) -> Result<f64, CoSimError> {
        self.dem.set_belt_speed(v).map_err(dem_err)?;
        let target = self.t_switch_on_s + t_s + h_s;
        let due = target - self.dem.time_s();
        if due < 0.5 * self.dem.time_step_s() {
            return Ok(self.last.shear_belt_n.max(0.0));
        }
        self.dem.advance(due).map_err(dem_err)?;
        self.last = self.dem.take_sample().map_err(dem_err)?;
        let f = self.last.shear_belt_n;
        if !f.is_finite() {
            return Err(CoSimError::Load(format!("feeder DEM shear force {f} N")));
        }
        // a magnitude resisting the belt motion (the DEM's mean can dip below 0 at rest)
        Ok(f.max(0.0))
    }
}
