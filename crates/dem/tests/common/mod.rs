//! Helpers shared by the dem crate's integration tests: bit fingerprints of a world, the
//! LIGGGHTS runner of the peer comparisons and their statistics.
// each test binary compiles this module and uses only part of it
#![allow(dead_code)]

pub mod coal;
pub mod liggghts;
pub mod stats;

use dem::World;

/// Every sphere's id, position, velocity and angular velocity as bits: two worlds with equal
/// fingerprints are bit-identical.
pub fn fingerprint(w: &World) -> Vec<u64> {
    let mut v = vec![];
    for i in 0..w.sphere_count() {
        v.push(w.ids()[i]);
        for k in 0..3 {
            v.push(w.positions()[i][k].to_bits());
            v.push(w.velocities()[i][k].to_bits());
            v.push(w.angular_velocities()[i][k].to_bits());
        }
    }
    v
}
