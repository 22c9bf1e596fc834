//! Unit tests of the drive model: starts and the steady state, the energy balance, locked
//! rotor and inrush, oil heating, input errors, shear inputs, effects, meter lag, belt
//! elasticity, the contactor, and state save/restore.

use super::*;
use crate::effect::Effect;
use crate::params::ShearSpec;
use std::sync::OnceLock;

/// Default parameters with the fitted circuit (fit once per test binary).
fn params() -> DriveParams {
    static P: OnceLock<DriveParams> = OnceLock::new();
    P.get_or_init(|| {
        let mut p = DriveParams::default();
        p.resolve().unwrap();
        p
    })
    .clone()
}

fn rated_current() -> f64 {
    let p = params();
    let m = Motor::new(&p.motor.datasheet, p.motor.circuit.unwrap());
    m.at_slip(m.slip_for_output(110e3).unwrap()).current_a
}

/// time at which the belt first reaches `v` \[s\]
fn time_to(s: &[Outputs], v: f64) -> Option<f64> {
    s.iter().find(|o| o.v_belt_mps >= v).map(|o| o.t_s)
}

#[test]
fn toml_files_parse_to_the_defaults() {
    let (d, c) = (
        crate::params::BUILTIN_DRIVE_TOML,
        crate::params::BUILTIN_COUPLING_TOML,
    );
    let p = DriveParams::from_toml(d, Some(c)).unwrap();
    assert_eq!(p, DriveParams::default());
    let e = DriveParams::from_toml(d, None).unwrap_err().to_string();
    assert!(e.contains("coupling_file"), "{e}");
    let bad = d.replace("ratio = 91.57", "ratio = -1.0");
    let e = DriveParams::from_toml(&bad, Some(c))
        .unwrap_err()
        .to_string();
    assert!(e.contains("gearbox.ratio"), "{e}");
    let bad = d.replace("ratio = 91.57", "ratoi = 91.57");
    assert!(
        DriveParams::from_toml(&bad, Some(c))
            .unwrap_err()
            .to_string()
            .contains("ratoi")
    );
}

