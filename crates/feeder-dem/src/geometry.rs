//! Parametric feeder geometry (no CAD exists): hopper slice, skirt plates, ledges, front
//! gate, the seed 9.2 modification, a rubber belt and the discharge plane, generated from
//! the scenario's `[outlet]`, `[hopper]` and `[dem]` data.
//!
//! Frame: x along the belt towards the head end (material flows +x), y across the belt
//! (0 = belt centre), z up (0 = top of the belt). The tail end of the belt is x = 0.
//!
//! ```text
//!   side view                                   cross-section (hopper)
//!   z                                              \          /   walls at ±a(z),
//!   |  back wall        hopper          gate        \        /    a(z) = wo/2 + (z−h0)·tan α
//!   |  |==================================|          \______/  <- outlet width wo at z = h0
//!   |  |                                  |  skirts  ledge  ledge  at z = h(x)
//!   |  |     ledges at h(x)         ______| front_h |  |      |  |
//!   |  |____________________________|_____|_________|__|______|__| skirts at ±Bs/2
//!   +--belt (z = 0, moves +x) ---------------------------------> x   discharge plane
//! ```

use dem::{TriMesh, Vec3};
use serde::{Deserialize, Serialize};

use super::config::DemSettings;

/// Which part of the machine a surface belongs to (forces are reported per part).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Part {
    /// Rubber belt (conveyor surface, moves).
    Belt,
    /// Skirt plates (steel liners) inside and downstream of the hopper.
    Skirts,
    /// Hopper liners: inclined walls, ledges, back wall, modification step (steel).
    Hopper,
    /// Front wall / shear gate (steel).
    Gate,
}

impl Part {
    /// All parts in output order.
    pub const ALL: [Part; 4] = [Part::Belt, Part::Skirts, Part::Hopper, Part::Gate];

    /// Short name used in file names and CSV columns.
    pub fn name(self) -> &'static str {
        match self {
            Part::Belt => "belt",
            Part::Skirts => "skirts",
            Part::Hopper => "hopper",
            Part::Gate => "gate",
        }
    }
}

/// The generated geometry with its key dimensions (all \[m\]).
#[derive(Debug, Clone)]
pub struct FeederGeometry {
    /// One mesh per part.
    pub meshes: Vec<(Part, TriMesh)>,
    /// Hopper back wall x.
    pub x_back_m: f64,
    /// Front gate x (= x_back + Lh).
    pub x_front_m: f64,
    /// Start of the modified zone (= x_front without modification).
    pub x_mod_m: f64,
    /// Discharge plane x: particles beyond it are removed and counted.
    pub x_discharge_m: f64,
    /// Belt length (belt from x = 0 to this).
    pub belt_length_m: f64,
    /// Belt half-width.
    pub belt_half_width_m: f64,
    /// Skirt half-width (inside liners).
    pub skirt_half_width_m: f64,
    /// Outlet half-width at the unmodified side height.
    pub outlet_half_width_m: f64,
    /// Side (ledge) height outside the modified zone.
    pub h0_m: f64,
    /// Side (ledge) height in the modified zone.
    pub h1_m: f64,
    /// Front gate lower edge above the belt.
    pub front_height_m: f64,
    /// tan α.
    pub tan_alpha: f64,
    /// Top of the hopper walls.
    pub z_wall_top_m: f64,
    /// Top of the modelled slice (where the overburden boundary sits at rest).
    pub z_slice_top_m: f64,
    /// Downstream skirt height.
    pub downstream_skirt_height_m: f64,
}

impl FeederGeometry {
    /// Half-width of the hopper interior at height z (walls at ±a(z)).
    pub fn hopper_half_width_m(&self, z: f64) -> f64 {
        self.outlet_half_width_m + (z - self.h0_m).max(0.0) * self.tan_alpha
    }

    /// Side (ledge) height at x.
    pub fn side_height_at(&self, x: f64) -> f64 {
        if x >= self.x_mod_m {
            self.h1_m
        } else {
            self.h0_m
        }
    }

    /// Hopper length Lh.
    pub fn hopper_length_m(&self) -> f64 {
        self.x_front_m - self.x_back_m
    }

    /// Horizontal cross-section of the hopper interior at height z \[m²\] (the area the
    /// overburden pressure acts on).
    pub fn hopper_area_m2(&self, z: f64) -> f64 {
        self.hopper_length_m() * 2.0 * self.hopper_half_width_m(z)
    }

    /// Mesh of one part.
    pub fn mesh(&self, part: Part) -> &TriMesh {
        &self
            .meshes
            .iter()
            .find(|(p, _)| *p == part)
            .expect("every part is generated")
            .1
    }

