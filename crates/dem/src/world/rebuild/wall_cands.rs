//! Wall contact candidates of the Verlet list rebuild: the per-cell triangle lists of the
//! mesh walls, and each particle's candidate walls and triangles with their tangential
//! histories carried over.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::bucket;
use crate::geometry::dist2_to_triangle;
use crate::world::{WallCands, WallShape, World, par};

type V3 = Vector3<f64>;

impl World {
    pub(super) fn build_tri_grid(&mut self) {
        let g = &self.grid;
        let nc = g.dims.iter().product::<usize>();
        let half_diag = 0.5 * 3f64.sqrt() * g.cell;
        let margin = half_diag + g.r_max + self.cfg.skin_m;
        let mut entries: Vec<(u32, u32, u32)> = vec![];
        for (wi, w) in self.walls.iter().enumerate() {
            let WallShape::Mesh(m) = &w.shape else {
                continue;
            };
            let tri_entries: Vec<Vec<(u32, u32, u32)>> = m
                .triangles
                .par_iter()
                .enumerate()
                .map(|(ti, t)| {
                    let (a, b, c) = (
                        m.vertices[t[0] as usize],
                        m.vertices[t[1] as usize],
                        m.vertices[t[2] as usize],
                    );
                    let lo = a.inf(&b).inf(&c) - V3::repeat(margin);
                    let hi = a.sup(&b).sup(&c) + V3::repeat(margin);
                    let mut out = vec![];
                    let mut rng = [[0usize; 2]; 3];
                    for k in 0..3 {
                        let f0 = ((lo[k] - g.origin[k]) / g.cell).floor();
                        let f1 = ((hi[k] - g.origin[k]) / g.cell).floor();
                        if f1 < 0.0 || f0 >= g.dims[k] as f64 {
                            return out;
                        }
                        rng[k] = [f0.max(0.0) as usize, (f1 as usize).min(g.dims[k] - 1)];
                    }
                    for cz in rng[2][0]..=rng[2][1] {
                        for cy in rng[1][0]..=rng[1][1] {
                            for cx in rng[0][0]..=rng[0][1] {
                                let centre = g.origin
                                    + V3::new(cx as f64 + 0.5, cy as f64 + 0.5, cz as f64 + 0.5)
                                        * g.cell;
                                if dist2_to_triangle(centre, a, b, c) <= margin * margin {
                                    let ci = (cz * g.dims[1] + cy) * g.dims[0] + cx;
                                    out.push((ci as u32, wi as u32, ti as u32));
                                }
                            }
                        }
                    }
                    out
                })
                .collect();
            for v in tri_entries {
                entries.extend(v);
            }
        }
        entries.sort_unstable();
        let mut start = vec![0u32; if entries.is_empty() { 1 } else { nc + 1 }];
        if !entries.is_empty() {
            for e in &entries {
                start[e.0 as usize + 1] += 1;
            }
            for k in 0..nc {
                start[k + 1] += start[k];
            }
        }
        self.grid.tri_items = entries.iter().map(|e| (e.1, e.2)).collect();
        self.grid.tri_start = start;
        self.grid.tri_valid = true;
    }

