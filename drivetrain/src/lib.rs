//! drivetrain crate (under construction).
#![warn(missing_docs)]
