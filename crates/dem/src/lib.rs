//! `dem`: a discrete-element engine for bulk coal on a belt feeder.
//!
//! - Contact law: Hertz–Mindlin (no-slip) with viscous damping from the restitution,
//!   tangential spring history truncated at Coulomb, constant-directional-torque rolling
//!   friction and linear cohesion — reference-data §6, composed from sub-models per material pair
//!   ([`contact`]).
//! - Particles: spheres with size distributions and rigid multi-sphere clumps ([`clump`]).
//! - Walls: triangle meshes (STL), planes, cylinders; prescribed motion and a conveyor
//!   surface velocity; per-wall force and torque every step ([`geometry`]).
//! - Wall force time average over every step, also inside [`World::run`]
//!   ([`World::start_wall_force_average`], [`World::wall_force_average`]).
//! - Wall names kept in checkpoints, so a restarted run finds its walls
//!   ([`World::set_wall_name`], [`World::wall_id`]).
//! - Wall contact history reset on request: the next tangential springs start from zero
//!   ([`World::reset_wall_contact_history`]).
//! - Mass-flow counters through a plane or a mesh, forward and backward (LIGGGHTS
//!   `massflow/mesh`; [`World::add_flow_counter`], [`FlowCount`]).
//! - Insertion: fills by count, fills to a target solid volume fraction (LIGGGHTS
//!   `insert/pack`; [`World::fill_pack`]), pour sources, discharge regions ([`insert`]).
//! - Engine: linked-cell grid + Verlet skin list, cell-ordered storage, rayon parallel with
//!   results bit-identical for any thread count, checkpoint/restart ([`World`]).
//!
//! Units are SI throughout. The crate does no printing and no file I/O except reading
//! STL files.
#![warn(missing_docs)]
#![deny(unsafe_code)]
// `!(x > 0.0)` is used on purpose: it also rejects NaN. Kernels take many scalars.
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    clippy::too_many_arguments,
    clippy::type_complexity
)]

pub mod clump;
pub mod contact;
pub mod deck;
pub mod geometry;
pub mod insert;
pub mod material;
mod world;

pub use clump::ClumpTemplate;
pub use contact::{
    CohesionModel, ContactModel, DampingModel, NormalModel, PairConstants, RollingModel,
    RollingRadius, TangentialModel, hertz_contact_time_s,
};
pub use geometry::{Cylinder, MeshMotion, Plane, TriMesh, sphere_mass_kg, sphere_volume_m3};
pub use insert::{
    FillReport, FillSpec, PackReport, PackSpec, ParticleSpec, Region, Shape, SizeDistribution,
    Source,
};
pub use material::{Interaction, LibraryIds, LibraryVariant, Material, MaterialId, MaterialTable};
pub use world::{
    BodyId, ContactStats, DischargeId, Discharged, Energy, FlowCount, FlowCounterId, FlowSurface,
    PartStats, PhaseTiming, SourceId, TimeStepWarning, Timings, WallForceAverage, WallId,
    WallShape, World, WorldConfig,
};

/// Re-exported vector type (nalgebra).
pub type Vec3 = nalgebra::Vector3<f64>;

/// Errors of the DEM engine. Nothing a user can cause panics; it returns one of these.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A parameter is out of its physical range.
    #[error("invalid {field} = {value}: {reason}")]
    InvalidParameter {
        /// Which field (path-like, e.g. `material 'coal'.poisson_ratio`).
        field: String,
        /// The offending value.
        value: f64,
        /// What is allowed.
        reason: String,
    },
    /// A material id not in the table.
    #[error("unknown material id {0}")]
    UnknownMaterial(usize),
    /// A material pair without interaction.
    #[error("no interaction defined for the material pair {0} - {1}")]
    MissingInteraction(String, String),
    /// A wall id not in the world.
    #[error("unknown wall id {0}")]
    UnknownWall(u32),
    /// No wall has this name ([`World::set_wall_name`]).
    #[error("no wall named '{0}'")]
    UnknownWallName(String),
    /// A clump template id not in the world.
    #[error("unknown clump template {0}")]
    UnknownTemplate(usize),
    /// A particle id not in the world.
    #[error("unknown particle id {0}")]
    UnknownParticle(u64),
    /// Mesh problems (STL parse, degenerate triangles).
    #[error("mesh: {0}")]
    Mesh(String),
    /// Reading a geometry file failed.
    #[error("io: {0}")]
    Io(String),
    /// A checkpoint could not be written or read.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// Thread pool creation failed.
    #[error("thread pool: {0}")]
    Threads(String),
}
