//! The overburden: lid segments servoed to the Roberts pressure at their width, and the
//! outlet servo's gain that puts Vf through the outlet plane.

use super::*;

/// Lid segment length target \[m\] (8 segments on an 8.72 m hopper): the drawdown is not
/// uniform along the hopper, so each segment keeps its own pressure.
pub const LID_SEGMENT_M: f64 = 1.1;
/// Simulated time between updates of the overburden gain (`overburden_at = "outlet"`) \[s\]:
/// a time, not a step count, so the servo's time constant does not shrink with the time
/// step of a stiffer coal (G 1e8 has a 10 × shorter Δt than the seed's 1e6).
pub const GAIN_UPDATE_S: f64 = 0.03;
/// Exponent of the multiplicative gain update: gain ×= (target / measured)^κ per update
/// (κ = 0.3 every 0.03 s, each update limited to −25 … +18 %: time constant ≈ 0.1 s, well
/// below the fill time and the 4 s ramp). At rest the high-friction slice locks into an
/// arch and needs a large gain; when the belt starts the arch releases and the gain must
/// come down within a fraction of a second, or the outlet sees a spurious load peak (a G 1e8
/// run with 0.09 s updates and a −15 % limit overshot Vf by 70 % during the ramp).
pub const GAIN_EXPONENT: f64 = 0.3;
/// Bounds of the overburden gain (a lid pressure outside them is reported, not applied).
/// The upper bound is wide: with the calibrated wall friction the 1.3 m slice carries most
/// of the lid force on its converging walls (Janssen), so the lid needs many times the
/// Roberts pv at its width for the outlet to see Vf (the old cap of 6 left only
/// 42–62 % of Vf at the outlet of the G 1e8 fills).
pub const GAIN_BOUNDS: (f64, f64) = (0.2, 40.0);

/// Counts one step of `dt_s` on `steps` and says whether [`GAIN_UPDATE_S`] of simulated time
/// has passed since the last update, resetting the count when it has (the top-up's and the
/// resupply's checks; the gain update keeps its own count, which also averages the outlet load).
pub(super) fn update_due(steps: &mut u64, dt_s: f64) -> bool {
    *steps += 1;
    let due = *steps as f64 * dt_s >= GAIN_UPDATE_S;
    if due {
        *steps = 0;
    }
    due
}

/// Whether the outlet servo ran out of authority: its gain at the upper bound of
/// [`GAIN_BOUNDS`] with the outlet carrying less than 90 % of Vf (`outlet_ratio` = outlet
/// load / Vf), i.e. the overburden is not applied.
pub fn outlet_servo_saturated(lid_gain: f64, outlet_ratio: f64) -> bool {
    lid_gain >= GAIN_BOUNDS.1 * (1.0 - 1e-9) && outlet_ratio < 0.9
}

/// The warning text for a saturated outlet servo ([`outlet_servo_saturated`]), `vf_n` the
/// outlet target Vf where the caller knows it; `None` when the servo is in authority.
pub fn outlet_servo_warning(lid_gain: f64, outlet_ratio: f64, vf_n: Option<f64>) -> Option<String> {
    outlet_servo_saturated(lid_gain, outlet_ratio).then(|| {
        let vf = vf_n.map_or(String::new(), |v| format!(" = {:.1} kN", v / 1e3));
        format!(
            "the outlet servo is at its gain bound {} and the outlet carries {:.0} % of Vf{vf}: \
             the overburden is not applied, so the shear is low",
            GAIN_BOUNDS.1,
            100.0 * outlet_ratio
        )
    })
}

/// Whether the outlet servo may apply a gain update of factor `ratio`, the lid segments
/// together carrying `carry` × their target force. At rest (before the belt first moves) only
/// while they carry their target within 10 %: a lid still travelling onto the fill does not
/// pass a higher pressure on, and raising the gain then only winds it up. Once the belt has
/// moved (`flowing`) the lids chase a draining bed, and the proportional lid servo (speed
/// [`LID_SERVO_SPEED_M_S`] × relative error) lags its target by ≈ drawdown speed / 0.3 m/s
/// (a resupplied fine run: 2740 t/h draw down the lids at ≈ 0.05 m/s, and they
/// carried 68–87 % of their target through the steady running). With the rest rule every
/// update was then skipped: the gain froze at 6.3 from 13.8 s and the outlet load climbed to
/// 1.9 × Vf. So in flow a decrease is always applied (it cannot wind up), and an increase
/// while the lids carry at least half their target (in contact and pressing; the gain then
/// makes up the lag). The rule at rest is the old one, so fills and checkpoints are unchanged.
pub fn gain_update_allowed(carry: f64, ratio: f64, flowing: bool) -> bool {
    if flowing {
        ratio < 1.0 || carry >= 0.5
    } else {
        (carry - 1.0).abs() <= 0.1
    }
}

