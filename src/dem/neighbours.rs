//! Neighbour search: a counting-sort cell list feeding a Verlet pair list with a skin.
//!
//! The pair list holds every pair closer than the sum of radii plus `reach` (skin plus the
//! longest attraction range); it is rebuilt only when some particle moved more than half the
//! skin since the last build. Each pair carries its [`ContactHistory`], which is handed over by
//! the pair's stable ids at every rebuild, so it survives both rebuilds and reordering. Every
//! so many rebuilds the particles are reordered along a Morton (Z-order) curve of their cells,
//! which keeps neighbours close in memory.
//!
//! For the deterministic gather, each particle has a compressed list of its incident pairs in
//! ascending pair order (`offsets`, `incidence`).

use super::contact::ContactHistory;
use super::particles::Particles;
use super::Vec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;

/// A pair of particle indices (i < j at build time).
pub type Pair = [u32; 2];

/// How a rebuild takes over the contact history of the previous list.
pub enum HistoryCarry {
    /// Particles kept their indices since the last build: look each pair up in the old list
    /// (its pairs are grouped by i and sorted by j), no hashing needed.
    SameIndices,
    /// Particles were reordered: histories keyed by stable ids (see
    /// [`NeighbourList::take_history`]).
    ByIds(FxHashMap<u64, ContactHistory>),
}

/// The Verlet pair list with per-pair history.
#[derive(Clone, Default)]
pub struct NeighbourList {
    /// Candidate pairs.
    pub pairs: Vec<Pair>,
    /// History of each pair.
    pub history: Vec<ContactHistory>,
    /// `offsets[p]..offsets[p + 1]` index `incidence` for particle p.
    pub offsets: Vec<u32>,
    /// Pair index × 2 + side (0: the particle is i, 1: it is j).
    pub incidence: Vec<u32>,
    reference: Vec<Vec3>,
    /// Number of builds so far.
    pub builds: u64,
}

/// Spreads the low 21 bits of `v` three apart (for Morton codes).
fn spread3(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | x << 32) & 0x1f00000000ffff;
    x = (x | x << 16) & 0x1f0000ff0000ff;
    x = (x | x << 8) & 0x100f00f00f00f00f;
    x = (x | x << 4) & 0x10c30c30c30c30c3;
    x = (x | x << 2) & 0x1249249249249249;
    x
}

/// A uniform grid of cells over the particles' bounding box.
struct CellGrid {
    origin: Vec3,
    inv_cell: f64,
    dims: [usize; 3],
}

impl CellGrid {
    fn new(particles: &Particles, cell: f64) -> Self {
        let (lo, hi) = bounding_box(&particles.position);
        let n = particles.len().max(1);
        let mut cell = cell;
        // A particle that flew far away must not make the grid explode.
        loop {
            // Saturating: a particle flung to a huge distance must widen the cells, not wrap
            // the count around to zero.
            let dims = [
                (((hi.x - lo.x) / cell) as usize).saturating_add(1),
                (((hi.y - lo.y) / cell) as usize).saturating_add(1),
                (((hi.z - lo.z) / cell) as usize).saturating_add(1),
            ];
            if dims[0].saturating_mul(dims[1]).saturating_mul(dims[2]) <= 8 * n + 4096 {
                return Self {
                    origin: lo,
                    inv_cell: 1.0 / cell,
                    dims,
                };
            }
            cell *= 1.5;
        }
    }

    #[inline]
    fn coords(&self, p: Vec3) -> [usize; 3] {
        let d = (p - self.origin) * self.inv_cell;
        [
            (d.x as usize).min(self.dims[0] - 1),
            (d.y as usize).min(self.dims[1] - 1),
            (d.z as usize).min(self.dims[2] - 1),
        ]
    }

    #[inline]
    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    fn len(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }
}

/// Bounding box of a set of points (deterministic parallel min/max).
pub fn bounding_box(points: &[Vec3]) -> (Vec3, Vec3) {
    points
        .par_iter()
        .with_min_len(4096)
        .fold(
            || (Vec3::splat(f64::INFINITY), Vec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        )
        .reduce(
            || (Vec3::splat(f64::INFINITY), Vec3::splat(f64::NEG_INFINITY)),
            |a, b| (a.0.min(b.0), a.1.max(b.1)),
        )
}

/// Key of a pair by stable ids, independent of order.
#[inline]
fn pair_key(a: u32, b: u32) -> u64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    ((lo as u64) << 32) | hi as u64
}

impl NeighbourList {
    /// True when some particle moved more than `skin / 2` since the last build (or there was
    /// none yet), or when the extra wall motion `wall_moved` plus particle motion exceeds it.
    pub fn needs_rebuild(&self, positions: &[Vec3], skin: f64, wall_moved: f64) -> bool {
        if self.reference.len() != positions.len() {
            return true;
        }
        let max2 = positions
            .par_iter()
            .zip(self.reference.par_iter())
            .with_min_len(4096)
            .map(|(p, r)| (*p - *r).length_squared())
            .reduce(|| 0.0, f64::max);
        let max = max2.sqrt();
        2.0 * max > skin || max + wall_moved > skin
    }

    /// Histories worth keeping, keyed by the pair's stable ids.
    pub fn take_history(&mut self, ids: &[u32]) -> FxHashMap<u64, ContactHistory> {
        let mut map = FxHashMap::default();
        map.reserve(self.pairs.len() / 2);
        for (k, &[i, j]) in self.pairs.iter().enumerate() {
            let h = self.history[k];
            if !h.is_empty() {
                map.insert(pair_key(ids[i as usize], ids[j as usize]), h);
            }
        }
        map
    }

