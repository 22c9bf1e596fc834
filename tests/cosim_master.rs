//! The co-simulation master (crates/feeder-cosim) on the in-process drive: macro-step convergence,
//! energy balance across the interface, ordering and extrapolation variants.
//! Tolerances: < 1 % on halving the step and across the interface; work = force ×
//! belt travel for a constant force (mechanics, computed here from the trace).

use std::sync::OnceLock;

use feeder::startup::{RunFigures, figures};
use feeder_cosim::{
    self as cosim, BeltLoad, CoSimRun, ConstantLoad, DriveSetup, Extrapolation, InProcessDrive,
    MasterOptions, Scheme, SurrogateLoad,
};

/// Site shear force (reference-data §4) and the seed's conveyor resistance (reference-data §3), N.
const SHEAR_N: f64 = 90.89e3;
const RESISTANCE_N: f64 = 45.82e3;

fn params() -> drivetrain::DriveParams {
    static P: OnceLock<drivetrain::DriveParams> = OnceLock::new();
    P.get_or_init(|| {
        let mut p = drivetrain::DriveParams::default();
        p.resolve().unwrap();
        p
    })
    .clone()
}

fn setup(load_mass_kg_m: f64, resistance_n: f64) -> DriveSetup {
    DriveSetup {
        params: params(),
        resistance_n,
        load_mass_kg_m,
    }
}

fn run(load: &mut dyn BeltLoad, s: &DriveSetup, o: MasterOptions) -> CoSimRun {
    let mut d = InProcessDrive::new(s).unwrap();
    cosim::run(&mut d, load, &o, None).unwrap()
}

/// The site-level table (`models/load_surrogate_site.toml`): a Coulomb plateau at the site's
/// 90.89 kN with 1.25 × at standstill — a known analytic shape for checking the master's
/// mechanics, whatever DEM-tabulated curve is the shipped default.
fn surrogate() -> SurrogateLoad {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/load_surrogate_site.toml"
    );
    SurrogateLoad::load(Some(std::path::Path::new(p)), false).unwrap()
}

fn opts(h: f64, t_end: f64) -> MasterOptions {
    MasterOptions {
        macro_step_s: h,
        t_end_s: t_end,
        ..MasterOptions::default()
    }
}

