//! Neighbour search: cell (bin) lists and a Verlet list with a skin, rebuilt when any particle (or
//! the driven wall) has moved more than skin/2 since the last build, as LIGGGHTS does by default.
//!
//! At each build the particles are sorted by cell (counting sort), so that neighbours are close in
//! memory; the pair list is a flat CSR array holding each pair once (j > i) with its tangential
//! contact history beside it, and the histories are carried over to the new list by particle id.

use crate::dem::particles::Particles;
use crate::dem::walls::Wall;
use crate::math::Vec3;

/// The box the bins cover, and which axes are periodic.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Geometry {
    pub lo: Vec3,
    pub hi: Vec3,
    pub periodic: [bool; 3],
}

impl Geometry {
    pub fn length(&self) -> Vec3 {
        self.hi - self.lo
    }

    /// Minimum-image displacement on periodic axes (valid while |d| < L, which holds between builds).
    #[inline(always)]
    pub fn min_image(&self, d: &mut Vec3, len: &Vec3) {
        for a in 0..3 {
            if self.periodic[a] {
                let half = 0.5 * len[a];
                if d[a] > half {
                    d[a] -= len[a];
                } else if d[a] < -half {
                    d[a] += len[a];
                }
            }
        }
    }

    /// Map positions on periodic axes back into [lo, hi).
    pub fn wrap(&self, x: &mut [Vec3]) {
        let len = self.length();
        for p in x.iter_mut() {
            for a in 0..3 {
                if self.periodic[a] {
                    let mut v = p[a];
                    if v < self.lo[a] || v >= self.hi[a] {
                        v = self.lo[a] + (v - self.lo[a]).rem_euclid(len[a]);
                        if v >= self.hi[a] {
                            v = self.lo[a];
                        }
                        p[a] = v;
                    }
                }
            }
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct NeighborList {
    pub skin: f64,
    /// Pairs of particle i: `partner[start[i]..start[i + 1]]`, every partner j > i.
    pub start: Vec<u32>,
    pub partner: Vec<u32>,
    /// Tangential shear displacement per pair (zero when not in contact).
    pub shear: Vec<Vec3>,
    /// Particle-wall candidates (particle, wall), sorted.
    pub wall_pairs: Vec<(u32, u32)>,
    pub wall_shear: Vec<Vec3>,
    /// Positions at the last build.
    pub x_build: Vec<Vec3>,
    /// Wall offsets at the last build.
    pub wall_offset_build: Vec<f64>,
    /// Number of builds so far.
    pub builds: u64,
    /// Bins: counts per axis, and the first particle of each cell (particles are sorted by cell).
    pub ncell: [usize; 3],
    pub cell_start: Vec<u32>,
    pub cell_size: Vec3,
}

fn cell_coord(x: f64, lo: f64, inv: f64, n: usize) -> usize {
    let c = ((x - lo) * inv).floor();
    if c <= 0.0 || c.is_nan() {
        0
    } else if c >= (n - 1) as f64 {
        n - 1
    } else {
        c as usize
    }
}

impl NeighborList {
    pub fn new(skin: f64) -> NeighborList {
        NeighborList { skin, ..Default::default() }
    }

    /// True when a rebuild is due: some particle moved more than skin/2 since the last build
    /// (`max_disp_sq` is the largest squared displacement, tracked by the integrator), or a wall did.
    pub fn needs_rebuild(&self, max_disp_sq: f64, walls: &[Wall]) -> bool {
        let half = 0.5 * self.skin;
        if max_disp_sq > half * half {
            return true;
        }
        walls.iter().zip(&self.wall_offset_build).any(|(w, &o)| (w.offset - o).abs() > half)
    }

    /// Rebuild: wrap periodic positions, sort particles by cell, build the pair and wall lists,
    /// carry the contact histories over.
    pub fn build(&mut self, p: &mut Particles, walls: &[Wall], geo: &Geometry) {
        let n = p.len();
        geo.wrap(&mut p.x);
        let r_max = p.radius.iter().cloned().fold(0.0, f64::max);
        let cut_max = 2.0 * r_max + self.skin;
        let len = geo.length();

        // Bin geometry: cells at least cut_max wide, at most ~4 cells per particle.
        let mut size = cut_max.max(1e-300);
        let ncell = loop {
            let nc = [0, 1, 2].map(|a| ((len[a] / size).floor() as usize).max(1));
            if (nc[0] as f64) * (nc[1] as f64) * (nc[2] as f64) <= 4.0 * n as f64 + 64.0 {
                break nc;
            }
            size *= 1.26;
        };
        self.ncell = ncell;
        self.cell_size = Vec3::new(len[0] / ncell[0] as f64, len[1] / ncell[1] as f64, len[2] / ncell[2] as f64);
        let inv = Vec3::new(1.0 / self.cell_size[0], 1.0 / self.cell_size[1], 1.0 / self.cell_size[2]);
        let total = ncell[0] * ncell[1] * ncell[2];

        // Counting sort by cell.
        let cell_of: Vec<u32> = p
            .x
            .iter()
            .map(|x| {
                let cx = cell_coord(x[0], geo.lo[0], inv[0], ncell[0]);
                let cy = cell_coord(x[1], geo.lo[1], inv[1], ncell[1]);
                let cz = cell_coord(x[2], geo.lo[2], inv[2], ncell[2]);
                ((cz * ncell[1] + cy) * ncell[0] + cx) as u32
            })
            .collect();
        let mut cell_start = vec![0u32; total + 1];
        for &c in &cell_of {
            cell_start[c as usize + 1] += 1;
        }
        for c in 0..total {
            cell_start[c + 1] += cell_start[c];
        }
        let mut fill = cell_start.clone();
        let mut order = vec![0u32; n];
        for (i, &c) in cell_of.iter().enumerate() {
            order[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }

        // Keep the contact histories by particle id before reordering.
        let mut old_pairs: Vec<(u32, u32, Vec3)> = Vec::new();
        for i in 0..self.start.len().saturating_sub(1) {
            for k in self.start[i] as usize..self.start[i + 1] as usize {
                let s = self.shear[k];
                if s != Vec3::zeros() {
                    old_pairs.push((p.id[i], p.id[self.partner[k] as usize], s));
                }
            }
        }
        let mut old_walls: Vec<(u32, u32, Vec3)> = Vec::new();
        for (k, &(i, w)) in self.wall_pairs.iter().enumerate() {
            let s = self.wall_shear[k];
            if s != Vec3::zeros() {
                old_walls.push((p.id[i as usize], w, s));
            }
        }

        p.permute(&order);
        self.cell_start = cell_start;

        // Pair list: for each particle, the partners j > i in its own and the neighbouring cells.
        self.start.clear();
        self.partner.clear();
        self.start.reserve(n + 1);
        let skin = self.skin;
        let mut neighbor_cells: Vec<usize> = Vec::with_capacity(27);
        self.start.push(0);
        for cz in 0..ncell[2] {
            for cy in 0..ncell[1] {
                for cx in 0..ncell[0] {
                    let c = (cz * ncell[1] + cy) * ncell[0] + cx;
                    let (first, last) = (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                    if first == last {
                        continue;
                    }
                    neighbor_cells.clear();
                    for dz in -1i64..=1 {
                        for dy in -1i64..=1 {
                            for dx in -1i64..=1 {
                                let mut q = [cx as i64 + dx, cy as i64 + dy, cz as i64 + dz];
                                let mut ok = true;
                                for a in 0..3 {
                                    let na = ncell[a] as i64;
                                    if q[a] < 0 || q[a] >= na {
                                        if geo.periodic[a] {
                                            q[a] = q[a].rem_euclid(na);
                                        } else {
                                            ok = false;
                                        }
                                    }
                                }
                                if ok {
                                    let cc = ((q[2] as usize * ncell[1]) + q[1] as usize) * ncell[0] + q[0] as usize;
                                    // Cells before c hold only particles j < i: those pairs are
                                    // listed from the other side.
                                    if cc >= c {
                                        neighbor_cells.push(cc);
                                    }
                                }
                            }
                        }
                    }
                    neighbor_cells.sort_unstable();
                    neighbor_cells.dedup();
                    for i in first..last {
                        let xi = p.x[i];
                        let ri = p.radius[i];
                        for &cc in &neighbor_cells {
                            let (f2, l2) = (self.cell_start[cc] as usize, self.cell_start[cc + 1] as usize);
                            let from = if cc == c { i + 1 } else { f2 };
                            for j in from..l2 {
                                let mut d = xi - p.x[j];
                                geo.min_image(&mut d, &len);
                                let cut = ri + p.radius[j] + skin;
                                if d.norm_squared() < cut * cut {
                                    self.partner.push(j as u32);
                                }
                            }
                        }
                        // Partners in several cells: keep each particle's list sorted by index.
                        let s = *self.start.last().unwrap() as usize;
                        self.partner[s..].sort_unstable();
                        self.start.push(self.partner.len() as u32);
                    }
                }
            }
        }
        debug_assert_eq!(self.start.len(), n + 1);
        self.shear.clear();
        self.shear.resize(self.partner.len(), Vec3::zeros());

        // Wall candidates.
        self.wall_pairs.clear();
        for i in 0..n {
            for (w, wall) in walls.iter().enumerate() {
                if wall.distance(&p.x[i]) < p.radius[i] + skin {
                    self.wall_pairs.push((i as u32, w as u32));
                }
            }
        }
        self.wall_shear.clear();
        self.wall_shear.resize(self.wall_pairs.len(), Vec3::zeros());

        // Carry the histories over.
        if !old_pairs.is_empty() || !old_walls.is_empty() {
            let mut index_of = vec![0u32; n];
            for (k, &id) in p.id.iter().enumerate() {
                index_of[id as usize] = k as u32;
            }
            for (ida, idb, s) in old_pairs {
                let (a, b) = (index_of[ida as usize], index_of[idb as usize]);
                let (i, j, s) = if a < b { (a, b, s) } else { (b, a, -s) };
                let range = self.start[i as usize] as usize..self.start[i as usize + 1] as usize;
                if let Ok(pos) = self.partner[range.clone()].binary_search(&j) {
                    self.shear[range.start + pos] = s;
                }
            }
            for (id, w, s) in old_walls {
                let i = index_of[id as usize];
                if let Ok(pos) = self.wall_pairs.binary_search(&(i, w)) {
                    self.wall_shear[pos] = s;
                }
            }
        }

        self.x_build.clear();
        self.x_build.extend_from_slice(&p.x);
        self.wall_offset_build = walls.iter().map(|w| w.offset).collect();
        self.builds += 1;
    }

    /// Position of pair (i, j), i < j, in the list.
    pub fn find(&self, i: usize, j: usize) -> Option<usize> {
        let range = self.start[i] as usize..self.start[i + 1] as usize;
        self.partner[range.clone()].binary_search(&(j as u32)).ok().map(|k| range.start + k)
    }
}
