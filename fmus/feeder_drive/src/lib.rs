//! The `FeederDrive` FMU binary: exports the FMI 2.0 and the FMI 3.0 Co-Simulation functions
//! of [`fmu::models::DriveModel`] (the two sets have different names, so one library serves
//! both `FeederDrive.fmu` and `FeederDrive_fmi3.fmu`). Built and zipped by `feeder fmu build`.
fmu::export_fmi2!(fmu::models::DriveModel);
fmu::export_fmi3!(fmu::models::DriveModel);