fn fig(r: &CoSimRun) -> RunFigures {
    let p = params();
    figures(
        r,
        p.motor.datasheet.rated_current_a,
        p.conveyor.nominal_speed_mps,
    )
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

#[test]
fn halving_the_macro_step_changes_the_figures_by_less_than_one_percent() {
    let s = setup(1190.0, RESISTANCE_N);
    let a = fig(&run(
        &mut surrogate(),
        &s,
        opts(cosim::DEFAULT_MACRO_STEP_S, 10.0),
    ));
    let b = fig(&run(
        &mut surrogate(),
        &s,
        opts(cosim::DEFAULT_MACRO_STEP_S / 2.0, 10.0),
    ));
    assert!(rel(a.inrush_peak_rms_a, b.inrush_peak_rms_a) < 0.01);
    assert!(rel(a.full_speed_s.unwrap(), b.full_speed_s.unwrap()) < 0.01);
    assert!(rel(a.breakaway_s.unwrap(), b.breakaway_s.unwrap()) < 0.01);
    assert!(rel(a.current_a, b.current_a) < 0.01);
    // a step 10x too coarse is visibly worse in the breakaway (the check can fail)
    let c = fig(&run(&mut surrogate(), &s, opts(0.05, 10.0)));
    assert!(
        rel(c.breakaway_s.unwrap(), b.breakaway_s.unwrap())
            > rel(a.breakaway_s.unwrap(), b.breakaway_s.unwrap())
    );
}

#[test]
fn belt_work_on_the_shear_equals_the_work_the_load_absorbs() {
    // surrogate: the drive integrates F·v at its sub-steps, the master integrates what the
    // load sees (its force × the speed it was given) at the communication points
    let s = setup(1190.0, RESISTANCE_N);
    let r = run(
        &mut surrogate(),
        &s,
        opts(cosim::DEFAULT_MACRO_STEP_S, 10.0),
    );
    let l = r.last();
    assert!(l.e_load_j > 1e5, "the belt moved: {} J", l.e_load_j);
    let err = r.interface_energy_error().unwrap();
    assert!(err.abs() < 0.01, "interface energy error {err}");
    // mechanics: once sliding the surrogate gives 90.89 kN, so the work is 90.89 kN × travel
    // (the 1.25× breakaway level acts only over the first 0.02 m/s, millimetres of travel)
    let w = SHEAR_N * l.drive.x_belt_m;
    assert!(rel(l.e_load_j, w) < 0.01, "{} vs {w}", l.e_load_j);
    // constant force: W = F·x on both sides
    let f = 60e3;
    let r = run(
        &mut ConstantLoad { force_n: f },
        &s,
        opts(cosim::DEFAULT_MACRO_STEP_S, 8.0),
    );
    let l = r.last();
    assert!(rel(l.drive.e_shear_j, f * l.drive.x_belt_m) < 1e-3);
    assert!(rel(l.e_load_j, f * l.drive.x_belt_m) < 0.01);
}

#[test]
fn jacobi_and_extrapolation_agree_with_gauss_seidel() {
    let s = setup(1190.0, RESISTANCE_N);
    let gs = fig(&run(&mut surrogate(), &s, opts(2e-3, 10.0)));
    for (scheme, ex) in [
        (Scheme::Jacobi, Extrapolation::Hold),
        (Scheme::GaussSeidel, Extrapolation::Linear),
        (Scheme::Jacobi, Extrapolation::Linear),
    ] {
        let o = MasterOptions {
            scheme,
            extrapolation: ex,
            ..opts(2e-3, 10.0)
        };
        let f = fig(&run(&mut surrogate(), &s, o));
        assert!(rel(f.current_a, gs.current_a) < 0.01, "{scheme:?} {ex:?}");
        assert!(rel(f.full_speed_s.unwrap(), gs.full_speed_s.unwrap()) < 0.01);
    }
}

#[test]
fn standstill_force_holds_the_belt_until_the_drive_exceeds_it() {
    // the belt stays at rest while resistance + the load's static shear exceed what the
    // filling coupling transmits; it breaks away later under a higher static shear
    let s = setup(1190.0, RESISTANCE_N);
    let sur = fig(&run(&mut surrogate(), &s, opts(2e-3, 8.0)));
    let constant = fig(&run(
        &mut ConstantLoad { force_n: SHEAR_N },
        &s,
        opts(2e-3, 8.0),
    ));
    assert!(sur.breakaway_s.unwrap() > constant.breakaway_s.unwrap() + 0.1);
    assert!(rel(sur.shear_peak_n, 1.25 * SHEAR_N) < 1e-6);
    // running: same force, same current (the table's dynamic level is 90.89 kN)
    assert!(rel(sur.current_a, constant.current_a) < 0.002);
}

#[test]
fn bad_master_options_are_errors_naming_the_option() {
    let s = setup(1190.0, RESISTANCE_N);
    let mut d = InProcessDrive::new(&s).unwrap();
    for (o, name) in [
        (opts(-1.0, 1.0), "--macro-step"),
        (opts(f64::NAN, 1.0), "--macro-step"),
        (opts(1e-3, 0.0), "--t-end"),
    ] {
        let e = cosim::run(&mut d, &mut surrogate(), &o, None).unwrap_err();
        assert!(e.to_string().contains(name), "{e}");
    }
    let e = cosim::run(
        &mut d,
        &mut ConstantLoad { force_n: -1.0 },
        &opts(1e-3, 1.0),
        None,
    )
    .unwrap_err();
    assert!(e.to_string().contains(">= 0"), "{e}");
}

#[test]
fn step_rejection_splits_the_breakaway_and_keeps_the_grid() {
    // the site-level table falls from 1.25 × 90.89 kN at standstill to 90.89 kN over the
    // first 0.02 m/s: ≈ 23 kN within a few macro steps of the breakaway
    let s = setup(1190.0, RESISTANCE_N);
    let h = cosim::DEFAULT_MACRO_STEP_S;
    let fixed = run(&mut surrogate(), &s, opts(h, 8.0));
    let jump = 500.0;
    let o = MasterOptions {
        reject_force_jump_n: Some(jump),
        ..opts(h, 8.0)
    };
    let r = run(&mut surrogate(), &s, o);
    assert!(r.rejected > 0, "the breakaway jump is rejected");
    assert!(r.sub_steps > r.steps && r.smallest_step_s < h);
    assert!(r.smallest_step_s >= h / f64::from(1u32 << cosim::MAX_HALVINGS) * (1.0 - 1e-12));
    // the samples stay on the macro grid and are as many as with the fixed step
    assert_eq!(r.samples.len(), fixed.samples.len());
    for (k, x) in r.samples.iter().enumerate() {
        assert!(
            (x.t_s - k as f64 * h).abs() < 1e-9,
            "sample {k} at {}",
            x.t_s
        );
    }
    // the force seen at the grid moves by no more than the jump per accepted step: at most
    // 2^MAX_HALVINGS of them per macro step
    let worst = r
        .samples
        .windows(2)
        .map(|w| (w[1].f_load_n - w[0].f_load_n).abs())
        .fold(0.0, f64::max);
    assert!(
        worst <= jump * f64::from(1u32 << cosim::MAX_HALVINGS),
        "{worst}"
    );
    // the fixed 2 ms step is converged (< 1 % on halving), so rejection moves the figures by
    // less than that; energy still balances across the interface
    let (a, b) = (fig(&fixed), fig(&r));
    assert!(rel(a.current_a, b.current_a) < 0.01);
    assert!(rel(a.full_speed_s.unwrap(), b.full_speed_s.unwrap()) < 0.01);
    assert!(rel(a.breakaway_s.unwrap(), b.breakaway_s.unwrap()) < 0.01);
    assert!(r.interface_energy_error().unwrap().abs() < 0.01);
    // a load without a jump above the threshold: nothing rejected, the fixed-step run to
    // the bit
    let o = MasterOptions {
        reject_force_jump_n: Some(1.0),
        ..opts(h, 3.0)
    };
    let c = run(&mut ConstantLoad { force_n: SHEAR_N }, &s, o);
    let f = run(&mut ConstantLoad { force_n: SHEAR_N }, &s, opts(h, 3.0));
    assert_eq!(c.rejected, 0);
    assert!(
        c.samples
            .iter()
            .zip(&f.samples)
            .all(|(x, y)| x.drive.i_rms_a.to_bits() == y.drive.i_rms_a.to_bits())
    );
}

#[test]
fn step_rejection_needs_states_and_a_positive_jump() {
    /// A load that cannot save its state.
    struct NoState;
    impl BeltLoad for NoState {
        fn describe(&self) -> String {
            "stateless test load".into()
        }
        fn initialize(&mut self, _: f64, _: f64) -> Result<f64, cosim::CoSimError> {
            Ok(0.0)
        }
        fn step(&mut self, _: f64, _: f64, _: f64) -> Result<f64, cosim::CoSimError> {
            Ok(0.0)
        }
    }
    let s = setup(1190.0, RESISTANCE_N);
    let mut d = InProcessDrive::new(&s).unwrap();
    let o = MasterOptions {
        reject_force_jump_n: Some(100.0),
        ..opts(2e-3, 0.1)
    };
    let e = cosim::run(&mut d, &mut NoState, &o, None).unwrap_err();
    assert!(e.to_string().contains("cannot save its state"), "{e}");
    for bad in [0.0, -5.0, f64::NAN] {
        let o = MasterOptions {
            reject_force_jump_n: Some(bad),
            ..opts(2e-3, 0.1)
        };
        let e = cosim::run(&mut d, &mut surrogate(), &o, None).unwrap_err();
        assert!(e.to_string().contains("--check-rejection"), "{e}");
    }
}
