//! Multi-sphere (composite) particles: rigid clumps of possibly overlapping spheres.
//!
//! Mass properties are those of the *union* of the spheres (overlaps counted once):
//! exact (sphere masses + parallel-axis theorem) when no two spheres overlap, otherwise by
//! midpoint voxel integration of the union on a fixed grid (deterministic, no RNG; error
//! ≈ 0.1 % at the default resolution). The template is stored in its principal frame.

use nalgebra::{Matrix3, SymmetricEigen, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::Error;

type V3 = Vector3<f64>;

/// A rigid clump shape, in its principal body frame (origin at the centre of mass, axes
/// along the principal axes of inertia).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClumpTemplate {
    /// Sphere centres in the body frame \[m\].
    pub offsets_m: Vec<V3>,
    /// Sphere radii \[m\].
    pub radii_m: Vec<f64>,
    /// Volume of the union \[m³\].
    pub volume_m3: f64,
    /// Principal moments of inertia per unit density \[m⁵\] (multiply by ρ for kg m²).
    pub inertia_per_density_m5: V3,
    /// Rotation from the frame the spheres were given in to the principal frame.
    pub input_to_body: UnitQuaternion<f64>,
    /// Centre of mass in the input frame \[m\].
    pub com_input_m: V3,
}

/// Voxels along the longest bounding-box side for overlapping clumps.
pub const DEFAULT_VOXELS: usize = 160;

impl ClumpTemplate {
    /// A clump from sphere centres (any frame) and radii.
    pub fn new(centres_m: &[V3], radii_m: &[f64]) -> Result<Self, Error> {
        Self::with_resolution(centres_m, radii_m, DEFAULT_VOXELS)
    }

    /// Same with a chosen voxel resolution (along the longest side).
    pub fn with_resolution(
        centres_m: &[V3],
        radii_m: &[f64],
        voxels: usize,
    ) -> Result<Self, Error> {
        if centres_m.is_empty() || centres_m.len() != radii_m.len() {
            return Err(Error::InvalidParameter {
                field: "clump.spheres".into(),
                value: centres_m.len() as f64,
                reason: format!(
                    "need >= 1 sphere and as many radii ({}) as centres",
                    radii_m.len()
                ),
            });
        }
        for (k, &r) in radii_m.iter().enumerate() {
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::InvalidParameter {
                    field: format!("clump.radii[{k}]"),
                    value: r,
                    reason: "must be > 0".into(),
                });
            }
        }
        let n = centres_m.len();
        let mut overlap = false;
        for a in 0..n {
            for b in a + 1..n {
                if (centres_m[a] - centres_m[b]).norm() < radii_m[a] + radii_m[b] {
                    overlap = true;
                }
            }
        }
        // volume, first and second moments about the input origin (per unit density)
        let (vol, first, second) = if !overlap {
            let mut vol = 0.0;
            let mut first = V3::zeros();
            let mut second = Matrix3::zeros(); // ∫ x xᵀ dV
            for (c, &r) in centres_m.iter().zip(radii_m) {
                let v = crate::geometry::sphere_volume_m3(r);
                vol += v;
                first += c * v;
                second += c * c.transpose() * v + Matrix3::identity() * (v * r * r / 5.0);
            }
            (vol, first, second)
        } else {
            voxel_moments(centres_m, radii_m, voxels.max(8))
        };
        let com = first / vol;
        let second_c = second - com * com.transpose() * vol;
        // inertia tensor I = tr(S) 1 − S
        let inertia = Matrix3::identity() * second_c.trace() - second_c;
        let eig = SymmetricEigen::new(inertia);
        let mut axes = eig.eigenvectors;
        if axes.determinant() < 0.0 {
            axes.column_mut(2).neg_mut();
        }
        let rot = nalgebra::Rotation3::from_matrix_unchecked(axes);
        let input_to_body = UnitQuaternion::from_rotation_matrix(&rot).inverse();
        let offsets_m = centres_m
            .iter()
            .map(|c| input_to_body * (c - com))
            .collect();
        Ok(Self {
            offsets_m,
            radii_m: radii_m.to_vec(),
            volume_m3: vol,
            inertia_per_density_m5: eig.eigenvalues,
            input_to_body,
            com_input_m: com,
        })
    }

    /// Mass \[kg\] at density ρ.
    pub fn mass_kg(&self, density_kg_m3: f64) -> f64 {
        self.volume_m3 * density_kg_m3
    }

    /// Principal moments of inertia \[kg m²\] at density ρ.
    pub fn inertia_kg_m2(&self, density_kg_m3: f64) -> V3 {
        self.inertia_per_density_m5 * density_kg_m3
    }

    /// Radius of the bounding sphere about the centre of mass \[m\].
    pub fn bounding_radius_m(&self) -> f64 {
        self.offsets_m
            .iter()
            .zip(&self.radii_m)
            .map(|(o, r)| o.norm() + r)
            .fold(0.0, f64::max)
    }

    /// The same shape scaled by `s` (lengths × s).
    pub fn scaled(&self, s: f64) -> Self {
        Self {
            offsets_m: self.offsets_m.iter().map(|o| o * s).collect(),
            radii_m: self.radii_m.iter().map(|r| r * s).collect(),
            volume_m3: self.volume_m3 * s.powi(3),
            inertia_per_density_m5: self.inertia_per_density_m5 * s.powi(5),
            input_to_body: self.input_to_body,
            com_input_m: self.com_input_m * s,
        }
    }
}