    /// Whether a point is in the space the material may occupy inside the hopper region
    /// (x between the end walls): under the ledges within the skirts, or inside the hopper
    /// walls above them.
    pub fn inside_hopper(&self, p: Vec3, inset: f64) -> bool {
        if p.x < self.x_back_m + inset || p.x > self.x_front_m - inset || p.z < inset {
            return false;
        }
        let h = self.side_height_at(p.x);
        if p.z <= h - inset {
            p.y.abs() <= self.skirt_half_width_m - inset
        } else {
            // inside the inclined walls (inset measured normal to the wall)
            let a = self.hopper_half_width_m(p.z);
            let cos_a = 1.0 / (1.0 + self.tan_alpha * self.tan_alpha).sqrt();
            p.y.abs() <= a - inset / cos_a && p.z <= self.z_wall_top_m - inset
        }
    }
}

impl FeederGeometry {
    /// Whether a point lies where material can be: inside the hopper (see
    /// [`FeederGeometry::inside_hopper`]) or in the skirt channel downstream of the gate.
    pub fn in_material_space(&self, p: Vec3) -> bool {
        self.inside_hopper(p, 0.0)
            || (p.x > self.x_front_m
                && p.x < self.belt_length_m
                && p.y.abs() < self.skirt_half_width_m
                && p.z > 0.0
                && p.z < self.downstream_skirt_height_m)
    }
}

fn quad(tris: &mut Vec<[Vec3; 3]>, a: Vec3, b: Vec3, c: Vec3, d: Vec3) {
    tris.push([a, b, c]);
    tris.push([a, c, d]);
}

/// A planar quad whose normal (right-hand winding) points along `toward` (the material
/// side).
fn quad_facing(tris: &mut Vec<[Vec3; 3]>, a: Vec3, b: Vec3, c: Vec3, d: Vec3, toward: Vec3) {
    if (b - a).cross(&(c - a)).dot(&toward) >= 0.0 {
        quad(tris, a, b, c, d);
    } else {
        quad(tris, a, d, c, b);
    }
}