#[test]
fn full_hopper_start_reaches_speed_in_torque_and_current_balance() {
    // shear 90.89 kN (site) + resistance 45.82 kN (seed's calculated ISO 5048 figure)
    let s = simulate_start(&params(), &LoadSpec::full_hopper(), 20.0, 0.01).unwrap();
    let last = s.last().unwrap();
    // steady belt speed below 0.70 m/s by the coupling slip (2.7 %) and the motor slip
    // (0.6 %): 0.70 m/s is the zero-slip figure 1493 rpm / 91.57 · π · 0.82 / 60.
    let v_ss = last.v_belt_mps;
    assert!(v_ss > 0.70 * (1.0 - 0.05) && v_ss < 0.70, "v_ss = {v_ss}");
    let t95 = time_to(&s, 0.95 * 0.70).expect("never reached 95 % of 0.70 m/s");
    assert!((3.0..=6.0).contains(&t95), "t(0.665 m/s) = {t95}");
    // Torque balance at steady running: the electromagnetic torque less friction and
    // windage is the coupling's, and the coupling torque × ratio × gearbox efficiency /
    // pulley radius is the belt's resistance + shear (136.71 kN). Tolerance 0.2 %: the
    // inertia torque of what is still accelerating at 20 s (belt speed change over the
    // last second, times the reflected inertia) and the dq torque's mains-cycle ripple.
    let p = params();
    let m = Motor::new(&p.motor.datasheet, p.motor.circuit.unwrap());
    let w_m = last.n_motor_rpm * std::f64::consts::PI / 30.0;
    let t_shaft = last.torque_em_nm - m.friction_torque_nm(w_m);
    assert!(
        (t_shaft / last.torque_coupling_nm - 1.0).abs() < 2e-3,
        "motor shaft {t_shaft} vs coupling {} N·m",
        last.torque_coupling_nm
    );
    let (g, r) = (&p.gearbox, p.conveyor.pulley_diameter_m / 2.0);
    let f_pulley = last.torque_coupling_nm * g.ratio * g.efficiency / r;
    assert!(
        (f_pulley / 136.71e3 - 1.0).abs() < 2e-3,
        "pulley force {f_pulley} N vs the load 136.71 kN"
    );
    // The current at this load from the motor's own data sheet, not from the circuit:
    // I = P_out / (η·√3·V·pf) with η and pf interpolated linearly in load between the
    // 75 % and 100 % points (reference-data §8). Tolerance: the circuit fit's largest
    // residual at those points (rated current, η, pf: 1.1 % on the rated current) plus 0.7 % for the
    // linear interpolation of pf, which the 50/75/100 % points bend by that much at 90 %
    // load (a parabola through them gives 0.854 where the line gives 0.848).
    let ds = &p.motor.datasheet;
    let p_out = t_shaft * w_m;
    let x = p_out / ds.rated_power_w;
    assert!((0.75..=1.0).contains(&x), "load {x}");
    let k = (x - 0.75) / 0.25;
    let eta = ds.efficiency[1] + k * (ds.efficiency[0] - ds.efficiency[1]);
    let pf = ds.power_factor[1] + k * (ds.power_factor[0] - ds.power_factor[1]);
    let i_sheet = p_out / (eta * 3f64.sqrt() * ds.line_voltage_v * pf);
    let fit = crate::motor::evaluate_circuit(ds, p.motor.circuit.unwrap()).unwrap();
    let fit_err = fit
        .targets
        .iter()
        .filter(|t| {
            t.name == "rated_current_a" || t.name.ends_with("_100") || t.name.ends_with("_75")
        })
        .map(|t| t.relative_error.abs())
        .fold(0.0, f64::max);
    eprintln!(
        "I {} A, data sheet {i_sheet} A at load {x}, fit residual {fit_err}, shaft {t_shaft} N·m, coupling {} N·m, pulley force {f_pulley} N",
        last.i_rms_a, last.torque_coupling_nm
    );
    assert!(
        (last.i_rms_a / i_sheet - 1.0).abs() < 0.007 + fit_err,
        "I = {} A vs {i_sheet} A from the data sheet at load {x}",
        last.i_rms_a
    );
    // the belt is held until the coupling torque exceeds the load (Coulomb hold)
    let f_hold = 136.71e3 * 0.41 / 91.57 / 0.97; // N·m at the coupling, by hand
    let first_move = s.iter().find(|o| o.v_belt_mps > 0.0).unwrap();
    assert!((first_move.torque_coupling_nm / f_hold - 1.0).abs() < 0.05);
    assert!(s.iter().all(|o| o.v_belt_mps >= 0.0));
}

/// The site's 132 A (a loaded running reading, reference-data §4) against the drive at
/// the seed's analytical hopper loads rather than at the 90.89 kN that the seed
/// back-calculated from that same reading: with the design resistance 45.82 kN, the
/// shear of Method 2 seed-literal (81.24 kN) and of Method 1 (94.31 kN) bracket the load
/// (reference-data §3). The model's currents at the two ends must bracket 132 A,
/// widened by the reading's last printed digit (± 0.5 A).
#[test]
fn site_current_within_the_drive_at_the_seed_analytical_loads() {
    let p = params();
    let i_lo = steady_running(&p, 81.24e3).unwrap().motor.current_a;
    let i_hi = steady_running(&p, 94.31e3).unwrap().motor.current_a;
    eprintln!("I at 81.24 kN {i_lo} A, at 94.31 kN {i_hi} A");
    assert!(
        i_lo - 0.5 <= 132.0 && 132.0 <= i_hi + 0.5,
        "132 A outside the drive's {i_lo:.1}–{i_hi:.1} A at 81.24–94.31 kN of shear"
    );
}

