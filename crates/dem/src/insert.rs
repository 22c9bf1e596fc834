//! Particle factories: size distributions, particle specifications, fill regions and pour
//! sources (seeded, reproducible).

use nalgebra::Vector3;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::geometry::TriMesh;
use crate::material::MaterialId;

type V3 = Vector3<f64>;

/// Distribution of sphere radii (or clump scale factors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SizeDistribution {
    /// One size \[m\] (or scale factor).
    Constant(f64),
    /// Uniform in number between the bounds.
    Uniform {
        /// Smallest \[m\].
        min: f64,
        /// Largest \[m\].
        max: f64,
    },
    /// Discrete sizes with *mass* fractions (a sieve table); sampled by number with
    /// weights ∝ fraction / size³ so that the inserted mass follows the fractions.
    Discrete {
        /// Sizes \[m\].
        sizes: Vec<f64>,
        /// Mass fractions (normalised internally).
        mass_fractions: Vec<f64>,
    },
}

impl SizeDistribution {
    pub(crate) fn validate(&self, field: &str) -> Result<(), Error> {
        let bad = |v: f64, r: &str| Error::InvalidParameter {
            field: field.to_string(),
            value: v,
            reason: r.to_string(),
        };
        match self {
            Self::Constant(r) if !(r.is_finite() && *r > 0.0) => Err(bad(*r, "must be > 0")),
            Self::Uniform { min, max } if !(*min > 0.0 && max >= min && max.is_finite()) => {
                Err(bad(*min, "need 0 < min <= max"))
            }
            Self::Discrete {
                sizes,
                mass_fractions,
            } => {
                if sizes.is_empty() || sizes.len() != mass_fractions.len() {
                    return Err(bad(
                        sizes.len() as f64,
                        "sizes and fractions differ in length",
                    ));
                }
                if sizes.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
                    return Err(bad(0.0, "sizes must be > 0"));
                }
                if mass_fractions.iter().any(|f| !(f.is_finite() && *f >= 0.0))
                    || mass_fractions.iter().sum::<f64>() <= 0.0
                {
                    return Err(bad(0.0, "fractions must be >= 0 with a positive sum"));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// Largest value.
    pub fn max(&self) -> f64 {
        match self {
            Self::Constant(r) => *r,
            Self::Uniform { max, .. } => *max,
            Self::Discrete { sizes, .. } => sizes.iter().copied().fold(0.0, f64::max),
        }
    }

    /// Smallest value.
    pub fn min(&self) -> f64 {
        match self {
            Self::Constant(r) => *r,
            Self::Uniform { min, .. } => *min,
            Self::Discrete { sizes, .. } => sizes.iter().copied().fold(f64::INFINITY, f64::min),
        }
    }

    pub(crate) fn sample<R: Rng>(&self, rng: &mut R) -> f64 {
        match self {
            Self::Constant(r) => *r,
            Self::Uniform { min, max } => {
                if max > min {
                    rng.random_range(*min..*max)
                } else {
                    *min
                }
            }
            Self::Discrete {
                sizes,
                mass_fractions,
            } => {
                let w: Vec<f64> = sizes
                    .iter()
                    .zip(mass_fractions)
                    .map(|(s, f)| f / s.powi(3))
                    .collect();
                let tot: f64 = w.iter().sum();
                let mut u = rng.random::<f64>() * tot;
                for (s, wi) in sizes.iter().zip(&w) {
                    if u < *wi {
                        return *s;
                    }
                    u -= wi;
                }
                *sizes.last().unwrap_or(&1.0)
            }
        }
    }
}

/// The shape of inserted particles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// Spheres with radii from the distribution \[m\].
    Sphere(SizeDistribution),
    /// Clumps of a registered template ([`crate::World::add_clump_template`]), scaled by a
    /// factor drawn from the distribution, randomly oriented.
    Clump {
        /// Template index.
        template: usize,
        /// Scale factor distribution (1 = template size).
        scale: SizeDistribution,
    },
}

/// What to insert.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParticleSpec {
    /// Shape and size.
    pub shape: Shape,
    /// Material of the particle.
    pub material: MaterialId,
}

/// Where to insert.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Region {
    /// Axis-aligned box (min, max corner) \[m\]; whole particles stay inside.
    Box {
        /// Lower corner.
        min: V3,
        /// Upper corner.
        max: V3,
    },
    /// The inside of a closed mesh (all sphere centres inside).
    Mesh(TriMesh),
}

