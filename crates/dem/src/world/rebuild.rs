//! Verlet list rebuild: deletion, cell sorting, linked-cell neighbour search, contact
//! history transfer, and (in [`wall_cands`]) the wall contact candidates.

mod wall_cands;

use nalgebra::Vector3;
use rayon::prelude::*;

use super::{NO_BODY, PairList, World};

type V3 = Vector3<f64>;

const CHUNK: usize = 1024;
const MAX_CELLS: usize = 1 << 25;

fn permute<T: Copy + Send + Sync>(v: &[T], order: &[u32]) -> Vec<T> {
    order
        .par_iter()
        .with_min_len(4096)
        .map(|&o| v[o as usize])
        .collect()
}

impl World {
    fn cell_coords(&self, x: &V3) -> [usize; 3] {
        let g = &self.grid;
        let mut c = [0usize; 3];
        for k in 0..3 {
            // `as usize` truncates and saturates (negative and NaN → 0), which equals
            // floor-then-clamp here and avoids a libm floor call per coordinate
            let f = (x[k] - g.origin[k]) / g.cell;
            c[k] = (f as usize).min(g.dims[k] - 1);
        }
        c
    }

    fn cell_index(&self, x: &V3) -> usize {
        let c = self.cell_coords(x);
        (c[2] * self.grid.dims[1] + c[1]) * self.grid.dims[0] + c[0]
    }

    fn setup_grid(&mut self) {
        let n = self.p.len();
        // (min and max do not depend on the order of evaluation)
        let (mut rmin, mut rmax) = self
            .p
            .r
            .par_iter()
            .with_min_len(4096)
            .fold(
                || (f64::INFINITY, 0.0f64),
                |(a, b), &r| (a.min(r), b.max(r)),
            )
            .reduce(
                || (f64::INFINITY, 0.0f64),
                |(a, b), (c, d)| (a.min(c), b.max(d)),
            );
        if n == 0 {
            rmin = 0.05;
            rmax = 0.05;
        }
        let ext = self.cfg.domain_max_m - self.cfg.domain_min_m;
        let mut cell = self.cfg.cell_size_m.unwrap_or(2.0 * rmin + self.cfg.skin_m);
        loop {
            let d: Vec<usize> = (0..3)
                .map(|k| ((ext[k] / cell).ceil() as usize).max(1))
                .collect();
            if d[0] * d[1] * d[2] <= MAX_CELLS {
                break;
            }
            cell *= 1.25;
        }
        let dims = [
            ((ext.x / cell).ceil() as usize).max(1),
            ((ext.y / cell).ceil() as usize).max(1),
            ((ext.z / cell).ceil() as usize).max(1),
        ];
        let changed = self.grid.cell != cell || self.grid.dims != dims || rmax > self.grid.r_max;
        if changed {
            self.grid.tri_valid = false;
        }
        self.grid.origin = self.cfg.domain_min_m;
        self.grid.cell = cell;
        self.grid.dims = dims;
        // keep the triangle margin if r_max shrinks (still valid, just conservative)
        if rmax > self.grid.r_max || !self.grid.tri_valid {
            self.grid.r_max = rmax;
        }
    }

