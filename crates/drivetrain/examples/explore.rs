//! Print a DOL start (full hopper) every 0.5 s: `cargo run --release -p drivetrain --example explore`.
use drivetrain::{DriveParams, LoadSpec, simulate_start, steady_running};

fn main() {
    let mut p = DriveParams::default();
    p.resolve().unwrap();
    let args: Vec<String> = std::env::args().collect();
    let shear: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(90.89e3);
    let res: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(45.82e3);
    let load = LoadSpec {
        resistance_n: res,
        shear: drivetrain::ShearSpec::Constant { force_n: shear },
        speed_share: 0.0,
    };
    let t0 = std::time::Instant::now();
    let s = simulate_start(&p, &load, 30.0, 0.01).unwrap();
    eprintln!("wall {:?}", t0.elapsed());
    for o in s.iter().step_by(25) {
        println!(
            "t {:5.2} I {:7.1} pk {:7.1} n {:7.1} slip {:.3} fill {:.3} v {:.4} Tem {:7.1} Tc {:7.1} P {:6.1} pf {:.3} oil {:.2} stuck {}",
            o.t_s,
            o.i_rms_a,
            o.i_peak_a,
            o.n_motor_rpm,
            o.coupling_slip,
            o.coupling_fill,
            o.v_belt_mps,
            o.torque_em_nm,
            o.torque_coupling_nm,
            o.p_w / 1e3,
            o.power_factor,
            o.oil_temp_c,
            o.stuck
        );
    }
    let e = s.last().unwrap().energy;
    println!(
        "{e:?}\nbalance err {} J of {} J",
        e.balance_error_j(),
        e.electrical_in_j
    );
    p.load = load.clone();
    println!("{:?}", steady_running(&p, shear).unwrap());
}