impl Region {
    /// Volume of the region \[m³\].
    pub fn volume_m3(&self) -> f64 {
        match self {
            Region::Box { min, max } => (max - min).product(),
            Region::Mesh(m) => m.volume_m3(),
        }
    }

    /// Whether a point is in the region (box: faces included).
    pub fn contains(&self, x: V3) -> bool {
        match self {
            Region::Box { min, max } => (0..3).all(|k| x[k] >= min[k] && x[k] <= max[k]),
            Region::Mesh(m) => m.contains(x),
        }
    }

    pub(crate) fn bounds(&self) -> (V3, V3) {
        match self {
            Region::Box { min, max } => (*min, *max),
            Region::Mesh(m) => m.bounds(),
        }
    }
    pub(crate) fn validate(&self) -> Result<(), Error> {
        let (lo, hi) = self.bounds();
        if !(0..3).all(|k| lo[k].is_finite() && hi[k].is_finite() && hi[k] > lo[k]) {
            return Err(Error::InvalidParameter {
                field: "region".into(),
                value: 0.0,
                reason: "needs max > min on every axis".into(),
            });
        }
        Ok(())
    }
}

/// A one-off fill: insert up to `count` non-overlapping particles into a region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FillSpec {
    /// Region to fill.
    pub region: Region,
    /// Particle type.
    pub particle: ParticleSpec,
    /// Target number of particles (bodies for clumps).
    pub count: usize,
    /// Initial velocity \[m/s\].
    pub velocity_m_s: V3,
    /// RNG seed (same seed → same particles).
    pub seed: u64,
    /// Random placement attempts per particle before giving up (default 100).
    pub attempts_per_particle: usize,
}

/// What a fill achieved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FillReport {
    /// Particles (bodies) inserted.
    pub inserted: usize,
    /// Mass inserted \[kg\].
    pub mass_kg: f64,
}

/// A fill to a target solid volume fraction of a region (LIGGGHTS `insert/pack` with
/// `volumefraction_region`): random non-overlapping placements until the solid volume in the
/// region is as close to the target as one more particle could bring it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackSpec {
    /// Region to fill; particles already in it (centre inside) count towards the target.
    pub region: Region,
    /// Particle type.
    pub particle: ParticleSpec,
    /// Target solid volume fraction of the region, 0 < φ < 1. Random placement jams near
    /// φ ≈ 0.38 for equal spheres (less next to the region's faces): higher targets end
    /// with [`PackReport::target_reached`] false.
    pub volume_fraction: f64,
    /// Initial velocity \[m/s\].
    pub velocity_m_s: V3,
    /// RNG seed (same seed → same particles).
    pub seed: u64,
    /// Placement attempts (failed ones) in total before giving up; 0: 1000 per particle the
    /// target needs at the smallest size, plus 100 000.
    pub max_attempts: u64,
}

/// What a pack fill achieved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PackReport {
    /// Particles (bodies) inserted.
    pub inserted: usize,
    /// Mass inserted \[kg\].
    pub mass_kg: f64,
    /// Solid volume fraction of the region after the fill (existing particles included).
    pub volume_fraction: f64,
    /// Whether the fill stopped at the target (within half the largest particle's volume
    /// over the region's, or the region already held more), not at `max_attempts`.
    pub target_reached: bool,
}

/// A pour source: inserts particles into a box at a mass rate until a total mass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Source {
    /// Box region (min, max) \[m\].
    pub region: Region,
    /// Particle type.
    pub particle: ParticleSpec,
    /// Mass rate \[kg/s\].
    pub mass_rate_kg_s: f64,
    /// Stop after this mass \[kg\].
    pub total_mass_kg: f64,
    /// Initial velocity \[m/s\].
    pub velocity_m_s: V3,
    /// RNG seed.
    pub seed: u64,
    /// Insert every this many steps (default 100).
    pub interval_steps: u64,
}
