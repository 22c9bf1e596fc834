//! The `FeederDrive` FMU binary: exports the FMI 2.0 Co-Simulation functions of
//! [`fmu::models::DriveModel`]. Built and zipped by `feeder fmu build`.
fmu::export_fmi2!(fmu::models::DriveModel);
