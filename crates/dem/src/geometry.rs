//! Wall geometry: triangle meshes (STL import), infinite planes and cylinders, prescribed
//! mesh motion, and the closest-feature query used by particle–wall contacts.

use std::collections::HashMap;

use nalgebra::{Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::Error;

type V3 = Vector3<f64>;

/// Mass of a sphere of density `rho_kg_m3` and radius `r_m` \[kg\], `ρ·4/3·π·r³`.
pub fn sphere_mass_kg(rho_kg_m3: f64, r_m: f64) -> f64 {
    rho_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * r_m.powi(3)
}

/// Volume of a sphere of radius `r_m` \[m³\].
pub fn sphere_volume_m3(r_m: f64) -> f64 {
    sphere_mass_kg(1.0, r_m)
}

/// A triangle mesh with welded vertices (shared edges and vertices have one index each, so
/// edge/vertex contacts on them are counted once).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TriMesh {
    /// Vertex positions \[m\].
    pub vertices: Vec<V3>,
    /// Triangles as vertex indices (counter-clockwise seen from the contact side for
    /// one-sided use; contacts are two-sided).
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// A mesh from vertices and triangles; checks indices and degenerate triangles.
    pub fn new(vertices: Vec<V3>, triangles: Vec<[u32; 3]>) -> Result<Self, Error> {
        for (k, t) in triangles.iter().enumerate() {
            for &v in t {
                if v as usize >= vertices.len() {
                    return Err(Error::Mesh(format!(
                        "triangle {k} refers to vertex {v}, mesh has {}",
                        vertices.len()
                    )));
                }
            }
            let (a, b, c) = (
                vertices[t[0] as usize],
                vertices[t[1] as usize],
                vertices[t[2] as usize],
            );
            if (b - a).cross(&(c - a)).norm() <= 0.0 {
                return Err(Error::Mesh(format!(
                    "triangle {k} is degenerate (zero area)"
                )));
            }
        }
        if vertices.iter().any(|v| !v.iter().all(|x| x.is_finite())) {
            return Err(Error::Mesh("non-finite vertex coordinate".into()));
        }
        Ok(Self {
            vertices,
            triangles,
        })
    }

    /// Builds a mesh from a triangle soup, welding vertices whose coordinates agree within
    /// `1e-9 × (bounding-box size)`. Degenerate triangles are dropped.
    pub fn from_triangle_soup(tris: &[[V3; 3]]) -> Result<Self, Error> {
        if tris.is_empty() {
            return Err(Error::Mesh("no triangles".into()));
        }
        let mut lo = V3::repeat(f64::INFINITY);
        let mut hi = V3::repeat(f64::NEG_INFINITY);
        for t in tris {
            for p in t {
                if !p.iter().all(|x| x.is_finite()) {
                    return Err(Error::Mesh("non-finite vertex coordinate".into()));
                }
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
        }
        let tol = 1e-9 * (hi - lo).norm().max(1e-12);
        let mut map: HashMap<[i64; 3], u32> = HashMap::new();
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        for t in tris {
            let mut idx = [0u32; 3];
            for (k, p) in t.iter().enumerate() {
                let key = [
                    ((p.x - lo.x) / tol).round() as i64,
                    ((p.y - lo.y) / tol).round() as i64,
                    ((p.z - lo.z) / tol).round() as i64,
                ];
                idx[k] = *map.entry(key).or_insert_with(|| {
                    vertices.push(*p);
                    (vertices.len() - 1) as u32
                });
            }
            if idx[0] == idx[1] || idx[1] == idx[2] || idx[0] == idx[2] {
                continue;
            }
            let (a, b, c) = (
                vertices[idx[0] as usize],
                vertices[idx[1] as usize],
                vertices[idx[2] as usize],
            );
            if (b - a).cross(&(c - a)).norm() <= 0.0 {
                continue;
            }
            triangles.push(idx);
        }
        if triangles.is_empty() {
            return Err(Error::Mesh("all triangles are degenerate".into()));
        }
        Ok(Self {
            vertices,
            triangles,
        })
    }

    /// Parses an STL file (ASCII or binary) from its bytes; `scale` converts its length
    /// unit to metres (1e-3 for millimetre CAD).
    pub fn from_stl_bytes(bytes: &[u8], scale: f64) -> Result<Self, Error> {
        let soup = parse_stl(bytes)?;
        let soup: Vec<[V3; 3]> = soup
            .into_iter()
            .map(|t| [t[0] * scale, t[1] * scale, t[2] * scale])
            .collect();
        Self::from_triangle_soup(&soup)
    }

    /// Reads an STL file (ASCII or binary).
    pub fn from_stl_file(path: &std::path::Path, scale: f64) -> Result<Self, Error> {
        let bytes =
            std::fs::read(path).map_err(|e| Error::Io(format!("{}: {e}", path.display())))?;
        Self::from_stl_bytes(&bytes, scale).map_err(|e| match e {
            Error::Mesh(m) => Error::Mesh(format!("{}: {m}", path.display())),
            other => other,
        })
    }

    /// Binary STL of this mesh (for tests and for exporting generated geometry).
    pub fn to_stl_binary(&self) -> Vec<u8> {
        let mut out = vec![0u8; 80];
        out.extend_from_slice(&(self.triangles.len() as u32).to_le_bytes());
        for t in &self.triangles {
            let p: Vec<V3> = t.iter().map(|&i| self.vertices[i as usize]).collect();
            let n = (p[1] - p[0]).cross(&(p[2] - p[0])).normalize();
            for v in std::iter::once(n).chain(p) {
                for k in 0..3 {
                    out.extend_from_slice(&(v[k] as f32).to_le_bytes());
                }
            }
            out.extend_from_slice(&[0, 0]);
        }
        out
    }

    /// An axis-aligned rectangle at height `z` spanning \[x0, x1\] × \[y0, y1\], two
    /// triangles, normal +z (e.g. a belt surface).
    pub fn rectangle_z(x0: f64, x1: f64, y0: f64, y1: f64, z: f64) -> Result<Self, Error> {
        Self::new(
            vec![
                V3::new(x0, y0, z),
                V3::new(x1, y0, z),
                V3::new(x1, y1, z),
                V3::new(x0, y1, z),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    /// A planar quadrilateral `a b c d` (two triangles).
    pub fn quad(a: V3, b: V3, c: V3, d: V3) -> Result<Self, Error> {
        Self::new(vec![a, b, c, d], vec![[0, 1, 2], [0, 2, 3]])
    }

    /// Appends another mesh.
    pub fn append(&mut self, other: &TriMesh) {
        let off = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + off, t[1] + off, t[2] + off]),
        );
    }

    /// Axis-aligned bounding box (min, max).
    pub fn bounds(&self) -> (V3, V3) {
        let mut lo = V3::repeat(f64::INFINITY);
        let mut hi = V3::repeat(f64::NEG_INFINITY);
        for v in &self.vertices {
            lo = lo.inf(v);
            hi = hi.sup(v);
        }
        (lo, hi)
    }

    /// Signed volume enclosed (divergence theorem; positive for outward-oriented closed
    /// meshes).
    pub fn volume_m3(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (
                    self.vertices[t[0] as usize],
                    self.vertices[t[1] as usize],
                    self.vertices[t[2] as usize],
                );
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    /// Whether a point is inside a closed mesh (ray parity along +x with a slight tilt).
    pub fn contains(&self, p: V3) -> bool {
        let dir = V3::new(1.0, 1.234_567e-3, 2.345_678e-3).normalize();
        let mut count = 0;
        for t in &self.triangles {
            let (a, b, c) = (
                self.vertices[t[0] as usize],
                self.vertices[t[1] as usize],
                self.vertices[t[2] as usize],
            );
            // Möller–Trumbore
            let e1 = b - a;
            let e2 = c - a;
            let h = dir.cross(&e2);
            let det = e1.dot(&h);
            if det.abs() < 1e-300 {
                continue;
            }
            let f = 1.0 / det;
            let s = p - a;
            let u = f * s.dot(&h);
            if !(0.0..=1.0).contains(&u) {
                continue;
            }
            let q = s.cross(&e1);
            let v = f * dir.dot(&q);
            if v < 0.0 || u + v > 1.0 {
                continue;
            }
            if f * e2.dot(&q) > 0.0 {
                count += 1;
            }
        }
        count % 2 == 1
    }
}

fn parse_stl(bytes: &[u8]) -> Result<Vec<[V3; 3]>, Error> {
    // Binary STL: 80-byte header, u32 count, 50 bytes per triangle. Some binary files start
    // with "solid", so decide by the exact size first.
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        if bytes.len() == 84 + 50 * n {
            let mut out = Vec::with_capacity(n);
            for k in 0..n {
                let base = 84 + 50 * k + 12;
                let rd = |o: usize| {
                    let b = &bytes[base + 4 * o..base + 4 * o + 4];
                    f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64
                };
                out.push([
                    V3::new(rd(0), rd(1), rd(2)),
                    V3::new(rd(3), rd(4), rd(5)),
                    V3::new(rd(6), rd(7), rd(8)),
                ]);
            }
            return Ok(out);
        }
    }
    let text = std::str::from_utf8(bytes)
        .map_err(|_| Error::Mesh("neither a binary STL (size mismatch) nor ASCII text".into()))?;
    if !text.trim_start().starts_with("solid") {
        return Err(Error::Mesh(
            "not an STL file: ASCII STL must start with 'solid'".into(),
        ));
    }
    let mut out = Vec::new();
    let mut cur: Vec<V3> = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("vertex") => {
                let mut c = [0.0; 3];
                for x in c.iter_mut() {
                    *x = it
                        .next()
                        .and_then(|s| s.parse::<f64>().ok())
                        .ok_or_else(|| Error::Mesh(format!("line {}: bad vertex", ln + 1)))?;
                }
                cur.push(V3::new(c[0], c[1], c[2]));
            }
            Some("endfacet") => {
                if cur.len() != 3 {
                    return Err(Error::Mesh(format!(
                        "line {}: facet with {} vertices (need 3)",
                        ln + 1,
                        cur.len()
                    )));
                }
                out.push([cur[0], cur[1], cur[2]]);
                cur.clear();
            }
            _ => {}
        }
    }
    if out.is_empty() {
        return Err(Error::Mesh("ASCII STL without facets".into()));
    }
    Ok(out)
}