#[test]
fn dq_steady_state_matches_steady_running() {
    let p = params();
    let s = simulate_start(&p, &LoadSpec::full_hopper(), 30.0, 0.1).unwrap();
    let last = s.last().unwrap();
    let st = steady_running(&p, 90.89e3).unwrap();
    assert!(
        (last.i_rms_a / st.motor.current_a - 1.0).abs() < 0.003,
        "{} vs {}",
        last.i_rms_a,
        st.motor.current_a
    );
    assert!((last.n_motor_rpm - st.motor.speed_rpm).abs() < 0.2);
    assert!((last.v_belt_mps / st.belt_speed_mps - 1.0).abs() < 0.003);
    assert!((last.power_factor - st.motor.power_factor).abs() < 0.003);
}

#[test]
fn energy_balance_closes_over_a_start() {
    let mut variants = vec![params()];
    let mut p = params();
    p.set_effect(Effect::BeltElasticity {
        stiffness_n_m: 1.9e6,
        damping_ratio: 0.05,
    });
    p.set_effect(Effect::SupplyVoltageSag {
        source_r_ohm: 0.01,
        source_x_ohm: 0.03,
    });
    p.set_effect(Effect::ColdCouplingOil {
        extra_drag: 0.05,
        warmup_tau_s: 60.0,
    });
    p.set_effect(Effect::BreakawayFriction {
        static_factor: 1.3,
        travel_m: 0.1,
    });
    variants.push(p);
    for p in variants {
        let s = simulate_start(&p, &LoadSpec::full_hopper(), 10.0, 0.05).unwrap();
        let e = s.last().unwrap().energy;
        let rel = e.balance_error_j().abs() / e.electrical_in_j;
        assert!(rel < 0.005, "balance error {rel:e} with {:?}", p.effects);
        // source side: source = terminal + source loss + source-inductance energy (0 at rest)
        if e.source_loss_j > 0.0 {
            assert!(((e.source_j - e.source_loss_j) / e.electrical_in_j - 1.0).abs() < 0.005);
        }
    }
}

#[test]
fn locked_rotor_current_and_torque_in_the_dq_model() {
    // hold the rotor (infinite load): a huge resistance keeps the belt stuck, and the
    // motor shaft is held by simulating the dq model at ω = 0 directly
    let p = params();
    let m = Motor::new(&p.motor.datasheet, p.motor.circuit.unwrap());
    let dq = DqModel::new(&m, 0.0, 0.0, 1.0);
    let v = C64::from_polar(525.0 * (2.0f64 / 3.0).sqrt(), std::f64::consts::FRAC_PI_2);
    let mut psi = [C64::new(0.0, 0.0); 3];
    let h = 20e-6;
    let (mut i2, mut tq, mut n) = (0.0, 0.0, 0.0);
    for k in 0..25_000 {
        let f = |ps: &[C64; 3]| dq.eval(ps, v, 0.0).dpsi;
        let k1 = f(&psi);
        let a: [C64; 3] = std::array::from_fn(|j| psi[j] + k1[j] * (0.5 * h));
        let k2 = f(&a);
        let b: [C64; 3] = std::array::from_fn(|j| psi[j] + k2[j] * (0.5 * h));
        let k3 = f(&b);
        let c: [C64; 3] = std::array::from_fn(|j| psi[j] + k3[j] * h);
        let k4 = f(&c);
        for j in 0..3 {
            psi[j] += (k1[j] + k2[j] * 2.0 + k3[j] * 2.0 + k4[j]) * (h / 6.0);
        }
        if k >= 20_000 {
            let e = dq.eval(&psi, v, 0.0);
            i2 += 0.5 * e.i_line.norm_sqr();
            tq += e.torque_nm;
            n += 1.0;
        }
    }
    let i_lr = (i2 / n).sqrt();
    let t_lr = tq / n;
    let t_n = 110e3 / (1490.0 * std::f64::consts::PI / 30.0);
    assert!((i_lr / (7.0 * 147.0) - 1.0).abs() < 0.05, "I_LR = {i_lr}");
    assert!((t_lr / (2.4 * t_n) - 1.0).abs() < 0.05, "T_LR = {t_lr}");
}