    /// Counting sort of particles into cells: (cell_start, items) with items ascending.
    fn bin(&self) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
        let nc = self.grid.dims.iter().product::<usize>();
        let cells: Vec<u32> = self
            .p
            .x
            .par_iter()
            .with_min_len(4096)
            .map(|x| self.cell_index(x) as u32)
            .collect();
        let (start, items, _) = super::par::counting_sort(&cells, nc);
        (start, items, cells)
    }

    /// Rebuilds everything derived from positions: deletes marked particles, re-sorts when
    /// due, rebuilds the half Verlet list and the wall candidates, and carries the contact
    /// histories over.
    ///
    /// Long because its steps run in order on shared index maps (old to new particle order,
    /// contact histories keyed by them), which a split would pass around by the dozen.
    #[allow(clippy::needless_range_loop)]
    pub(crate) fn rebuild(&mut self) {
        self.stats.rebuilds += 1;
        let n_old = self.p.len();
        self.remove.resize(n_old, false);
        // --- 1. survivors & order
        self.setup_grid();
        let keep: Vec<u32> = (0..n_old as u32)
            .filter(|&i| !self.remove[i as usize])
            .collect();
        let sort_now = self.steps_since_sort >= self.cfg.sort_interval_steps || self.steps == 0;
        let order: Vec<u32> = if sort_now {
            self.steps_since_sort = 0;
            let (_, items, _) = self.bin();
            items
                .into_iter()
                .filter(|&i| !self.remove[i as usize])
                .collect()
        } else {
            keep
        };
        let mut new_of_old = vec![u32::MAX; n_old];
        for (k, &o) in order.iter().enumerate() {
            new_of_old[o as usize] = k as u32;
        }
        let identity =
            order.len() == n_old && order.iter().enumerate().all(|(k, &o)| k as u32 == o);
        if !identity {
            let p = &mut self.p;
            p.x = permute(&p.x, &order);
            p.v = permute(&p.v, &order);
            p.w = permute(&p.w, &order);
            p.f = permute(&p.f, &order);
            p.t = permute(&p.t, &order);
            p.r = permute(&p.r, &order);
            p.m = permute(&p.m, &order);
            p.inv_m = permute(&p.inv_m, &order);
            p.inv_i = permute(&p.inv_i, &order);
            p.mat = permute(&p.mat, &order);
            p.id = permute(&p.id, &order);
            p.body = permute(&p.body, &order);
            self.touch = if self.touch.len() == n_old {
                permute(&self.touch, &order)
            } else {
                vec![]
            };
            // bodies: drop removed ones, remap members and body indices
            let mut new_body_of_old = vec![u32::MAX; self.bodies.len()];
            let mut bodies = Vec::with_capacity(self.bodies.len());
            for (bi, mut b) in std::mem::take(&mut self.bodies).into_iter().enumerate() {
                if b.members
                    .iter()
                    .any(|&m| new_of_old[m as usize] == u32::MAX)
                {
                    continue;
                }
                for m in b.members.iter_mut() {
                    *m = new_of_old[*m as usize];
                }
                new_body_of_old[bi] = bodies.len() as u32;
                bodies.push(b);
            }
            self.bodies = bodies;
            for b in self.p.body.iter_mut() {
                if *b != NO_BODY {
                    *b = new_body_of_old[*b as usize];
                }
            }
        }
        let n = self.p.len();
        self.remove = vec![false; n];
        // one particle range per thread for the searches: the last step's thread ranges
        // (balanced by pair work, which grows with the local density as the search does)
        // while the particle count is unchanged, else equal counts
        let nt = super::par::threads();
        let ranges: Vec<(usize, usize)> =
            if self.tpart[0].len() == nt + 1 && self.tpart[0].last() == Some(&n) {
                self.tpart[0].windows(2).map(|w| (w[0], w[1])).collect()
            } else {
                super::par::even_ranges(n)
            };
        // --- 2. cells
        let (cell_start, cell_items, cells) = self.bin();
        if !self.grid.tri_valid {
            self.build_tri_grid();
        }
        // --- 3. old contacts with history, bucketed by new first index
        let mut old = std::mem::take(&mut self.nl);
        let oldh = if identity && old.row_start.len() == n + 1 {
            // same numbering as the old list: look histories up in its rows directly
            OldHist::Same {
                row_start: &old.row_start,
                j: &old.j,
                hist: &old.hist,
            }
        } else {
            let olds: Vec<(u32, u32, V3)> = old
                .i
                .par_iter()
                .zip(old.j.par_iter())
                .zip(old.hist.par_iter())
                .with_min_len(4096)
                .filter_map(|((&i, &j), &h)| {
                    if h == V3::zeros() {
                        return None;
                    }
                    let (a, b) = (new_of_old[i as usize], new_of_old[j as usize]);
                    if a == u32::MAX || b == u32::MAX {
                        None
                    } else if a < b {
                        Some((a, b, h))
                    } else {
                        Some((b, a, -h))
                    }
                })
                .collect();
            let (start, list) = bucket(n, &olds, |e| e.0);
            OldHist::Bucketed { start, list }
        };
        // packed (x, y, z, r) in cell order: the candidate loop streams through memory
        let cpos: Vec<[f64; 4]> = cell_items
            .par_iter()
            .with_min_len(4096)
            .map(|&j| {
                let x = self.p.x[j as usize];
                [x.x, x.y, x.z, self.p.r[j as usize]]
            })
            .collect();
        // --- 4. half neighbour list (rows in parallel, fixed chunks, fixed cell order)
        let skin = self.cfg.skin_m;
        let rmax = self.grid.r_max;
        let g = &self.grid;
        let p = &self.p;
        let has_bodies = !self.bodies.is_empty();
        // one cell layer suffices for every pair when 2 r_max + skin <= cell: then the
        // half-shell search (own cell + 13 forward cells) finds each pair exactly once
        let half_shell = 2.0 * rmax + skin <= g.cell * (1.0 + 1e-9);
        let chunks: Vec<(Vec<u32>, Vec<u32>, Vec<V3>)> = if half_shell {
            half_shell_pairs(
                n,
                &ranges,
                g,
                &cells,
                &cell_start,
                &cell_items,
                &cpos,
                p,
                has_bodies,
                skin,
                &oldh,
            )
        } else {
            super::par::each_part(ranges.to_vec(), |_, (ia, ib): (usize, usize)| {
                let mut lens = Vec::with_capacity(CHUNK);
                let mut js = Vec::with_capacity(CHUNK * 5);
                let mut hs = Vec::with_capacity(CHUNK * 5);
                for i in ia..ib {
                    let before = js.len();
                    let xi = p.x[i];
                    let ri = p.r[i];
                    let bi = p.body[i];
                    let reach = ri + rmax + skin;
                    // (1e-9: 0.09/0.09 must not round up to two cell layers)
                    let kr = ((reach / g.cell - 1e-9).ceil() as isize).max(1);
                    let ci = cells[i] as usize;
                    let cx = (ci % g.dims[0]) as isize;
                    let cy = ((ci / g.dims[0]) % g.dims[1]) as isize;
                    let cz = (ci / (g.dims[0] * g.dims[1])) as isize;
                    let rs0 = ri + skin;
                    for dz in -kr..=kr {
                        let z = cz + dz;
                        if z < 0 || z >= g.dims[2] as isize {
                            continue;
                        }
                        for dy in -kr..=kr {
                            let y = cy + dy;
                            if y < 0 || y >= g.dims[1] as isize {
                                continue;
                            }
                            let x0 = (cx - kr).max(0) as usize;
                            let x1 = ((cx + kr) as usize).min(g.dims[0] - 1);
                            let row = (z as usize * g.dims[1] + y as usize) * g.dims[0];
                            // cells x0..=x1 of one row are contiguous in the CSR
                            let s = cell_start[row + x0] as usize;
                            let e = cell_start[row + x1 + 1] as usize;
                            for k in s..e {
                                let q = cpos[k];
                                let (dx, dy, dz) = (xi.x - q[0], xi.y - q[1], xi.z - q[2]);
                                let cut = rs0 + q[3];
                                if dx * dx + dy * dy + dz * dz < cut * cut {
                                    let j = cell_items[k] as usize;
                                    if j <= i || (has_bodies && bi != NO_BODY && p.body[j] == bi) {
                                        continue;
                                    }
                                    js.push(j as u32);
                                }
                            }
                        }
                    }
                    // stored sorted by j: deterministic and cache friendly
                    js[before..].sort_unstable();
                    for &j in &js[before..] {
                        hs.push(oldh.find(i, j));
                    }
                    lens.push((js.len() - before) as u32);
                }
                (lens, js, hs)
            })
        };
        drop(oldh);
        let total: usize = chunks.iter().map(|c| c.1.len()).sum();
        // reuse the old buffers (no fresh pages every rebuild)
        let mut nl = PairList {
            i: std::mem::take(&mut old.i),
            j: std::mem::take(&mut old.j),
            stat: std::mem::take(&mut old.stat),
            hist: std::mem::take(&mut old.hist),
            out: std::mem::take(&mut old.out),
            slot: std::mem::take(&mut old.slot),
            jout: std::mem::take(&mut old.jout),
            live: std::mem::take(&mut old.live),
            row_start: std::mem::take(&mut old.row_start),
            inc_start: std::mem::take(&mut old.inc_start),
            inc: std::mem::take(&mut old.inc),
        };
        nl.row_start.clear();
        nl.row_start.reserve(n + 1);
        nl.row_start.push(0);
        let mut acc = 0u32;
        for (lens, _, _) in &chunks {
            for &l in lens {
                acc += l;
                nl.row_start.push(acc);
            }
        }
        // the chunks' rows copied into place in parallel
        let mut offs = Vec::with_capacity(chunks.len() + 1);
        offs.push(0usize);
        for (_, js, _) in &chunks {
            offs.push(offs[offs.len() - 1] + js.len());
        }
        nl.j.clear();
        nl.j.resize(total, 0);
        nl.hist.clear();
        nl.hist.resize(total, V3::zeros());
        super::par::split_at_offsets(&mut nl.j, &offs)
            .into_par_iter()
            .zip(super::par::split_at_offsets(&mut nl.hist, &offs))
            .zip(chunks.par_iter())
            .for_each(|((jd, hd), (_, js, hs))| {
                jd.copy_from_slice(js);
                hd.copy_from_slice(hs);
            });
        let rs = &nl.row_start;
        let mut iv = std::mem::take(&mut nl.i);
        iv.clear();
        iv.par_extend(
            (0..n)
                .into_par_iter()
                .with_min_len(1024)
                .flat_map_iter(|i| std::iter::repeat_n(i as u32, (rs[i + 1] - rs[i]) as usize)),
        );
        nl.i = iv;
        nl.out = Vec::new();
        // the j-side buffer is laid out anew: every pair writes its output once
        nl.live.clear();
        nl.live.resize(total, 1);
        // incidence: the pairs grouped by second particle (stable), and each pair's slot
        let (inc_start, inc, slot) = super::par::counting_sort(&nl.j, n);
        nl.inc_start = inc_start;
        nl.inc = inc;
        nl.slot = slot;
        // no per-pair constants: R*, m* and γ are recomputed in the kernel
        nl.stat = Vec::new();
        self.nl = nl;
        // --- 5. wall candidates
        self.build_wall_candidates(&new_of_old, identity, &cells, &ranges);
        // (in parallel: 24 B per particle)
        self.ref_x.clear();
        self.ref_x
            .par_extend(self.p.x.par_iter().with_min_len(4096).copied());
        for w in self.walls.iter_mut() {
            w.disp_since_rebuild = 0.0;
        }
        // new pair counts: re-balance the thread ranges; particles may have changed
        self.tpart = Default::default();
        self.wprefix = Default::default();
        self.hints = None;
        self.need_rebuild = false;
    }
}