/// The feature of a triangle nearest to a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Feature {
    /// Interior of the face.
    Face,
    /// Edge between two (welded) vertex indices, stored as (min, max).
    Edge(u32, u32),
    /// A vertex index.
    Vertex(u32),
}

/// Closest point on triangle (a, b, c) to p (Ericson, Real-Time Collision Detection 5.1.5),
/// with the feature it lies on. `ids` are the vertex indices of a, b, c.
pub(crate) fn closest_on_triangle(p: V3, a: V3, b: V3, c: V3, ids: [u32; 3]) -> (V3, Feature) {
    let e = |i: u32, j: u32| Feature::Edge(i.min(j), i.max(j));
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Feature::Vertex(ids[0]));
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Feature::Vertex(ids[1]));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, e(ids[0], ids[1]));
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Feature::Vertex(ids[2]));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, e(ids[0], ids[2]));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, e(ids[1], ids[2]));
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, Feature::Face)
}

/// Squared distance from p to the triangle.
pub(crate) fn dist2_to_triangle(p: V3, a: V3, b: V3, c: V3) -> f64 {
    let (q, _) = closest_on_triangle(p, a, b, c, [0, 1, 2]);
    (p - q).norm_squared()
}

/// Prescribed motion of a mesh: translation plus rotation about an axis through a moving
/// origin. Velocity of a mesh point x: v = v_lin + ω × (x − origin(t)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct MeshMotion {
    /// Translational velocity \[m/s\].
    pub velocity_m_s: V3,
    /// Angular velocity vector \[rad/s\] (axis × rate).
    pub angular_velocity_rad_s: V3,
    /// Current rotation origin \[m\] (moves with the translation).
    pub origin_m: V3,
}