    /// `identity`: nothing was renumbered (the old candidates' rows are looked up directly).
    pub(super) fn build_wall_candidates(
        &mut self,
        new_of_old: &[u32],
        identity: bool,
        cells: &[u32],
        ranges: &[(usize, usize)],
    ) {
        let n = self.p.len();
        let old = std::mem::take(&mut self.wc);
        let same = identity && old.start.len() == n + 1;
        let mut olds: Vec<(u32, u32, u32, V3)> = vec![];
        if !same && !old.start.is_empty() {
            for i in 0..old.start.len() - 1 {
                let ni = new_of_old.get(i).copied().unwrap_or(u32::MAX);
                if ni == u32::MAX {
                    continue;
                }
                for k in old.start[i] as usize..old.start[i + 1] as usize {
                    if old.hist[k] != V3::zeros() {
                        olds.push((ni, old.wall[k], old.tri[k], old.hist[k]));
                    }
                }
            }
        }
        let (ostart, olist) = if same {
            (vec![], vec![])
        } else {
            bucket(n, &olds, |e| e.0)
        };
        let old_ref = &old;
        let skin = self.cfg.skin_m;
        let walls = &self.walls;
        let grid = &self.grid;
        let p = &self.p;
        let chunks: Vec<(Vec<u32>, Vec<(u32, u32, V3)>)> =
            par::each_part(ranges.to_vec(), |_, (ia, ib): (usize, usize)| {
                let mut lens = vec![];
                let mut items: Vec<(u32, u32, V3)> = vec![];
                for i in ia..ib {
                    let before = items.len();
                    let x = p.x[i];
                    let reach = p.r[i] + skin;
                    let push = |wi: u32, ti: u32, items: &mut Vec<(u32, u32, V3)>| {
                        let mut h = V3::zeros();
                        if same {
                            let o = old_ref;
                            for k in o.start[i] as usize..o.start[i + 1] as usize {
                                if o.wall[k] == wi && o.tri[k] == ti {
                                    h = o.hist[k];
                                    break;
                                }
                            }
                        } else {
                            for e in &olist[ostart[i] as usize..ostart[i + 1] as usize] {
                                if e.1 == wi && e.2 == ti {
                                    h = e.3;
                                    break;
                                }
                            }
                        }
                        items.push((wi, ti, h));
                    };
                    for (wi, w) in walls.iter().enumerate() {
                        if !w.enabled {
                            continue;
                        }
                        match &w.shape {
                            WallShape::Plane(pl) => {
                                let d = (x - pl.point_m).dot(&pl.normal);
                                if d < reach && d > -p.r[i] {
                                    push(wi as u32, 0, &mut items);
                                }
                            }
                            WallShape::Cylinder(cy) => {
                                let rel = x - cy.point_m;
                                let q = rel - cy.axis.into_inner() * rel.dot(&cy.axis);
                                let rho = q.norm();
                                if rho > cy.radius_m - reach && rho < cy.radius_m + p.r[i] {
                                    push(wi as u32, 0, &mut items);
                                }
                            }
                            WallShape::Mesh(_) => {}
                        }
                    }
                    if grid.tri_start.len() > 1 {
                        let ci = cells[i] as usize;
                        let (s, e) = (grid.tri_start[ci] as usize, grid.tri_start[ci + 1] as usize);
                        for &(wi, ti) in &grid.tri_items[s..e] {
                            let wl = &walls[wi as usize];
                            let WallShape::Mesh(m) = &wl.shape else {
                                continue;
                            };
                            if !wl.enabled {
                                continue;
                            }
                            let t = m.triangles[ti as usize];
                            let d2 = dist2_to_triangle(
                                x,
                                m.vertices[t[0] as usize],
                                m.vertices[t[1] as usize],
                                m.vertices[t[2] as usize],
                            );
                            if d2 < reach * reach {
                                push(wi, ti, &mut items);
                            }
                        }
                    }
                    items[before..].sort_by_key(|e| (e.0, e.1));
                    lens.push((items.len() - before) as u32);
                }
                (lens, items)
            });
        let mut offs = Vec::with_capacity(chunks.len() + 1);
        offs.push(0usize);
        for (_, items) in &chunks {
            offs.push(offs[offs.len() - 1] + items.len());
        }
        let total = offs[offs.len() - 1];
        let mut wc = WallCands {
            start: Vec::with_capacity(n + 1),
            wall: vec![0; total],
            tri: vec![0; total],
            hist: vec![V3::zeros(); total],
            fw: vec![V3::zeros(); total],
            tw: vec![V3::zeros(); total],
        };
        wc.start.push(0);
        let mut acc = 0u32;
        for (lens, _) in &chunks {
            for &l in lens {
                acc += l;
                wc.start.push(acc);
            }
        }
        {
            use par::split_at_offsets as split;
            split(&mut wc.wall, &offs)
                .into_par_iter()
                .zip(split(&mut wc.tri, &offs))
                .zip(split(&mut wc.hist, &offs))
                .zip(chunks.par_iter())
                .for_each(|(((wd, td), hd), (_, items))| {
                    for (k, &(w, t, h)) in items.iter().enumerate() {
                        wd[k] = w;
                        td[k] = t;
                        hd[k] = h;
                    }
                });
        }
        self.wc = wc;
    }
}