/// Tangential histories of the previous list, by the new first index.
enum OldHist<'a> {
    /// Particles renumbered: (i, j, history) with a non-zero history, grouped by i.
    Bucketed {
        start: Vec<u32>,
        list: Vec<(u32, u32, V3)>,
    },
    /// Numbering unchanged: the old list's own rows.
    Same {
        row_start: &'a [u32],
        j: &'a [u32],
        hist: &'a [V3],
    },
}

impl OldHist<'_> {
    /// History of pair (i, j), i < j (zero if it had none).
    #[inline(always)]
    fn find(&self, i: usize, j: u32) -> V3 {
        match self {
            OldHist::Bucketed { start, list } => {
                for e in &list[start[i] as usize..start[i + 1] as usize] {
                    if e.1 == j {
                        return e.2;
                    }
                }
            }
            OldHist::Same {
                row_start,
                j: oj,
                hist,
            } => {
                for k in row_start[i] as usize..row_start[i + 1] as usize {
                    if oj[k] == j {
                        return hist[k];
                    }
                }
            }
        }
        V3::zeros()
    }
}

/// Groups items by a key in 0..n (stable): returns (start offsets, items).
fn bucket<T: Copy>(n: usize, items: &[T], key: impl Fn(&T) -> u32) -> (Vec<u32>, Vec<T>) {
    let mut start = vec![0u32; n + 1];
    let mut sorted = true;
    let mut last = 0u32;
    for e in items {
        let k = key(e);
        sorted &= k >= last;
        last = k;
        start[k as usize + 1] += 1;
    }
    for k in 0..n {
        start[k + 1] += start[k];
    }
    if sorted {
        // already grouped (no re-sort since the last rebuild): stable as is
        return (start, items.to_vec());
    }
    let mut fill = start.clone();
    let mut out: Vec<T> = Vec::with_capacity(items.len());
    // stable placement via index array
    let mut idx = vec![0usize; items.len()];
    for (k, e) in items.iter().enumerate() {
        let b = key(e) as usize;
        idx[fill[b] as usize] = k;
        fill[b] += 1;
    }
    for &k in &idx {
        out.push(items[k]);
    }
    (start, out)
}

