//! The models exported as FMUs.

pub mod load_surrogate;

pub use load_surrogate::LoadSurrogate;