impl MeshMotion {
    /// Velocity of a mesh point.
    pub fn velocity_at(&self, x: V3) -> V3 {
        self.velocity_m_s + self.angular_velocity_rad_s.cross(&(x - self.origin_m))
    }

    pub(crate) fn is_static(&self) -> bool {
        self.velocity_m_s == V3::zeros() && self.angular_velocity_rad_s == V3::zeros()
    }

    /// Advances vertices by one step: rotation about the origin by |ω|dt, then translation.
    pub(crate) fn advance(&mut self, vertices: &mut [V3], dt: f64) -> f64 {
        let rot = UnitQuaternion::from_scaled_axis(self.angular_velocity_rad_s * dt);
        let shift = self.velocity_m_s * dt;
        let mut maxd2: f64 = 0.0;
        for v in vertices.iter_mut() {
            let nv = self.origin_m + rot * (*v - self.origin_m) + shift;
            maxd2 = maxd2.max((nv - *v).norm_squared());
            *v = nv;
        }
        self.origin_m += shift;
        maxd2.sqrt()
    }
}

/// An infinite plane wall; particles on the side of `normal` touch it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    /// A point on the plane \[m\].
    pub point_m: V3,
    /// Unit normal pointing into the particle side.
    pub normal: Unit<V3>,
}

