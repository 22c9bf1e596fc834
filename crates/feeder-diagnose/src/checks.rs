//! What a diagnosis refuses: a recording with nothing in it (too short, a flat line, a motor
//! already running), and a recording of another machine — by its levels before any fit, and
//! by a calibration that needs several parameters far beyond their priors.

use feeder_model::recording::{Channel, Recording};

use super::ctx::{ChannelData, Ctx, Fitted};
use super::diagnosis::DiagnoseError;
use super::model::StartModel;
use super::signal;

/// Plausible levels of this machine's channels, running (median of the last fifth of a
/// recording): what a 110 kW, 4-pole, 525 V, 50 Hz feeder drive can show at all.
const RUNNING_CURRENT_A: (f64, f64) = (15.0, 400.0);
const SUPPLY_V: (f64, f64) = (370.0, 680.0);
const MOTOR_RPM: (f64, f64) = (1350.0, 1560.0);
const BELT_MPS: (f64, f64) = (0.2, 1.5);

/// Checks on the data alone.
pub fn data(rec: &Recording, chans: &[ChannelData]) -> Result<(), DiagnoseError> {
    let name = rec.path.display().to_string();
    let t = &rec.t_s;
    let n = t.len();
    if n < 8 || t[n - 1] - t[0] < 2.0 {
        return Err(DiagnoseError::NothingToSay(format!(
            "{name}: {n} samples over {:.2} s; a start-up needs at least 8 samples over 2 s",
            t[n - 1] - t[0]
        )));
    }
    let i = &chans[0].y;
    let peak = i.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let lo = i.iter().cloned().fold(f64::INFINITY, f64::min);
    if peak < 5.0 || peak - lo < 5.0 * chans[0].noise.max(1.0) {
        return Err(DiagnoseError::NothingToSay(format!(
            "{name}: `i_motor_a` stays within {lo:.1} … {peak:.1} A (a flat line): no start in the recording"
        )));
    }
    let head = (n / 20).clamp(1, 5);
    let i0 = signal::median(&i[..head]);
    if i0 > (0.1 * peak).max(10.0) {
        return Err(DiagnoseError::NothingToSay(format!(
            "{name}: `i_motor_a` is already {i0:.1} A at the first samples (peak {peak:.1} A): the \
             motor is running when the recording starts; a diagnosis needs the switch-on in it"
        )));
    }
    let tail = n * 4 / 5;
    let run_i = signal::median(&i[tail..]);
    let out = |what: &str, v: f64, (a, b): (f64, f64), unit: &str, why: &str| {
        DiagnoseError::WrongMachine(format!(
            "{name}: {what} {v:.2} {unit} running, outside {a} … {b} {unit}: {why}"
        ))
    };
    if !(RUNNING_CURRENT_A.0..=RUNNING_CURRENT_A.1).contains(&run_i) {
        return Err(out(
            "`i_motor_a`",
            run_i,
            RUNNING_CURRENT_A,
            "A",
            "this 110 kW drive draws ≈ 45 A running empty and ≈ 135 A under a full hopper",
        ));
    }
    if peak < 2.0 * run_i {
        return Err(DiagnoseError::WrongMachine(format!(
            "{name}: `i_motor_a` peaks at {peak:.1} A, less than twice its running {run_i:.1} A: \
             not a direct-on-line start (its inrush is 6.5–7.8 × the rated 147 A)"
        )));
    }
    let checks: [(Channel, (f64, f64), &str, &str); 3] = [
        (
            Channel::VLineV,
            SUPPLY_V,
            "V",
            "the drive is supplied at 525 V line-line",
        ),
        (
            Channel::NMotorRpm,
            MOTOR_RPM,
            "rpm",
            "a 4-pole motor at 50 Hz runs just below 1500 rpm",
        ),
        (
            Channel::VBeltMps,
            BELT_MPS,
            "m/s",
            "the feeder belt runs at 0.70 m/s",
        ),
    ];
    for (ch, range, unit, why) in checks {
        if let Some(c) = chans.iter().find(|c| c.ch == ch) {
            let v = signal::median(&c.y[tail..]);
            if !(range.0..=range.1).contains(&v) {
                return Err(out(&format!("`{}`", ch.column()), v, range, unit, why));
            }
        }
    }
    Ok(())
}

/// After the explanation: a machine that still needs three parameters at their hard
/// bounds (5 prior σ from the centre) is not the machine the priors describe.
pub fn machine<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    fin: &Fitted,
) -> Result<(), DiagnoseError> {
    let mut pinned = Vec::new();
    for (j, &i) in fin.layout.free.iter().enumerate() {
        let p = &fin.params[1 + j];
        let v = fin.fit.params[1 + j];
        if let Some(z) = p.prior_z(v)
            && p.pinned(v)
        {
            pinned.push(format!("{} = {v:.4} ({z:+.1} σ)", ctx.machine[i].name));
        }
    }
    if pinned.len() >= 3 {
        return Err(DiagnoseError::WrongMachine(format!(
            "even the best explanation needs {} at the bounds of models/diagnose_priors.toml \
             — the recording does not look like this drive; check the scenario's drive file",
            pinned.join(", ")
        )));
    }
    Ok(())
}
