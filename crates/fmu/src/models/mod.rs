//! The models exported as FMUs.

pub mod belt_load;
pub mod drive;
pub mod load_surrogate;

pub use drive::DriveModel;
pub use load_surrogate::LoadSurrogate;
