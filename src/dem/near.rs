//! The near list: the pairs of the neighbour list that can touch soon, for quasi-static scenes.
//!
//! The neighbour list holds every pair closer than the radii plus the skin (0.5 mm in the
//! benchmark beds), and every time step tests all of them for contact. In a settled bed a third
//! of those candidates are not touching and stay apart for thousands of steps. The near list is
//! the sub-list of pairs closer than the radii plus a smaller skin `s2`; while it is valid, the
//! force pass runs over it instead of the whole list.
//!
//! Validity, from the displacements the neighbour trigger already measures: let `D(t)` be the
//! largest distance of a particle from its position at the neighbour build (`max_disp_sq` of the
//! step), and `D1` that distance when the near list was built. A particle has moved at most
//! `D(t) + D1` since then, so a pair left out (at least `radsum + s2` apart) is still more than
//! `radsum` apart while `2 (D(t) + D1) < s2`: it does not touch, its history stays zero, and it
//! adds nothing. The list is a subsequence of the neighbour list in the same order, so every
//! force and torque is the same sum in the same order: **the same bits** with or without it.
//! The test keeps a margin of 0.1% of `s2` (far above rounding errors of the positions).
//!
//! It is a cache, not state: it is rebuilt from the neighbour list when needed, two worlds that
//! differ only in it compare equal, and a world copied without it continues bit for bit.
//! It is built only where it pays: on a neighbour list that has already lived
//! `MIN_AGE` steps (a gas, which rebuilds every few steps, never uses it) and with room left for
//! the particles to move (`D < s2 / 8`).

use crate::dem::neighbor::{Geometry, NeighborList};
use crate::dem::particles::Particles;
use crate::math::Vec3;

/// `s2` as a fraction of the neighbour skin.
pub const SKIN_FRACTION: f64 = 0.2;

/// Steps a neighbour list must have lived before a near list is built on it.
pub const MIN_AGE: u64 = 16;

/// Whether worlds use near lists (the default); off, every step tests the whole neighbour list
/// (the same bits: for tests and benchmarks to compare the two).
pub static ENABLED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

#[derive(Clone, Debug, Default)]
pub struct NearList {
    /// Pairs of particle i: `partner[start[i]..start[i + 1]]`, as in `NeighborList`.
    pub start: Vec<u32>,
    pub partner: Vec<u32>,
    pub owner: Vec<u32>,
    /// The index of each pair in the neighbour list (where its history is kept).
    pub pair: Vec<u32>,
    /// The skin s2.
    pub skin: f64,
    /// `D1`: the largest displacement from the neighbour build positions when built.
    d1: f64,
    /// The neighbour list's build count it belongs to (`NeighborList::builds`).
    builds: u64,
    valid: bool,
    /// Near lists built so far (for tests and the benchmark's report).
    pub count: u64,
}

/// A cache: never part of a world's state (see the module docs).
impl PartialEq for NearList {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl NearList {
    /// Still valid for this step, whose largest displacement from the build positions is `d`.
    pub fn valid_for(&self, nl: &NeighborList, d: f64) -> bool {
        self.valid && self.builds == nl.builds && 2.0 * (d + self.d1) < 0.999 * self.skin
    }

    /// Worth building now: the neighbour list is `age` steps old and the particles are `d` from
    /// its build positions.
    pub fn worth_building(&self, skin: f64, age: u64, d: f64) -> bool {
        skin > 0.0 && age >= MIN_AGE && d.is_finite() && 8.0 * d < skin
    }

    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// Build from the neighbour list at the current positions, `d` the largest displacement from
    /// its build positions. The histories of the pairs left out are set to zero: they do not
    /// touch now (so the force pass of this step would have zeroed them), and stay apart while the
    /// list is valid.
    pub fn build(&mut self, nl: &mut NeighborList, p: &Particles, geo: &Geometry, skin: f64, d: f64) {
        let n = p.len();
        let len = geo.length();
        self.start.clear();
        self.partner.clear();
        self.owner.clear();
        self.pair.clear();
        crate::dem::memory::reserve(&mut self.start, n + 1);
        let history = !nl.shear.is_empty();
        for i in 0..n {
            self.start.push(self.partner.len() as u32);
            let (xi, ri, wrap) = (p.x[i], p.radius[i], nl.wrap[i]);
            for k in nl.start[i] as usize..nl.start[i + 1] as usize {
                let j = nl.partner[k] as usize;
                let mut dv: Vec3 = xi - p.x[j];
                if wrap {
                    geo.min_image(&mut dv, &len);
                }
                let lim = ri + p.radius[j] + skin;
                // Kept unless clearly apart (a NaN distance is kept: the force pass reports it).
                #[allow(clippy::neg_cmp_op_on_partial_ord)]
                if !(dv.norm_squared() >= lim * lim) {
                    self.partner.push(j as u32);
                    self.owner.push(i as u32);
                    self.pair.push(k as u32);
                } else if history {
                    nl.shear[k] = Vec3::zeros();
                }
            }
        }
        self.start.push(self.partner.len() as u32);
        self.skin = skin;
        self.d1 = d;
        self.builds = nl.builds;
        self.valid = true;
        self.count += 1;
    }
}