/// Subdivided axis-aligned rectangle (n × m quads).
fn grid_quad(tris: &mut Vec<[Vec3; 3]>, o: Vec3, u: Vec3, v: Vec3, nu: usize, nv: usize) {
    for i in 0..nu {
        for j in 0..nv {
            let p =
                |a: usize, b: usize| o + u * (a as f64 / nu as f64) + v * (b as f64 / nv as f64);
            quad(tris, p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
        }
    }
}

/// Generates the feeder geometry.
pub fn generate(s: &DemSettings) -> Result<FeederGeometry, dem::Error> {
    let x0 = s.tail_clearance_m;
    let xf = x0 + s.hopper_length_m;
    let xm = xf - s.modification_length_m.min(s.hopper_length_m);
    let h0 = s.unmodified_side_height_m;
    let h1 = if s.modification_length_m > 0.0 {
        s.side_height_m
    } else {
        h0
    };
    let ta = s.half_angle_rad.tan();
    let bs2 = 0.5 * s.skirt_width_m;
    let wo2 = 0.5 * s.outlet_width_m;
    let z_slice = h0.max(h1) + s.slice_height_m;
    // room for the loose initial fill above the slice (lattice fill ≈ 52 % solids settles to
    // ≈ 58–60 %), then the lid
    let z_top = z_slice + 0.35 * s.slice_height_m + 2.0 * s.coarse_radius_m;
    let a = |z: f64| wo2 + (z - h0).max(0.0) * ta;
    let x_dis = xf + s.discharge_distance_m;
    let belt_len = s.belt_length_m;
    let bw2 = 0.5 * s.belt_width_m;
    let h_ds = s.downstream_skirt_height_m;
    let v = Vec3::new;

    // belt: 0.5 m panels along x
    let mut belt = vec![];
    let nx = (belt_len / 0.5).ceil().max(1.0) as usize;
    grid_quad(
        &mut belt,
        v(0.0, -bw2, 0.0),
        v(belt_len, 0.0, 0.0),
        v(0.0, 2.0 * bw2, 0.0),
        nx,
        2,
    );

    // skirts: inside the hopper up to the ledge height, downstream up to h_ds, to the
    // discharge plane (or the belt end)
    let x_sk_end = x_dis.min(belt_len);
    let mut skirts = vec![];
    for side in [-1.0, 1.0] {
        let y = side * bs2;
        let segs = [(x0, xm, h0), (xm, xf, h1), (xf, x_sk_end, h_ds)];
        for (xa, xb, h) in segs {
            if xb - xa > 1e-9 {
                let n = ((xb - xa) / 0.5).ceil().max(1.0) as usize;
                let (o, u, w) = (v(xa, y, 0.0), v(xb - xa, 0.0, 0.0), v(0.0, 0.0, h));
                // normal (u × w = −y at y > 0) toward the belt centre
                if side > 0.0 {
                    grid_quad(&mut skirts, o, u, w, n, 1);
                } else {
                    grid_quad(&mut skirts, o, w, u, 1, n);
                }
            }
        }
    }

    // hopper liners: inclined walls from the ledge height to the top, ledges, back wall,
    // modification step; every face's normal points into the material
    let mut hopper = vec![];
    for side in [-1.0, 1.0] {
        for (xa, xb, h) in [(x0, xm, h0), (xm, xf, h1)] {
            if xb - xa <= 1e-9 {
                continue;
            }
            quad_facing(
                &mut hopper,
                v(xa, side * a(h), h),
                v(xb, side * a(h), h),
                v(xb, side * a(z_top), z_top),
                v(xa, side * a(z_top), z_top),
                v(0.0, -side, ta),
            );
            // ledge (hopper support bottom) from the wall edge to the skirt
            if bs2 > a(h) + 1e-9 {
                quad_facing(
                    &mut hopper,
                    v(xa, side * a(h), h),
                    v(xb, side * a(h), h),
                    v(xb, side * bs2, h),
                    v(xa, side * bs2, h),
                    v(0.0, 0.0, -1.0),
                );
            }
        }
        // step between the unmodified and modified ledge heights (material on the +x side)
        if xm > x0 + 1e-9 && xm < xf - 1e-9 && h1 > h0 + 1e-9 && bs2 > a(h1) {
            quad_facing(
                &mut hopper,
                v(xm, side * a(h0), h0),
                v(xm, side * bs2, h0),
                v(xm, side * bs2, h1),
                v(xm, side * a(h1), h1),
                v(1.0, 0.0, 0.0),
            );
        }
        // front closure of the space above the ledges outside the hopper walls (material of
        // the downstream heap on the +x side)
        // (up to the downstream skirt height; nothing reaches higher past the gate)
        if bs2 > a(h1) + 1e-9 && h_ds > h1 + 1e-9 {
            quad_facing(
                &mut hopper,
                v(xf, side * a(h1), h1),
                v(xf, side * bs2, h1),
                v(xf, side * bs2, h_ds),
                v(xf, side * a(h_ds), h_ds),
                v(1.0, 0.0, 0.0),
            );
        }
    }
    // back wall: the channel under the ledges and the hopper cross-section
    let hb = if xm <= x0 + 1e-9 { h1 } else { h0 };
    quad_facing(
        &mut hopper,
        v(x0, -bs2, 0.0),
        v(x0, bs2, 0.0),
        v(x0, bs2, hb),
        v(x0, -bs2, hb),
        v(1.0, 0.0, 0.0),
    );
    quad_facing(
        &mut hopper,
        v(x0, -a(hb), hb),
        v(x0, a(hb), hb),
        v(x0, a(z_top), z_top),
        v(x0, -a(z_top), z_top),
        v(1.0, 0.0, 0.0),
    );

    // front wall and shear gate: from the front height up, across the hopper cross-section
    // (and across the skirts where the front height is below the side edge)
    let mut gate = vec![];
    let fh = s.front_height_m;
    if h1 > fh + 1e-9 {
        quad_facing(
            &mut gate,
            v(xf, -bs2, fh),
            v(xf, bs2, fh),
            v(xf, bs2, h1),
            v(xf, -bs2, h1),
            v(-1.0, 0.0, 0.0),
        );
    }
    let zg = fh.max(h1);
    quad_facing(
        &mut gate,
        v(xf, -a(zg), zg),
        v(xf, a(zg), zg),
        v(xf, a(z_top), z_top),
        v(xf, -a(z_top), z_top),
        v(-1.0, 0.0, 0.0),
    );

    let meshes = vec![
        (Part::Belt, TriMesh::from_triangle_soup(&belt)?),
        (Part::Skirts, TriMesh::from_triangle_soup(&skirts)?),
        (Part::Hopper, TriMesh::from_triangle_soup(&hopper)?),
        (Part::Gate, TriMesh::from_triangle_soup(&gate)?),
    ];
    Ok(FeederGeometry {
        meshes,
        x_back_m: x0,
        x_front_m: xf,
        x_mod_m: xm,
        x_discharge_m: x_dis,
        belt_length_m: belt_len,
        belt_half_width_m: bw2,
        skirt_half_width_m: bs2,
        outlet_half_width_m: wo2,
        h0_m: h0,
        h1_m: h1,
        front_height_m: s.front_height_m,
        tan_alpha: ta,
        z_wall_top_m: z_top,
        z_slice_top_m: z_slice,
        downstream_skirt_height_m: h_ds,
    })
}

/// One overburden lid segment: a rectangle at height z over the hopper top opening between
/// `xa` and `xb` (wider than the opening; walls do not interact with each other).
pub fn lid_mesh(g: &FeederGeometry, xa: f64, xb: f64, z: f64) -> Result<TriMesh, dem::Error> {
    let a = g.hopper_half_width_m(g.z_wall_top_m) + 0.05;
    TriMesh::rectangle_z(xa, xb, -a, a, z)
}
