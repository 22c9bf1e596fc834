//! Feeder drive model: supply, 110 kW induction motor (double-cage equivalent circuit and
//! dynamic dq model), Voith constant-fill fluid coupling with delay chamber, gearbox, pulley,
//! belt and load. Pure physics: no I/O, no printing. SI units inside, units in names.
#![warn(missing_docs)]
#![deny(unsafe_code)]

pub mod error;
pub mod motor;

pub use error::{Error, Result};
