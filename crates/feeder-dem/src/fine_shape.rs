//! The particle shapes of the fine (shear-zone) layer, `[dem] fine_particles`: spheres and
//! three rigid clump shapes of equal spheres.

use dem::Vec3;
use serde::{Deserialize, Serialize};

/// The coal clump of the fine layer at sphere radius `r_m`: three overlapping spheres of
/// radius r with centres on an equilateral triangle of circumradius 0.5·r (bounding radius
/// 1.5·r, aspect 3 : 2.87 : 2). An assumed shape: the seed (Fig 30) recommends composite
/// particles for coal without giving one.
pub fn coal_clump(r_m: f64) -> Result<dem::ClumpTemplate, dem::Error> {
    FineShape::Clumps.template(r_m)
}

/// The shape of the fine (shear-zone) particles, `[dem] fine_particles`. Every clump is
/// rigid, made of equal spheres of the fine radius R, and an assumed shape: the seed (Fig 30)
/// recommends composite particles for coal without giving one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FineShape {
    /// Single spheres (default).
    #[default]
    Spheres,
    /// `"clumps"`: three spheres on an equilateral triangle of circumradius 0.5·R (bounding
    /// radius 1.5·R, aspect 3 : 2.87 : 2; nearly convex).
    Clumps,
    /// `"tetra-clumps"`: four spheres on the vertices of a regular tetrahedron of circumradius
    /// 0.75·R (centres 1.22·R apart, bounding radius 1.75·R): a blocky grain with dimples
    /// between the lobes, for interlocking.
    TetraClumps,
    /// `"rod-clumps"`: three spheres in a line, centres R apart (length 4·R, aspect 2,
    /// bounding radius 2·R): an elongated grain.
    RodClumps,
}

impl FineShape {
    /// Every shape, in the order of [`Self::key`]'s list.
    pub const ALL: [FineShape; 4] = [
        FineShape::Spheres,
        FineShape::Clumps,
        FineShape::TetraClumps,
        FineShape::RodClumps,
    ];

    /// The `[dem] fine_particles` value.
    pub fn key(self) -> &'static str {
        // the scenario checks `[dem] fine_particles` against the same list
        let [spheres, clumps, tetra, rod] = feeder_model::dem_table::FINE_PARTICLE_KEYS;
        match self {
            FineShape::Spheres => spheres,
            FineShape::Clumps => clumps,
            FineShape::TetraClumps => tetra,
            FineShape::RodClumps => rod,
        }
    }

    /// The keys, quoted and comma-separated, for error messages.
    pub fn key_list() -> String {
        Self::ALL.map(|s| format!("{:?}", s.key())).join(", ")
    }

    /// The value of the old boolean setting `fine_clumps` this shape had before the other
    /// shapes existed (`None` for those): the fingerprint and the fill key write it, so the
    /// runs recorded and the fills cached before keep their identity.
    pub fn legacy_fine_clumps(self) -> Option<bool> {
        match self {
            FineShape::Spheres => Some(false),
            FineShape::Clumps => Some(true),
            _ => None,
        }
    }

    /// The shape of a `[dem] fine_particles` value (`None` for an unknown one).
    pub fn from_key(k: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.key() == k)
    }

    /// The shape in words, for reports.
    pub fn text(self) -> &'static str {
        match self {
            FineShape::Spheres => "spheres",
            FineShape::Clumps => "3-sphere clumps",
            FineShape::TetraClumps => "4-sphere tetrahedral clumps",
            FineShape::RodClumps => "3-sphere rods",
        }
    }

    /// Whether the particles are clumps.
    pub fn is_clump(self) -> bool {
        self != FineShape::Spheres
    }

    /// Spheres per particle.
    pub fn spheres(self) -> usize {
        self.centres(1.0).len()
    }

    /// Bounding radius of one particle over the sphere radius.
    pub fn bounding_factor(self) -> f64 {
        match self {
            FineShape::Spheres => 1.0,
            FineShape::Clumps => 1.5,
            FineShape::TetraClumps => 1.75,
            FineShape::RodClumps => 2.0,
        }
    }

    /// Sphere centres at sphere radius `r_m` (any frame).
    fn centres(self, r_m: f64) -> Vec<Vec3> {
        match self {
            FineShape::Spheres => vec![Vec3::zeros()],
            FineShape::Clumps => {
                let c = 0.5 * r_m;
                (0..3)
                    .map(|k| {
                        let a = std::f64::consts::TAU * k as f64 / 3.0;
                        Vec3::new(c * a.cos(), c * a.sin(), 0.0)
                    })
                    .collect()
            }
            FineShape::TetraClumps => {
                // vertices (±1, ±1, ±1) with an even number of minus signs: circumradius √3
                let c = 0.75 * r_m / 3f64.sqrt();
                [
                    (1.0, 1.0, 1.0),
                    (1.0, -1.0, -1.0),
                    (-1.0, 1.0, -1.0),
                    (-1.0, -1.0, 1.0),
                ]
                .into_iter()
                .map(|(x, y, z)| Vec3::new(c * x, c * y, c * z))
                .collect()
            }
            FineShape::RodClumps => (-1..=1)
                .map(|k| Vec3::new(k as f64 * r_m, 0.0, 0.0))
                .collect(),
        }
    }

    /// The clump template at sphere radius `r_m` (for spheres: one sphere).
    pub fn template(self, r_m: f64) -> Result<dem::ClumpTemplate, dem::Error> {
        let c = self.centres(r_m);
        dem::ClumpTemplate::new(&c, &vec![r_m; c.len()])
    }
}