    /// The permutation that orders particles along the Morton curve of cells of size `cell`.
    pub fn spatial_order(particles: &Particles, cell: f64) -> Vec<u32> {
        let grid = CellGrid::new(particles, cell);
        let mut keyed: Vec<(u64, u32)> = particles
            .position
            .par_iter()
            .enumerate()
            .map(|(k, &p)| {
                let c = grid.coords(p);
                let code =
                    spread3(c[0] as u64) | spread3(c[1] as u64) << 1 | spread3(c[2] as u64) << 2;
                (code, k as u32)
            })
            .collect();
        keyed.par_sort_unstable();
        keyed.into_iter().map(|(_, k)| k).collect()
    }

    /// Builds the list of pairs closer than R_i + R_j + `reach`, taking over the histories
    /// of the previous list as `carry` says.
    pub fn build(&mut self, particles: &Particles, reach: f64, carry: &HistoryCarry) {
        let n = particles.len();
        let cell = 2.0 * particles.max_radius() + reach;
        let grid = CellGrid::new(particles, cell.max(1e-9));
        // Counting sort of particles into cells.
        let cell_of: Vec<u32> = particles
            .position
            .par_iter()
            .with_min_len(4096)
            .map(|&p| grid.index(grid.coords(p)) as u32)
            .collect();
        let mut start = vec![0u32; grid.len() + 1];
        for &c in &cell_of {
            start[c as usize + 1] += 1;
        }
        for c in 0..grid.len() {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut sorted = vec![0u32; n];
        for (k, &c) in cell_of.iter().enumerate() {
            sorted[fill[c as usize] as usize] = k as u32;
            fill[c as usize] += 1;
        }
        let pos = &particles.position;
        let rad = &particles.radius;
        let chunks: Vec<Vec<Pair>> = (0..n)
            .into_par_iter()
            .with_min_len(1024)
            .fold(Vec::new, |mut acc, i| {
                let pi = pos[i];
                let ri = rad[i];
                let c = grid.coords(pi);
                let first = acc.len();
                for dz in -1i64..=1 {
                    let z = c[2] as i64 + dz;
                    if z < 0 || z >= grid.dims[2] as i64 {
                        continue;
                    }
                    for dy in -1i64..=1 {
                        let y = c[1] as i64 + dy;
                        if y < 0 || y >= grid.dims[1] as i64 {
                            continue;
                        }
                        let row = (z as usize * grid.dims[1] + y as usize) * grid.dims[0];
                        let x0 = c[0].saturating_sub(1);
                        let x1 = (c[0] + 1).min(grid.dims[0] - 1);
                        // Cells x0..=x1 of one row are contiguous in `sorted`.
                        let s = start[row + x0] as usize;
                        let e = start[row + x1 + 1] as usize;
                        for &j in &sorted[s..e] {
                            if (j as usize) <= i {
                                continue;
                            }
                            let cut = ri + rad[j as usize] + reach;
                            if (pos[j as usize] - pi).length_squared() < cut * cut {
                                acc.push([i as u32, j]);
                            }
                        }
                    }
                }
                acc[first..].sort_unstable_by_key(|p| p[1]);
                acc
            })
            .collect();
        let pairs = chunks.concat();
        self.history = match carry {
            HistoryCarry::SameIndices if self.offsets.len() == n + 1 => {
                // Rows of the old list: pairs with first index i start at row[i].
                let mut row = vec![0u32; n + 1];
                for &[i, _] in &self.pairs {
                    row[i as usize + 1] += 1;
                }
                for k in 0..n {
                    row[k + 1] += row[k];
                }
                let (old_pairs, old_history) = (&self.pairs, &self.history);
                pairs
                    .par_iter()
                    .with_min_len(4096)
                    .map(|&[i, j]| {
                        let seg =
                            &old_pairs[row[i as usize] as usize..row[i as usize + 1] as usize];
                        match seg.binary_search_by_key(&j, |p| p[1]) {
                            Ok(k) => old_history[row[i as usize] as usize + k],
                            Err(_) => ContactHistory::default(),
                        }
                    })
                    .collect()
            }
            HistoryCarry::SameIndices => vec![ContactHistory::default(); pairs.len()],
            HistoryCarry::ByIds(old) => {
                let ids = &particles.id;
                pairs
                    .par_iter()
                    .with_min_len(4096)
                    .map(|&[i, j]| {
                        old.get(&pair_key(ids[i as usize], ids[j as usize]))
                            .copied()
                            .unwrap_or_default()
                    })
                    .collect()
            }
        };
        self.pairs = pairs;
        // Incidence lists in ascending pair order: the gather sums in this fixed order.
        self.offsets = vec![0; n + 1];
        for &[i, j] in &self.pairs {
            self.offsets[i as usize + 1] += 1;
            self.offsets[j as usize + 1] += 1;
        }
        for k in 0..n {
            self.offsets[k + 1] += self.offsets[k];
        }
        let mut fill = self.offsets.clone();
        self.incidence = vec![0; 2 * self.pairs.len()];
        for (k, &[i, j]) in self.pairs.iter().enumerate() {
            self.incidence[fill[i as usize] as usize] = (k as u32) << 1;
            fill[i as usize] += 1;
            self.incidence[fill[j as usize] as usize] = ((k as u32) << 1) | 1;
            fill[j as usize] += 1;
        }
        self.reference = particles.position.clone();
        self.builds += 1;
    }

    /// Positions at the last build (empty before the first).
    pub fn reference(&self) -> &[Vec3] {
        &self.reference
    }

    /// Forgets the reference positions so the next step rebuilds.
    pub fn invalidate(&mut self) {
        self.reference.clear();
    }
}

crate::persist_fields!(NeighbourList {
    pairs,
    history,
    offsets,
    incidence,
    reference,
    builds,
});
