//! The `FeederLoadSurrogate` FMU binary: exports the FMI 2.0 and FMI 3.0 Co-Simulation
//! functions of [`fmu::models::LoadSurrogate`] (the same library serves
//! `FeederLoadSurrogate.fmu` and `FeederLoadSurrogate_fmi3.fmu`). Built and zipped by
//! `feeder fmu build`.
fmu::export_fmi2!(fmu::models::LoadSurrogate);
fmu::export_fmi3!(fmu::models::LoadSurrogate);
