//! Print the dq-model eigenvalues at standstill and at synchronous speed:
//! `cargo run --release -p drivetrain --example eigen`.
use drivetrain::{Motor, MotorDatasheet, dq::DqModel, fit_datasheet};

fn main() {
    let ds = MotorDatasheet::default();
    let m = Motor::new(&ds, fit_datasheet(&ds).unwrap().circuit);
    let dq = DqModel::new(&m, 0.0, 0.0, 1.0);
    for w in [
        0.0,
        0.5 * m.omega_sync(),
        0.99 * m.omega_sync(),
        m.omega_sync(),
    ] {
        let a = dq.system_matrix(w);
        let ev = a.eigenvalues().expect("eigenvalues");
        let s: Vec<String> = ev
            .iter()
            .map(|e| format!("{:.1}{:+.1}j", e.re, e.im))
            .collect();
        println!("ω_m = {w:6.1} rad/s: {}", s.join(", "));
    }
    println!("max |λ| = {:.1} 1/s", dq.max_eigen_magnitude());
}