#[allow(clippy::needless_range_loop)]
/// Half-shell linked-cell search (each pair once: own cell with j after i, plus the 13
/// forward neighbour cells), then rows by first index, sorted by j, with the old history.
/// Returns rows in the same (lens, js, hist) chunk format as the full search.
#[allow(clippy::too_many_arguments)]
fn half_shell_pairs(
    n: usize,
    ranges: &[(usize, usize)],
    g: &super::Grid,
    cells: &[u32],
    cell_start: &[u32],
    cell_items: &[u32],
    cpos: &[[f64; 4]],
    p: &super::Particles,
    has_bodies: bool,
    skin: f64,
    oldh: &OldHist,
) -> Vec<(Vec<u32>, Vec<u32>, Vec<V3>)> {
    let (nx, ny, nz) = (g.dims[0] as isize, g.dims[1] as isize, g.dims[2] as isize);
    // forward cells as (dz, dy, x0 offset, x1 offset)
    const FWD: [(isize, isize, isize, isize); 5] = [
        (0, 0, 1, 1),
        (0, 1, -1, 1),
        (1, -1, -1, 1),
        (1, 0, -1, 1),
        (1, 1, -1, 1),
    ];
    let found: Vec<Vec<(u32, u32)>> =
        super::par::each_part(ranges.to_vec(), |_, (ia, ib): (usize, usize)| {
            let mut out = Vec::with_capacity(CHUNK * 4);
            for i in ia..ib {
                let xi = p.x[i];
                let ri = p.r[i];
                let bi = p.body[i];
                let rs0 = ri + skin;
                let ci = cells[i] as usize;
                let cx = (ci % g.dims[0]) as isize;
                let cy = ((ci / g.dims[0]) % g.dims[1]) as isize;
                let cz = (ci / (g.dims[0] * g.dims[1])) as isize;
                let test = |k: usize, out: &mut Vec<(u32, u32)>| {
                    let q = cpos[k];
                    let (dx, dy, dz) = (xi.x - q[0], xi.y - q[1], xi.z - q[2]);
                    let cut = rs0 + q[3];
                    if dx * dx + dy * dy + dz * dz < cut * cut {
                        let j = cell_items[k] as usize;
                        if has_bodies && bi != NO_BODY && p.body[j] == bi {
                            return;
                        }
                        out.push(if i < j {
                            (i as u32, j as u32)
                        } else {
                            (j as u32, i as u32)
                        });
                    }
                };
                // own cell: items are ascending by index, take those after i
                for k in cell_start[ci] as usize..cell_start[ci + 1] as usize {
                    if cell_items[k] as usize > i {
                        test(k, &mut out);
                    }
                }
                for &(dz, dy, x0, x1) in &FWD {
                    let (z, y) = (cz + dz, cy + dy);
                    if z < 0 || z >= nz || y < 0 || y >= ny {
                        continue;
                    }
                    let xa = (cx + x0).max(0);
                    let xb = (cx + x1).min(nx - 1);
                    if xa > xb {
                        continue;
                    }
                    let row = (z as usize * g.dims[1] + y as usize) * g.dims[0];
                    let s = cell_start[row + xa as usize] as usize;
                    let e = cell_start[row + xb as usize + 1] as usize;
                    for k in s..e {
                        test(k, &mut out);
                    }
                }
            }
            out
        });
    // rows by first index (stable counting sort), then each row sorted by j; the parts
    // concatenated in parallel
    let found: Vec<(u32, u32)> = {
        let mut offs = Vec::with_capacity(found.len() + 1);
        offs.push(0usize);
        for f in &found {
            offs.push(offs[offs.len() - 1] + f.len());
        }
        let mut all = vec![(0u32, 0u32); offs[offs.len() - 1]];
        super::par::split_at_offsets(&mut all, &offs)
            .into_par_iter()
            .zip(found.par_iter())
            .for_each(|(d, f)| d.copy_from_slice(f));
        all
    };
    let keys: Vec<u32> = found.par_iter().with_min_len(4096).map(|e| e.0).collect();
    let (start, order, _) = super::par::counting_sort(&keys, n);
    let mut js: Vec<u32> = order
        .par_iter()
        .with_min_len(4096)
        .map(|&o| found[o as usize].1)
        .collect();
    // rows split by pairs (+ 2 per particle)
    let cost: Vec<u64> = (0..=n).map(|i| start[i] as u64 + 2 * i as u64).collect();
    let ranges: Vec<(usize, usize)> = super::par::balanced_ranges(&cost, super::par::threads())
        .windows(2)
        .map(|w| (w[0], w[1]))
        .collect();
    let offs: Vec<usize> = std::iter::once(0)
        .chain(ranges.iter().map(|r| start[r.1] as usize))
        .collect();
    let parts: Vec<(&mut [u32], (usize, usize))> = super::par::split_at_offsets(&mut js, &offs)
        .into_iter()
        .zip(ranges.iter().copied())
        .collect();
    super::par::each_part(parts, |_, (part, (i0, i1))| {
        let base = start[i0] as usize;
        let mut lens = Vec::with_capacity(i1 - i0);
        let mut hs = Vec::with_capacity(part.len());
        for i in i0..i1 {
            let (a, b) = (start[i] as usize - base, start[i + 1] as usize - base);
            let row = &mut part[a..b];
            row.sort_unstable();
            for &j in row.iter() {
                hs.push(oldh.find(i, j));
            }
            lens.push((b - a) as u32);
        }
        (lens, part.to_vec(), hs)
    })
}