#[test]
fn inrush_is_asymmetric_and_above_the_symmetric_peak() {
    let s = simulate_start(&params(), &LoadSpec::full_hopper(), 0.3, 0.001).unwrap();
    let pk = s.last().unwrap().i_peak_a;
    // symmetric locked-rotor peak √2 · 7.0 · 147 A; a DC offset can at most double it
    let sym = 2f64.sqrt() * 7.0 * 147.0;
    assert!(
        pk > 1.1 * sym && pk < 2.0 * sym,
        "peak {pk} vs symmetric {sym}"
    );
    // first-cycle RMS of the order of the locked-rotor current
    let i20 = s.iter().find(|o| o.t_s >= 0.02).unwrap().i_rms_cycle_a;
    assert!(i20 > 0.8 * 7.0 * 147.0, "first-cycle RMS {i20}");
}

#[test]
fn empty_belt_current_and_what_45_a_implies() {
    let i_n = rated_current();
    let mut p = params();
    p.load = LoadSpec::empty(47.01e3);
    let st = steady_running(&p, 0.0).unwrap();
    let i_47 = st.motor.current_a;
    eprintln!(
        "empty belt, 47.01 kN: I = {i_47:.1} A, pf {:.3}, P {:.1} kW",
        st.motor.power_factor,
        st.motor.p_in_w / 1e3
    );
    // 47 kN × 0.68 m/s ≈ 32 kW at the belt: ~30 % load, the current is far above 45 A
    assert!(i_47 > 1.15 * 45.0, "{i_47}");
    // find the resistance that gives 45 A (bisection on the steady state)
    let (mut a, mut b) = (0.0, 47.01e3);
    for _ in 0..50 {
        let m = 0.5 * (a + b);
        p.load.resistance_n = m;
        if steady_running(&p, 0.0).unwrap().motor.current_a < 45.0 {
            a = m
        } else {
            b = m
        }
    }
    eprintln!("45 A needs an empty resistance of {:.1} kN", a / 1e3);
    // the no-load current of this motor is ≈ 0.3 I_N ≈ 45 A: 45 A leaves almost nothing
    let i0 = {
        let m = Motor::new(&p.motor.datasheet, p.motor.circuit.unwrap());
        m.at_slip(m.slip_for_output(0.0).unwrap()).current_a
    };
    assert!(i0 > 0.25 * i_n && i0 < 0.35 * i_n);
    assert!(a < 0.5 * 47.01e3, "45 A implies {a} N");
    // and the physics behind it: pf at 25 % load is below 0.75 (not the seed's 0.85)
    p.load.resistance_n = 0.25 * 110e3 * 0.97 * 0.97 / 0.68;
    assert!(steady_running(&p, 0.0).unwrap().motor.power_factor < 0.75);
}

#[test]
fn oil_temperature_rise_is_slip_energy_over_heat_capacity() {
    let p = params();
    let s = simulate_start(&p, &LoadSpec::full_hopper(), 6.0, 0.01).unwrap();
    let o = s.last().unwrap();
    let e = o.energy;
    let c = p.coupling.heat_capacity_j_k;
    let dt = o.oil_temp_c - p.coupling.ambient_c;
    assert!(((e.coupling_slip_j - e.coupling_cooling_j) / c / dt - 1.0).abs() < 1e-3);
    // slip energy of a start ≥ kinetic energy of the driven side (a slipping coupling
    // loses at least as much as it gives to the inertia it accelerates), plus the slip
    // heat while the belt was held: order 10⁵ J → a few kelvin per start
    let r = 0.41;
    let ke_driven = 0.5 * (0.8 + 0.3) * (o.v_pulley_mps * 91.57 / r).powi(2)
        + 0.5 * (220.0 / (r * r) + 60.0 * 36.0 + 1190.0 * 16.0) * o.v_pulley_mps.powi(2);
    assert!(
        e.coupling_slip_j > ke_driven,
        "{} vs {}",
        e.coupling_slip_j,
        ke_driven
    );
    assert!(dt > 1.0 && dt < 20.0, "ΔT = {dt}");
    assert!(!o.oil_overtemp);
}

