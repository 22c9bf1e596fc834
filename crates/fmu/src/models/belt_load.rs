//! The belt-load interface that both load FMUs (FeederLoadSurrogate, FeederLoadDEM) export
//! and every master (`feeder_cosim`, the SSP packages) connects to the drive: the belt speed
//! in, the shear force out, under the same names and value references.

/// Input: belt speed \[m/s\] (FeederDrive's output of the same name).
pub const BELT_SPEED: &str = "belt_speed_mps";
/// Its value reference.
pub const BELT_SPEED_VR: u32 = 1;
/// Output: horizontal shear force of the material on the belt \[N\] (FeederDrive's input
/// `belt_shear_force_n`).
pub const SHEAR_FORCE: &str = "shear_force_n";
/// Its value reference.
pub const SHEAR_FORCE_VR: u32 = 10;
/// The connectors of a belt load, input first.
pub const CONNECTORS: [&str; 2] = [BELT_SPEED, SHEAR_FORCE];