impl FeederDem {
    /// Target force of each lid segment at its current height \[N\] (pressure × hopper
    /// cross-section under the segment).
    pub(super) fn lid_targets_n(&self, z: &[f64]) -> Vec<(f64, f64)> {
        let g = &self.geometry;
        let f = self.settings.overburden_factor;
        self.layout
            .lids
            .iter()
            .zip(z)
            .map(|((_, xa, xb), &z)| {
                let w = 2.0 * g.hopper_half_width_m(z);
                let p = self
                    .overburden
                    .map(|o| o.pressure_pa(w) * f * self.lid_gain)
                    .unwrap_or(0.0);
                (p, p * (xb - xa) * w)
            })
            .collect()
    }

    /// Servo: each lid segment moves down while the material pushes it with less than its
    /// target force and up while more, at `LID_SERVO_SPEED_M_S × relative error` (clamped).
    pub(super) fn servo_lids(&mut self) -> Result<(), FeederDemError> {
        if self.layout.lids.is_empty() {
            return Ok(());
        }
        let z = self.lid_heights_m();
        let targets = self.lid_targets_n(&z);
        // during the top-up rounds the lids stay at the top of the slice, above the space
        // the rounds fill
        let hold = !self.top_up.done;
        for (k, (w, _, _)) in self.layout.lids.clone().iter().enumerate() {
            let f = self.world.wall_force(*w)?.z;
            let tgt = targets[k].1.max(1.0);
            let e = ((tgt - f) / tgt).clamp(-1.0, 1.0);
            let mut vz = if hold { 0.0 } else { -LID_SERVO_SPEED_M_S * e };
            // never push the lid below the hopper outlet
            if z[k] < self.geometry.h0_m.max(self.geometry.h1_m) + 2.0 * self.settings.fine_radius_m
                && vz < 0.0
            {
                vz = 0.0;
            }
            self.world.set_wall_motion(
                *w,
                MeshMotion {
                    velocity_m_s: Vec3::new(0.0, 0.0, vz),
                    ..Default::default()
                },
            )?;
        }
        Ok(())
    }

    /// Target of the outlet servo: Roberts pv(b)·b·Lh × `overburden_factor` \[N\] at the
    /// load width b ([`DemSettings::load_width_m`]: `[dem] overburden_width_m`, else the DEM's
    /// outlet width wo, `outlet.outlet_width_m`, the site's width inside the liners).
    /// Method 2 itself takes pvod and Vf = pvod·BF·Lh at the hopper's front width BF (seed
    /// 8.2): for CV013/CV014, BF 0.95 m against wo 0.89 m, 12 % more load (123.4 against
    /// 110.2 kN); `overburden_width_m = 0.95` (or `overburden_factor` 1.1192 at wo) applies
    /// Method 2's load. `None` without an overburden.
    pub fn outlet_target_n(&self) -> Option<f64> {
        let b = self.settings.load_width_m();
        self.overburden.map(|o| {
            o.pressure_pa(b) * self.settings.overburden_factor * b * self.geometry.hopper_length_m()
        })
    }

    /// Overburden gain (lid pressure = gain × factor × pv(lid width)).
    pub fn lid_gain(&self) -> f64 {
        self.lid_gain
    }

    /// Outlet servo (`overburden_at = "outlet"`): when [`gain_update_allowed`], scales the
    /// lid pressure so that the force through the outlet plane (belt load − weight below the
    /// outlet − weight downstream) is [`Self::outlet_target_n`], at rest and in flow: the
    /// Roberts load the overburden puts on the feeder (pvod is the flow pressure), whatever
    /// the 1.3 m slice arches onto its walls.
    pub(super) fn update_gain(&mut self) -> Result<(), FeederDemError> {
        let (n, sum) = self.gain_acc;
        self.gain_acc = (0, 0.0);
        if n == 0 {
            return Ok(());
        }
        let Some(target) = self.outlet_target_n() else {
            return Ok(());
        };
        let z = self.lid_heights_m();
        let tg: f64 = self.lid_targets_n(&z).iter().map(|t| t.1).sum();
        let mut f = 0.0;
        for (w, _, _) in &self.layout.lids {
            f += self.world.wall_force(*w)?.z;
        }
        let carry = f / tg.abs().max(1.0);
        let (w_down, w_below) = self.weight_split_n();
        let fz = sum / n as f64;
        let load = (fz - w_down - w_below).max(0.05 * target);
        let ratio = (target / load).powf(GAIN_EXPONENT).clamp(0.75, 1.18);
        if !gain_update_allowed(carry, ratio, self.lid_home_z.is_some()) {
            return Ok(());
        }
        self.lid_gain = (self.lid_gain * ratio).clamp(GAIN_BOUNDS.0, GAIN_BOUNDS.1);
        Ok(())
    }
}