#[test]
fn deterministic_and_restorable() {
    let p = params();
    let mut d = Drive::new(&p).unwrap();
    for _ in 0..300 {
        d.step(0.01).unwrap();
    }
    let st = d.state();
    let text = toml::to_string(&st).unwrap();
    let st2: State = toml::from_str(&text).unwrap();
    for _ in 0..100 {
        d.step(0.01).unwrap();
    }
    let a = d.outputs();
    d.restore(&st2).unwrap();
    for _ in 0..100 {
        d.step(0.01).unwrap();
    }
    assert_eq!(a, d.outputs());
    d.reset();
    assert_eq!(d.time_s(), 0.0);
    assert_eq!(d.outputs().v_belt_mps, 0.0);
}

#[test]
fn bad_inputs_are_named_errors() {
    let mut d = Drive::new(&params()).unwrap();
    let e = d
        .set_inputs(&Inputs {
            shear_force_n: Some(f64::NAN),
            ..Default::default()
        })
        .unwrap_err();
    assert!(e.to_string().contains("shear_force_n"));
    let e = d
        .set_inputs(&Inputs {
            voltage_scale: f64::INFINITY,
            ..Default::default()
        })
        .unwrap_err();
    assert!(e.to_string().contains("voltage_scale"));
    assert!(d.step(-1.0).unwrap_err().to_string().contains("h_s"));
    assert!(d.step(f64::NAN).is_err());
    let mut p = params();
    p.conveyor.pulley_diameter_m = 0.0;
    assert!(
        Drive::new(&p)
            .unwrap_err()
            .to_string()
            .contains("conveyor.pulley_diameter_m")
    );
}

#[test]
fn external_shear_and_table_shear() {
    let mut p = params();
    p.load.shear = ShearSpec::External;
    let mut d = Drive::new(&p).unwrap();
    d.set_inputs(&Inputs {
        shear_force_n: Some(90.89e3),
        ..Default::default()
    })
    .unwrap();
    for _ in 0..1500 {
        d.step(0.01).unwrap();
    }
    let a = d.outputs();
    let s = simulate_start(&params(), &LoadSpec::full_hopper(), 15.0, 0.01).unwrap();
    assert!((a.i_rms_a - s.last().unwrap().i_rms_a).abs() < 1e-6);
    assert!((a.f_shear_n - 90.89e3).abs() < 1e-6);
    // a table constant in speed equals the constant shear
    let load = LoadSpec {
        resistance_n: 45.82e3,
        shear: ShearSpec::Table {
            speed_mps: vec![0.0, 1.0],
            force_n: vec![90.89e3, 90.89e3],
        },
        speed_share: 0.0,
    };
    let t = simulate_start(&params(), &load, 15.0, 0.01).unwrap();
    assert!((t.last().unwrap().i_rms_a - a.i_rms_a).abs() < 1e-6);
}