fn voxel_moments(c: &[V3], r: &[f64], voxels: usize) -> (f64, V3, Matrix3<f64>) {
    let mut lo = V3::repeat(f64::INFINITY);
    let mut hi = V3::repeat(f64::NEG_INFINITY);
    for (p, &rr) in c.iter().zip(r) {
        lo = lo.inf(&(p - V3::repeat(rr)));
        hi = hi.sup(&(p + V3::repeat(rr)));
    }
    let ext = hi - lo;
    let h = ext.max() / voxels as f64;
    let nx = (ext.x / h).ceil() as usize;
    let ny = (ext.y / h).ceil() as usize;
    let nz = (ext.z / h).ceil() as usize;
    let dv = h * h * h;
    let r2: Vec<f64> = r.iter().map(|x| x * x).collect();
    let mut vol = 0.0;
    let mut first = V3::zeros();
    let mut second = Matrix3::zeros();
    for iz in 0..nz {
        let z = lo.z + (iz as f64 + 0.5) * h;
        for iy in 0..ny {
            let y = lo.y + (iy as f64 + 0.5) * h;
            // accumulate a row, then add (keeps the sums accurate)
            let mut rv = 0.0;
            let mut rx = 0.0;
            let mut rxx = 0.0;
            for ix in 0..nx {
                let x = lo.x + (ix as f64 + 0.5) * h;
                let p = V3::new(x, y, z);
                if c.iter()
                    .zip(&r2)
                    .any(|(q, &rr)| (p - q).norm_squared() <= rr)
                {
                    rv += 1.0;
                    rx += x;
                    rxx += x * x;
                }
            }
            if rv > 0.0 {
                vol += rv * dv;
                first += V3::new(rx, y * rv, z * rv) * dv;
                let s = Matrix3::new(
                    rxx,
                    rx * y,
                    rx * z,
                    rx * y,
                    rv * y * y,
                    rv * y * z,
                    rx * z,
                    rv * y * z,
                    rv * z * z,
                );
                // voxel self-inertia h²/12 on the diagonal
                second += (s + Matrix3::identity() * (rv * h * h / 12.0)) * dv;
            }
        }
    }
    (vol, first, second)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separated_dumbbell_is_exact() {
        let r = 0.01;
        let t = ClumpTemplate::new(
            &[V3::new(-0.02, 0.0, 0.0), V3::new(0.02, 0.0, 0.0)],
            &[r, r],
        )
        .unwrap();
        let v1 = crate::geometry::sphere_volume_m3(r);
        let i_own = 0.4 * v1 * r * r;
        let mut i = t.inertia_per_density_m5.as_slice().to_vec();
        i.sort_by(f64::total_cmp);
        assert!((i[0] - 2.0 * i_own).abs() < 1e-12 * i[0]);
        let i_perp = 2.0 * (i_own + v1 * 0.02 * 0.02);
        assert!((i[1] - i_perp).abs() < 1e-9 * i_perp);
        assert!((i[2] - i_perp).abs() < 1e-9 * i_perp);
    }
}