/// A cylinder wall (inside contact) with axis through `point_m` along `axis`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cylinder {
    /// A point on the axis \[m\].
    pub point_m: V3,
    /// Axis direction.
    pub axis: Unit<V3>,
    /// Radius \[m\]; particles inside touch it.
    pub radius_m: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stl_ascii_and_binary_roundtrip() {
        let m = TriMesh::rectangle_z(0.0, 2.0, 0.0, 1.0, 0.5).unwrap();
        let bin = m.to_stl_binary();
        let back = TriMesh::from_stl_bytes(&bin, 1.0).unwrap();
        assert_eq!(back.triangles.len(), 2);
        assert_eq!(back.vertices.len(), 4, "shared vertices must be welded");
        let ascii = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1000 0 0\nvertex 0 1000 0\nendloop\nendfacet\nendsolid t\n";
        let a = TriMesh::from_stl_bytes(ascii.as_bytes(), 1e-3).unwrap();
        assert!((a.vertices[1].x - 1.0).abs() < 1e-12);
        assert!(TriMesh::from_stl_bytes(b"garbage", 1.0).is_err());
        let bad = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0\nendloop\nendfacet\n";
        let e = TriMesh::from_stl_bytes(bad.as_bytes(), 1.0).unwrap_err();
        assert!(e.to_string().contains("line 4"), "{e}");
    }

    #[test]
    fn closest_point_features() {
        let (a, b, c) = (V3::zeros(), V3::x(), V3::y());
        let ids = [0, 1, 2];
        let (q, f) = closest_on_triangle(V3::new(0.2, 0.2, 1.0), a, b, c, ids);
        assert_eq!(f, Feature::Face);
        assert!((q - V3::new(0.2, 0.2, 0.0)).norm() < 1e-15);
        let (_, f) = closest_on_triangle(V3::new(0.5, -1.0, 0.3), a, b, c, ids);
        assert_eq!(f, Feature::Edge(0, 1));
        let (_, f) = closest_on_triangle(V3::new(-1.0, -1.0, 0.0), a, b, c, ids);
        assert_eq!(f, Feature::Vertex(0));
    }

    #[test]
    fn closed_box_volume_and_contains() {
        let mut m = TriMesh::new(vec![], vec![]).unwrap();
        // unit cube from 6 quads with outward normals
        let p = |x: f64, y: f64, z: f64| V3::new(x, y, z);
        let quads = [
            [p(0., 0., 0.), p(0., 1., 0.), p(1., 1., 0.), p(1., 0., 0.)],
            [p(0., 0., 1.), p(1., 0., 1.), p(1., 1., 1.), p(0., 1., 1.)],
            [p(0., 0., 0.), p(1., 0., 0.), p(1., 0., 1.), p(0., 0., 1.)],
            [p(0., 1., 0.), p(0., 1., 1.), p(1., 1., 1.), p(1., 1., 0.)],
            [p(0., 0., 0.), p(0., 0., 1.), p(0., 1., 1.), p(0., 1., 0.)],
            [p(1., 0., 0.), p(1., 1., 0.), p(1., 1., 1.), p(1., 0., 1.)],
        ];
        for q in quads {
            m.append(&TriMesh::quad(q[0], q[1], q[2], q[3]).unwrap());
        }
        assert!((m.volume_m3() - 1.0).abs() < 1e-12);
        assert!(m.contains(p(0.5, 0.5, 0.5)));
        assert!(!m.contains(p(1.5, 0.5, 0.5)));
    }
}