#[test]
fn effects_change_what_they_should() {
    let base = simulate_start(&params(), &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
    // supply sag: terminal voltage drops during the inrush
    let mut p = params();
    p.set_effect(Effect::SupplyVoltageSag {
        source_r_ohm: 0.02,
        source_x_ohm: 0.05,
    });
    let s = simulate_start(&p, &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
    let v_min = s[1..30]
        .iter()
        .map(|o| o.v_line_v)
        .fold(f64::INFINITY, f64::min);
    // |Z_src| I_LR / V_ph ≈ 0.054 × 1000 / 303 ≈ 18 % dip
    assert!(v_min < 0.9 * 525.0 && v_min > 0.6 * 525.0, "{v_min}");
    // meter lag: the reading is smoother (lower peak of the RMS)
    let mut p = params();
    p.set_effect(Effect::MeterLag {
        window_s: 1.0,
        exponential: 0.0,
    });
    let s = simulate_start(&p, &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
    let pk = |v: &[Outputs]| v.iter().map(|o| o.i_rms_a).fold(0.0, f64::max);
    assert!(pk(&s) < 0.7 * pk(&base));
    // magnetizing scale 0.8 → ≈ 1/0.8 more no-load current
    let mut p = params();
    p.load = LoadSpec::empty(0.0);
    let i0 = steady_running(&p, 0.0).unwrap().motor.current_a;
    p.set_effect(Effect::MotorMagnetizing { scale: 0.8 });
    let i1 = steady_running(&p, 0.0).unwrap().motor.current_a;
    assert!((i1 / i0 - 1.25).abs() < 0.06, "{i1} / {i0}");
    // slower delay chamber → later breakaway
    let mut p = params();
    p.set_effect(Effect::CouplingFillDelay {
        tau_s: 6.0,
        initial_fill: 0.5,
    });
    let s = simulate_start(&p, &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
    assert!(time_to(&s, 0.3).unwrap() > time_to(&base, 0.3).unwrap() + 1.0);
    // elastic belt: the pulley leads the belt, spring force oscillates around the load
    let mut p = params();
    p.set_effect(Effect::BeltElasticity {
        stiffness_n_m: 1.9e6,
        damping_ratio: 0.05,
    });
    let s = simulate_start(&p, &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
    let f_max = s.iter().map(|o| o.f_belt_n).fold(0.0, f64::max);
    assert!(f_max > 1.05 * 136.71e3, "{f_max}");
}

#[test]
fn rc_meter_is_a_first_order_lag_of_the_mean_square() {
    // an analog RMS converter with window w: d(ms)/dt = (i² − ms)/(w/2); over output steps
    // of 10 ms the exact discrete lag of the unlagged reading's square must follow it
    // (the unlagged reading is itself a one-cycle RMS: a few % while the current changes
    // within a cycle, far less at steady running)
    let base = simulate_start(&params(), &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
    let mut p = params();
    p.set_effect(Effect::MeterLag {
        window_s: 1.0,
        exponential: 1.0,
    });
    let s = simulate_start(&p, &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
    let a = (-0.01f64 / 0.5).exp();
    let mut ms = 0.0;
    let mut worst: f64 = 0.0;
    for (b, o) in base.iter().zip(&s).skip(1) {
        ms = a * ms + (1.0 - a) * b.i_rms_a.powi(2);
        if o.t_s > 1.0 {
            worst = worst.max((o.i_rms_a / ms.sqrt() - 1.0).abs());
        }
    }
    assert!(worst < 0.03, "worst relative deviation {worst}");
    let (b, o) = (base.last().unwrap(), s.last().unwrap());
    assert!((o.i_rms_a / b.i_rms_a - 1.0).abs() < 0.005);
}

#[test]
fn speed_share_of_the_resistance_acts_while_sliding() {
    // at (close to) nominal belt speed the share costs the same force; at breakaway it is
    // absent, so the belt moves off earlier
    let base = simulate_start(&params(), &LoadSpec::full_hopper(), 10.0, 0.01).unwrap();
    let mut l = LoadSpec::full_hopper();
    l.speed_share = 0.5;
    let s = simulate_start(&params(), &l, 10.0, 0.01).unwrap();
    let (b, o) = (base.last().unwrap(), s.last().unwrap());
    assert!(
        (o.i_rms_a / b.i_rms_a - 1.0).abs() < 0.01,
        "{} vs {}",
        o.i_rms_a,
        b.i_rms_a
    );
    assert!(time_to(&s, 0.01).unwrap() < time_to(&base, 0.01).unwrap());
}

#[test]
fn elastic_belt_oscillates_at_the_two_mass_frequency() {
    let mut p = params();
    let k = 1.9e6;
    p.set_effect(Effect::BeltElasticity {
        stiffness_n_m: k,
        damping_ratio: 0.02,
    });
    let s = simulate_start(&p, &LoadSpec::full_hopper(), 12.0, 0.002).unwrap();
    // The drive side does not swing freely: at running slip the coupling's ∂T/∂ω_t
    // (≈ 130 N·m·s, ≈ 6.5e6 N·s/m at the pulley) ties it to the motor, and the motor's
    // torque–speed slope (≈ 670 N·m·s, ≈ 3.3e7 N·s/m at the pulley) ties the motor to the
    // grid; both corner frequencies (c/m ≈ 120 and 220 rad/s) are far above the belt mode,
    // so the pulley is effectively held at constant speed and the belt + load swings on
    // the spring alone: f = √(k/m_b)/2π (reference-data §8: ≈ 1.5 Hz with the load).
    let m_b = 60.0 * 36.0 + 1190.0 * 16.0;
    let f_hand = (k / m_b).sqrt() / (2.0 * std::f64::consts::PI);
    let f_params = p.belt_mode_hz().unwrap();
    assert!(
        (f_params / f_hand - 1.0).abs() < 1e-9,
        "{f_params} vs {f_hand}"
    );
    // zero crossings of the relative speed after the belt reached full speed
    let rel: Vec<(f64, f64)> = s
        .iter()
        .filter(|o| o.t_s > 6.0)
        .map(|o| (o.t_s, o.v_pulley_mps - o.v_belt_mps))
        .collect();
    let mut cross = Vec::new();
    for w in rel.windows(2) {
        if w[0].1 < 0.0 && w[1].1 >= 0.0 {
            cross.push(w[0].0 - w[0].1 * (w[1].0 - w[0].0) / (w[1].1 - w[0].1));
        }
    }
    assert!(cross.len() >= 4, "{} crossings", cross.len());
    let f = (cross.len() - 1) as f64 / (cross[cross.len() - 1] - cross[0]);
    assert!(
        (f / f_hand - 1.0).abs() < 0.05,
        "f = {f:.3} Hz, hand {f_hand:.3} Hz"
    );
}

#[test]
fn contactor_open_cuts_the_current_and_the_belt_stops() {
    let mut d = Drive::new(&params()).unwrap();
    for _ in 0..800 {
        d.step(0.01).unwrap();
    }
    assert!(d.outputs().v_belt_mps > 0.6);
    let open = Inputs {
        contactor_closed: false,
        ..Default::default()
    };
    d.set_inputs(&open).unwrap();
    d.step(0.001).unwrap();
    let o = d.outputs();
    assert_eq!(o.i_phase_a_a, 0.0);
    assert_eq!(o.torque_em_nm, 0.0);
    // back-EMF right after opening: close to the supply voltage, then decaying
    assert!(
        o.v_line_v > 0.7 * 525.0 && o.v_line_v < 1.05 * 525.0,
        "{}",
        o.v_line_v
    );
    for _ in 0..600 {
        d.step(0.01).unwrap();
    }
    let o = d.outputs();
    // 137 kN against ≈ 2e5 kg equivalent: the belt stops within a fraction of a second
    // and is held (no backward motion)
    assert_eq!(o.v_belt_mps, 0.0);
    assert!(o.v_line_v < 50.0, "residual voltage {}", o.v_line_v);
    let e = o.energy;
    assert!(e.switching_j > 0.0);
    assert!(e.balance_error_j().abs() / e.electrical_in_j < 0.005);
    // closing again is a new inrush
    d.set_inputs(&Inputs::default()).unwrap();
    d.step(0.02).unwrap();
    assert!(d.outputs().i_rms_cycle_a > 5.0 * 147.0);
}
