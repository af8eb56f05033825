//! The force kernel: gravity, particle-particle and particle-wall contacts.
//!
//! The kernel is specialised at initialization on the features a scene uses (`Features`), as const
//! generic parameters, so a scene pays nothing for what it does not use: tangential history and
//! rotation, gravity, several materials, polydispersity, periodic axes (walls cost nothing when there
//! are none: their list is empty). The specialised and the general kernel compute the same
//! expressions, so where the physics is the same the results are bit-identical.
//!
//! The pair list is processed in slabs of whole cell layers (`Slabs`). A pair (i, j) is stored under
//! i < j, and j lies in i's cell layer or a later one (or, across a periodic z boundary, in the last
//! layers), so slab s writes forces only to slabs s and s + 1 (and slab 0 to the last slab). The slabs
//! are processed in three colours (s mod 3): within a colour no two slabs write the same particle, so
//! they may run in parallel. The order of every sum is fixed by the slab decomposition, which depends
//! on the particles only, not on the number of threads: results are bit-identical whether one thread
//! or several run them.

use crate::dem::contact::fast::{self, Kin, LawConsts, V};
use crate::dem::contact::NormalLaw;
use crate::dem::material::MaterialTable;
use crate::dem::neighbor::{Geometry, NeighborList};
use crate::dem::particles::Particles;
use crate::dem::walls::Wall;
use crate::math::Vec3;

/// What a scene uses; each `false` selects a cheaper kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Features {
    /// Tangential history, torques and rotation.
    pub tangential: bool,
    pub periodic: bool,
    pub gravity: bool,
    /// More than one material: look the pair constants up per contact.
    pub multi_material: bool,
    /// More than one radius (or mass): effective radius and mass per contact.
    pub polydisperse: bool,
}

impl Features {
    /// Every feature on: the general kernel (for comparisons).
    pub const GENERAL: Features = Features { tangential: true, periodic: true, gravity: true, multi_material: true, polydisperse: true };
}

/// The worst overlap of a pass (for the explosion check).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Worst {
    /// Overlap / smaller radius.
    pub ratio: f64,
    pub i: u32,
    /// Partner particle, or `WALL_BASE - wall` for a wall contact.
    pub j: u32,
    pub deltan: f64,
}

pub const WALL_BASE: u32 = u32::MAX;

impl Worst {
    fn merge(&mut self, o: &Worst) {
        if o.ratio > self.ratio {
            *self = *o;
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassStats {
    pub n_contacts: usize,
    pub worst: Worst,
    /// Sum of the normal forces on the driven wall.
    pub wall_force: f64,
}

/// Contiguous particle ranges of whole cell layers, balanced by particle count; a multiple of 3 of
/// them (or one, for small systems).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Slabs {
    /// Slab s holds particles bounds[s]..bounds[s + 1].
    pub bounds: Vec<usize>,
}

/// Particles per slab to aim at: big enough that a slab's work dwarfs a task's overhead.
const SLAB_TARGET: usize = 2048;

impl Slabs {
    /// Decompose along the slowest-varying cell axis (z: cells are sorted z-major).
    pub fn new(nl: &NeighborList, n: usize) -> Slabs {
        let layers = nl.ncell[2];
        let per_layer = nl.ncell[0] * nl.ncell[1];
        let wanted = (n / SLAB_TARGET).min(layers / 2);
        let count = wanted / 3 * 3;
        if count < 3 || nl.cell_start.len() < layers * per_layer + 1 {
            return Slabs { bounds: vec![0, n] };
        }
        let mut bounds = vec![0usize];
        let mut prev_layer = 0usize;
        for s in 1..count {
            let target = s * n / count;
            // Every slab spans at least one layer; leave one for each slab still to come.
            let max_layer = layers - (count - s);
            let mut l = prev_layer + 1;
            while l < max_layer && (nl.cell_start[l * per_layer] as usize) < target {
                l += 1;
            }
            bounds.push(nl.cell_start[l * per_layer] as usize);
            prev_layer = l;
        }
        bounds.push(n);
        Slabs { bounds }
    }

    pub fn len(&self) -> usize {
        self.bounds.len() - 1
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A raw pointer that may be shared between the tasks of one colour: they write disjoint elements.
#[derive(Clone, Copy)]
pub(crate) struct SharedMut<T>(pub(crate) *mut T);
unsafe impl<T> Send for SharedMut<T> {}
unsafe impl<T> Sync for SharedMut<T> {}

/// Everything a pass reads, and the pointers it writes through.
struct Ctx<'a> {
    law: NormalLaw,
    limit: bool,
    dt: f64,
    len: Vec3,
    geo: &'a Geometry,
    mats: &'a MaterialTable,
    walls: &'a [Wall],
    x: &'a [Vec3],
    v: &'a [Vec3],
    omega: &'a [Vec3],
    radius: &'a [f64],
    mass: &'a [f64],
    material: &'a [u32],
    start: &'a [u32],
    partner: &'a [u32],
    /// The particle i of each pair (`NeighborList::owner`).
    owner: &'a [u32],
    /// Per particle: take the minimum image of its pairs' displacements (`NeighborList::wrap`).
    wrap: &'a [bool],
    wall_pairs: &'a [(u32, u32)],
    f: SharedMut<Vec3>,
    torque: SharedMut<Vec3>,
    shear: SharedMut<Vec3>,
    wall_shear: SharedMut<Vec3>,
    /// Monodisperse, single-material constants (used when the features say so).
    r_eff0: f64,
    m_eff0: f64,
    /// Prefetch the partners' lines in the dense candidate loop (`PREFETCH_FROM_PARTICLES`).
    prefetch: bool,
    /// The form of the batch evaluation (`Evaluation::chosen`).
    evaluation: u8,
}

/// From this many particles on (`PREFETCH_FROM_PARTICLES`, the default), the dense candidate
/// loop prefetches the partners' velocities, spins, forces and torques (software prefetch changes
/// no value). Measured with alternating `perf scaling-child` runs (docs/performance.md, ninth
/// round): 1.07x at 10^6 particles, 1.02x at 10^5, none at 10^4, where the arrays are in the
/// caches and the bed was up to 3% slower.
pub const PREFETCH_MIN_PARTICLES: usize = 50_000;

/// The particle count from which the dense candidate loop prefetches: `PREFETCH_MIN_PARTICLES`,
/// changed only by tests (to run the prefetching path on small scenes: the same bits).
pub static PREFETCH_FROM_PARTICLES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(PREFETCH_MIN_PARTICLES);

unsafe impl Sync for Ctx<'_> {}

pub use crate::dem::exec::Exec;

/// Compute all forces and torques. `features` selects the kernel.
#[allow(clippy::too_many_arguments)]
///
/// `reset_done`: every force is already `gravity * mass` (or zero without gravity) and every
/// torque zero, as the fused integrator pass leaves them; else this pass sets them first.
pub fn compute(
    reset_done: bool,
    features: Features,
    law: NormalLaw,
    limit: bool,
    gravity: Vec3,
    p: &mut Particles,
    nl: &mut NeighborList,
    mats: &MaterialTable,
    walls: &[Wall],
    geo: &Geometry,
    slabs: &Slabs,
    exec: &Exec,
    dt: f64,
) -> PassStats {
    macro_rules! go {
        ($t:literal, $p:literal, $g:literal, $m:literal, $d:literal) => {
            run::<$t, $p, $g, $m, $d>(reset_done, law, limit, gravity, p, nl, mats, walls, geo, slabs, exec, dt)
        };
    }
    macro_rules! d {
        ($t:literal, $p:literal, $g:literal, $m:literal) => {
            if features.polydisperse {
                go!($t, $p, $g, $m, true)
            } else {
                go!($t, $p, $g, $m, false)
            }
        };
    }
    macro_rules! m {
        ($t:literal, $p:literal, $g:literal) => {
            if features.multi_material {
                d!($t, $p, $g, true)
            } else {
                d!($t, $p, $g, false)
            }
        };
    }
    macro_rules! g {
        ($t:literal, $p:literal) => {
            if features.gravity {
                m!($t, $p, true)
            } else {
                m!($t, $p, false)
            }
        };
    }
    match (features.tangential, features.periodic) {
        (true, true) => g!(true, true),
        (true, false) => g!(true, false),
        (false, true) => g!(false, true),
        (false, false) => g!(false, false),
    }
}

#[allow(clippy::too_many_arguments)]
fn run<const T: bool, const P: bool, const G: bool, const M: bool, const D: bool>(
    reset_done: bool,
    law: NormalLaw,
    limit: bool,
    gravity: Vec3,
    p: &mut Particles,
    nl: &mut NeighborList,
    mats: &MaterialTable,
    walls: &[Wall],
    geo: &Geometry,
    slabs: &Slabs,
    exec: &Exec,
    dt: f64,
) -> PassStats {
    let n = p.len();
    // Gravity (or zero) first, per slab in parallel (independent writes), unless the fused
    // integrator pass has just done it.
    if !reset_done {
        let f = SharedMut(p.f.as_mut_ptr());
        let t = SharedMut(p.torque.as_mut_ptr());
        let mass = &p.mass;
        let all: Vec<usize> = (0..slabs.len()).collect();
        exec.run(&all, &|s| {
            let (f, t) = (f, t);
            let (lo, hi) = (slabs.bounds[s], slabs.bounds[s + 1]);
            // As slices, so that the loops run without bounds checks (and the zeroing as a
            // memset). SAFETY: slabs are disjoint ranges of particles, so this task alone
            // accesses elements lo..hi of f and torque.
            let fs = unsafe { std::slice::from_raw_parts_mut(f.0.add(lo), hi - lo) };
            if G {
                for (fi, &m) in fs.iter_mut().zip(&mass[lo..hi]) {
                    *fi = gravity * m;
                }
            } else {
                fs.fill(Vec3::zeros());
            }
            if T {
                // SAFETY: as above.
                unsafe { std::slice::from_raw_parts_mut(t.0.add(lo), hi - lo) }.fill(Vec3::zeros());
            }
            PassStats::default()
        });
    }
    let (r0, m0) = if n > 0 { (p.radius[0], p.mass[0]) } else { (0.0, 0.0) };
    let ctx = Ctx {
        law,
        limit,
        dt,
        len: geo.length(),
        geo,
        mats,
        walls,
        x: &p.x,
        v: &p.v,
        omega: &p.omega,
        radius: &p.radius,
        mass: &p.mass,
        material: &p.material,
        start: &nl.start,
        partner: &nl.partner,
        owner: &nl.owner,
        wrap: &nl.wrap,
        wall_pairs: &nl.wall_pairs,
        f: SharedMut(p.f.as_mut_ptr()),
        torque: SharedMut(p.torque.as_mut_ptr()),
        shear: SharedMut(nl.shear.as_mut_ptr()),
        wall_shear: SharedMut(nl.wall_shear.as_mut_ptr()),
        // The same expressions as the polydisperse path computes for two equal particles.
        r_eff0: r0 * r0 / (r0 + r0),
        m_eff0: m0 * m0 / (m0 + m0),
        prefetch: p.len() >= PREFETCH_FROM_PARTICLES.load(std::sync::atomic::Ordering::Relaxed),
        evaluation: Evaluation::chosen(),
    };
    let mut total = PassStats::default();
    let nslab = slabs.len();
    for colour in 0..3usize.min(nslab) {
        let tasks: Vec<usize> = (colour..nslab).step_by(3).collect();
        let results = exec.run(&tasks, &|s| {
            let (a, b) = (slabs.bounds[s], slabs.bounds[s + 1]);
            let (mut st, w) = match law {
                NormalLaw::Hertz => slab_hertz::<T, P, M, D>(&ctx, a, b),
                NormalLaw::Hooke { .. } => (pairs::<T, P, M, D, false>(&ctx, a, b), wall_contacts::<T, M, false>(&ctx, a, b)),
            };
            st.n_contacts += w.n_contacts;
            st.worst.merge(&w.worst);
            st.wall_force = w.wall_force;
            st
        });
        for r in &results {
            total.n_contacts += r.n_contacts;
            total.worst.merge(&r.worst);
            total.wall_force += r.wall_force;
        }
    }
    total
}

#[inline(always)]
fn get<T: Copy>(s: &[T], i: usize) -> T {
    debug_assert!(i < s.len());
    // SAFETY: every index the kernel reads is a particle index (< n) from the neighbour list.
    unsafe { *s.get_unchecked(i) }
}

#[inline(always)]
fn v(a: &Vec3) -> V {
    [a.x, a.y, a.z]
}

#[inline(always)]
fn add_to(p: *mut Vec3, a: V) {
    // SAFETY: the caller owns element p for this colour (module docs).
    unsafe {
        let q = &mut *p;
        q.x += a[0];
        q.y += a[1];
        q.z += a[2];
    }
}

#[inline(always)]
fn sub_from(p: *mut Vec3, a: V) {
    // SAFETY: as add_to.
    unsafe {
        let q = &mut *p;
        q.x -= a[0];
        q.y -= a[1];
        q.z -= a[2];
    }
}

// The force and the torque of a particle updated together: both loads before either store. The
// force and torque arrays are large allocations that may start at the same offset within a page,
// and a load that follows a store to the same address modulo 4 KiB is held up by it ("4K
// aliasing"): force store, then torque load of the same particle, was that case.

/// `*pa -= a; *pb += b`, loads first (see above).
#[inline(always)]
fn sub_add(pa: *mut Vec3, a: V, pb: *mut Vec3, b: V) {
    // SAFETY: as add_to, for both elements.
    unsafe {
        let (qa, qb) = (*pa, *pb);
        *pa = Vec3::new(qa.x - a[0], qa.y - a[1], qa.z - a[2]);
        *pb = Vec3::new(qb.x + b[0], qb.y + b[1], qb.z + b[2]);
    }
}

/// `*pa += a; *pb += b`, loads first (see above).
#[inline(always)]
fn add_add(pa: *mut Vec3, a: V, pb: *mut Vec3, b: V) {
    // SAFETY: as add_to, for both elements.
    unsafe {
        let (qa, qb) = (*pa, *pb);
        *pa = Vec3::new(qa.x + a[0], qa.y + a[1], qa.z + a[2]);
        *pb = Vec3::new(qb.x + b[0], qb.y + b[1], qb.z + b[2]);
    }
}

/// One slab's Hertz contacts: with AVX2 where the processor has it (the same operations, so the
/// same bits: no fused multiply-add is enabled), else the baseline instruction set.
#[inline(always)]
fn slab_hertz<const T: bool, const P: bool, const M: bool, const D: bool>(c: &Ctx, a: usize, b: usize) -> (PassStats, PassStats) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor supports AVX2 (checked above).
            return unsafe { slab_hertz_avx2::<T, P, M, D>(c, a, b) };
        }
    }
    (batched::<T, P, M, D, false>(c, a, b), wall_contacts::<T, M, true>(c, a, b))
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn slab_hertz_avx2<const T: bool, const P: bool, const M: bool, const D: bool>(
    c: &Ctx,
    a: usize,
    b: usize,
) -> (PassStats, PassStats) {
    (batched::<T, P, M, D, true>(c, a, b), wall_contacts::<T, M, true>(c, a, b))
}

/// Four candidates k..k + 4 of `batched`'s candidate loops at once: their particles (i, j), the
/// displacement (on periodic axes its minimum image, taken for every candidate with selects), the
/// squared distance, the radii (D), and the touching mask (bit q for candidate k + q), each as
/// the scalar loops compute them. The minimum image of every candidate gives the scalar loops'
/// displacements, which take it only for particles flagged in `NeighborList::wrap`: every pair of
/// an unflagged particle is within half the box on every periodic axis (that is when a particle
/// may go unflagged), where the minimum image changes nothing.
#[cfg(target_arch = "x86_64")]
mod candidates4 {
    use super::{Ctx, BATCH};
    use std::arch::x86_64::*;

    pub struct Four {
        pub i: __m128i,
        pub j: __m128i,
        pub d: [__m256d; 3],
        pub rsq: __m256d,
        pub ri: __m256d,
        pub rj: __m256d,
        pub mask: usize,
    }

    /// Per periodic axis (periodic, L, L/2), and the squared contact distance of two radii r0.
    pub struct Consts {
        axes: [(bool, __m256d, __m256d); 3],
        cut0: __m256d,
        r0: __m256d,
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    pub unsafe fn consts(c: &Ctx, r0: f64) -> Consts {
        let rs0 = r0 + r0;
        Consts {
            axes: [0usize, 1, 2].map(|a| (c.geo.periodic[a], _mm256_set1_pd(c.len[a]), _mm256_set1_pd(0.5 * c.len[a]))),
            cut0: _mm256_set1_pd(rs0 * rs0),
            r0: _mm256_set1_pd(r0),
        }
    }

    /// Four 3-vectors (positions, velocities, spins, histories) as (x, y, z) lanes: each particle's (x, y) and z loaded
    /// (no gather: loads and shuffles are faster here, and nothing past a position is read).
    ///
    /// # Safety
    /// AVX2; `xp` points to an array of 3-vectors, every index is one of its elements.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub unsafe fn xyz4(xp: *const f64, p: [u32; 4]) -> [__m256d; 3] {
        let at = |q: usize| xp.add(3 * p[q] as usize);
        let a = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(at(0))), _mm_loadu_pd(at(2))); // x0 y0 x2 y2
        let b = _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(at(1))), _mm_loadu_pd(at(3))); // x1 y1 x3 y3
        let z01 = _mm_loadh_pd(_mm_load_sd(at(0).add(2)), at(1).add(2));
        let z23 = _mm_loadh_pd(_mm_load_sd(at(2).add(2)), at(3).add(2));
        [_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b), _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(z01), z23)]
    }

    /// # Safety
    /// AVX2; k + 4 <= the number of pairs; their particles are indices of `c.x` and `c.radius`.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub unsafe fn four<const P: bool, const D: bool>(c: &Ctx, k: usize, cs: &Consts) -> Four {
        debug_assert!(k + 4 <= c.owner.len() && k + 4 <= c.partner.len());
        let xp = c.x.as_ptr() as *const f64;
        let (op, pp) = (c.owner.as_ptr().add(k), c.partner.as_ptr().add(k));
        let i = _mm_loadu_si128(op as *const __m128i);
        let j = _mm_loadu_si128(pp as *const __m128i);
        let xi = xyz4(xp, [*op, *op.add(1), *op.add(2), *op.add(3)]);
        let xj = xyz4(xp, [*pp, *pp.add(1), *pp.add(2), *pp.add(3)]);
        let mut d = [_mm256_sub_pd(xi[0], xj[0]), _mm256_sub_pd(xi[1], xj[1]), _mm256_sub_pd(xi[2], xj[2])];
        if P {
            for (dq, &(periodic, l, half)) in d.iter_mut().zip(&cs.axes) {
                if periodic {
                    let neg_half = _mm256_sub_pd(_mm256_setzero_pd(), half);
                    let lo = _mm256_blendv_pd(*dq, _mm256_add_pd(*dq, l), _mm256_cmp_pd::<_CMP_LT_OQ>(*dq, neg_half));
                    *dq = _mm256_blendv_pd(lo, _mm256_sub_pd(*dq, l), _mm256_cmp_pd::<_CMP_GT_OQ>(*dq, half));
                }
            }
        }
        let rsq = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(d[0], d[0]), _mm256_mul_pd(d[1], d[1])), _mm256_mul_pd(d[2], d[2]));
        let (ri, rj, cut) = if D {
            // Loads by the unsigned indices (a gather would take them as signed 32-bit ones).
            let rp = c.radius.as_ptr();
            let r4 = |p: *const u32| {
                _mm256_setr_pd(*rp.add(*p as usize), *rp.add(*p.add(1) as usize), *rp.add(*p.add(2) as usize), *rp.add(*p.add(3) as usize))
            };
            let (ri, rj) = (r4(op), r4(pp));
            let rs = _mm256_add_pd(ri, rj);
            (ri, rj, _mm256_mul_pd(rs, rs))
        } else {
            (cs.r0, cs.r0, cs.cut0)
        };
        // !(rsq >= radsum^2), NaN counting as touching, as the scalar test.
        let mask = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_NGE_UQ>(rsq, cut)) as usize;
        Four { i, j, d, rsq, ri, rj, mask }
    }

    /// The lean loop: the touching candidates' pair indices appended in order to `out` from place
    /// `n`, for whole groups of four from ka on. Returns (n, the first candidate not done).
    ///
    /// # Safety
    /// As `four`, for ka..kb.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub unsafe fn lean<const P: bool, const D: bool>(
        c: &Ctx,
        ka: usize,
        kb: usize,
        r0: f64,
        out: &mut [u32; BATCH],
        mut n: usize,
    ) -> (usize, usize) {
        let cs = consts(c, r0);
        let mut k = ka;
        while k + 4 <= kb {
            let m = four::<P, D>(c, k, &cs).mask;
            for q in 0..4 {
                *out.get_unchecked_mut(n & (BATCH - 1)) = (k + q) as u32;
                n += (m >> q) & 1;
            }
            k += 4;
        }
        (n, k)
    }

    /// For each 4-bit mask, its set lanes first, in order, as 32-bit lane indices of a vector of
    /// four 64-bit lanes (`w64`) and of four 32-bit lanes (`w32`); the other places repeat lane 0.
    const fn tables() -> ([[i32; 8]; 16], [[i32; 4]; 16]) {
        let (mut w64, mut w32) = ([[0i32; 8]; 16], [[0i32; 4]; 16]);
        let mut m = 0;
        while m < 16 {
            let (mut q, mut p) = (0usize, 0usize);
            while q < 4 {
                if (m >> q) & 1 == 1 {
                    w64[m][2 * p] = 2 * q as i32;
                    w64[m][2 * p + 1] = 2 * q as i32 + 1;
                    w32[m][p] = q as i32;
                    p += 1;
                }
                q += 1;
            }
            m += 1;
        }
        (w64, w32)
    }
    const TABLES: ([[i32; 8]; 16], [[i32; 4]; 16]) = tables();

    /// The touching lanes of `v` packed to the front, in order.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub unsafe fn pack_pd(v: __m256d, m: usize) -> __m256d {
        let idx = _mm256_loadu_si256(TABLES.0[m].as_ptr() as *const __m256i);
        _mm256_castsi256_pd(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(v), idx))
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    pub unsafe fn pack_epi32(v: __m128i, m: usize) -> __m128i {
        let idx = _mm_loadu_si128(TABLES.1[m].as_ptr() as *const __m128i);
        _mm_castps_si128(_mm_permutevar_ps(_mm_castsi128_ps(v), idx))
    }
}

/// `batched`'s inputs of the touching lanes 0..n that only need their pair and particles (stored
/// by the full candidate loop), for whole groups of four lanes: the relative velocity, with `T`
/// both spins and the history (`candidates4::xyz4` loads), with `D` both masses, with `M` the
/// material pair's constants, stored as vectors. Returns the
/// lanes done; the scalar loop does the rest, the same values either way.
///
/// # Safety
/// AVX2; lanes 0..n hold pairs of this slab (bt.k, bt.i, bt.j).
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn gather_inputs_avx2<const T: bool, const M: bool, const D: bool>(c: &Ctx, bt: &mut Batch, n: usize) -> usize {
    use candidates4::xyz4;
    use std::arch::x86_64::*;
    let (vp, op, sp) = (c.v.as_ptr() as *const f64, c.omega.as_ptr() as *const f64, c.shear.0 as *const f64);
    let mut l = 0;
    while l + 4 <= n {
        let idx = |a: &[u32; BATCH]| [a[l], a[l + 1], a[l + 2], a[l + 3]];
        let (i, j) = (idx(&bt.i), idx(&bt.j));
        let (vi, vj) = (xyz4(vp, i), xyz4(vp, j));
        for q in 0..3 {
            _mm256_storeu_pd(bt.vr[q].as_mut_ptr().add(l), _mm256_sub_pd(vi[q], vj[q]));
        }
        if T {
            let (oi, oj, sh) = (xyz4(op, i), xyz4(op, j), xyz4(sp, idx(&bt.k)));
            for q in 0..3 {
                _mm256_storeu_pd(bt.oi[q].as_mut_ptr().add(l), oi[q]);
                _mm256_storeu_pd(bt.oj[q].as_mut_ptr().add(l), oj[q]);
                _mm256_storeu_pd(bt.shear[q].as_mut_ptr().add(l), sh[q]);
            }
        }
        // Four lanes' scalars as one vector (lane q from element q).
        let four = |f: &dyn Fn(usize) -> f64| _mm256_setr_pd(f(0), f(1), f(2), f(3));
        if D {
            _mm256_storeu_pd(bt.mi.as_mut_ptr().add(l), four(&|q| get(c.mass, i[q] as usize)));
            _mm256_storeu_pd(bt.mj.as_mut_ptr().add(l), four(&|q| get(c.mass, j[q] as usize)));
        }
        if M {
            let pp = [0, 1, 2, 3].map(|q| c.mats.pair(get(c.material, i[q] as usize), get(c.material, j[q] as usize)));
            // LawConsts::new's products, lane by lane the same.
            let (y, g) = (four(&|q| pp[q].y_eff), four(&|q| pp[q].g_eff));
            _mm256_storeu_pd(bt.kn.as_mut_ptr().add(l), _mm256_mul_pd(_mm256_set1_pd(4.0 / 3.0), y));
            _mm256_storeu_pd(bt.kt.as_mut_ptr().add(l), _mm256_mul_pd(_mm256_set1_pd(8.0), g));
            _mm256_storeu_pd(bt.gn.as_mut_ptr().add(l), four(&|q| pp[q].gn_coef));
            _mm256_storeu_pd(bt.gt.as_mut_ptr().add(l), four(&|q| pp[q].gt_coef));
            _mm256_storeu_pd(bt.mu.as_mut_ptr().add(l), four(&|q| pp[q].mu));
        }
        l += 4;
    }
    l
}

/// The full candidate loop (`batched`) four candidates at a time (`candidates4::four`): the
/// touching candidates' pair index, particles, displacement, squared distance (and radii, D)
/// packed to the front of each group and stored as whole vectors at lane n (the places after
/// the touching ones are overwritten by the next group, as the scalar loop overwrites its
/// non-touching lanes). Returns (n, the first candidate not done).
///
/// # Safety
/// As `candidates4::four`, for ka..kb, and kb - ka <= BATCH (so that n + 4 <= BATCH for every
/// whole group).
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn full_candidates_avx2<const P: bool, const D: bool>(
    c: &Ctx,
    ka: usize,
    kb: usize,
    r0: f64,
    bt: &mut Batch,
    mut n: usize,
) -> (usize, usize) {
    const AHEAD: usize = 32;
    use candidates4::{pack_epi32, pack_pd};
    use std::arch::x86_64::*;
    debug_assert!(kb - ka <= BATCH && n == 0);
    let cs = candidates4::consts(c, r0);
    let lanes = _mm_setr_epi32(0, 1, 2, 3);
    let mut k = ka;
    // n + 4 <= BATCH follows from kb - ka <= BATCH (n <= k - ka), which rests on the owner array;
    // tested here too, so that whole-vector stores stay inside the batch whatever the list holds.
    while k + 4 <= kb && n + 4 <= BATCH {
        let f = candidates4::four::<P, D>(c, k, &cs);
        if c.prefetch {
            // The positions of the partners AHEAD candidates on, which this loop tests soon, and
            // the velocity, spin, force and torque of these four, which the gather and the
            // scatter of this batch read and write a little later: in a large scene their lines
            // come from memory, and the hardware prefetchers do not follow that many streams.
            let pp = c.partner.as_ptr().add(k);
            if k + AHEAD + 4 <= c.partner.len() {
                for q in AHEAD..AHEAD + 4 {
                    _mm_prefetch::<_MM_HINT_T0>(c.x.as_ptr().add(*pp.add(q) as usize) as *const i8);
                }
            }
            for q in 0..4 {
                let j = *pp.add(q) as usize;
                _mm_prefetch::<_MM_HINT_T0>(c.v.as_ptr().add(j) as *const i8);
                _mm_prefetch::<_MM_HINT_T0>(c.omega.as_ptr().add(j) as *const i8);
                _mm_prefetch::<_MM_HINT_T0>(c.f.0.add(j) as *const i8);
                _mm_prefetch::<_MM_HINT_T0>(c.torque.0.add(j) as *const i8);
            }
        }
        let m = f.mask;
        // n <= k - ka <= BATCH - 4 here.
        let at = |a: &mut [f64; BATCH]| a.as_mut_ptr().add(n);
        _mm_storeu_si128(bt.k.as_mut_ptr().add(n) as *mut __m128i, pack_epi32(_mm_add_epi32(_mm_set1_epi32(k as i32), lanes), m));
        _mm_storeu_si128(bt.i.as_mut_ptr().add(n) as *mut __m128i, pack_epi32(f.i, m));
        _mm_storeu_si128(bt.j.as_mut_ptr().add(n) as *mut __m128i, pack_epi32(f.j, m));
        for q in 0..3 {
            _mm256_storeu_pd(at(&mut bt.d[q]), pack_pd(f.d[q], m));
        }
        _mm256_storeu_pd(at(&mut bt.rsq), pack_pd(f.rsq, m));
        if D {
            _mm256_storeu_pd(at(&mut bt.ri), pack_pd(f.ri, m));
            _mm256_storeu_pd(at(&mut bt.rj), pack_pd(f.rj, m));
        }
        n += m.count_ones() as usize;
        k += 4;
    }
    (n, k)
}

/// With the feature `phase-timing`: time-stamp-counter ticks per phase of `batched` (candidate
/// test, gather, history zeroing, evaluation, scatter) and counts of sliding lanes, per thread,
/// for the phase profile of docs/performance.md. Without it nothing of this is compiled in.
#[cfg(all(feature = "phase-timing", target_arch = "x86_64"))]
pub mod phases {
    use std::cell::Cell;

    thread_local! {
        static TICKS: Cell<[u64; 6]> = const { Cell::new([0; 6]) };
        static LANES: Cell<[u64; 4]> = const { Cell::new([0; 4]) };
    }

    /// The phases, in the order `Profile::ticks` holds them.
    pub const NAMES: [&str; 5] = ["candidate test", "gather", "history zeroing", "evaluation", "scatter"];

    #[derive(Clone, Copy, Debug, Default)]
    pub struct Profile {
        pub ticks: [u64; 5],
        /// Lanes evaluated, lanes sliding, four-lane groups, groups with a sliding lane.
        pub lanes: [u64; 4],
    }

    #[inline(always)]
    fn now() -> u64 {
        // SAFETY: rdtsc has no preconditions on x86_64.
        unsafe { core::arch::x86_64::_rdtsc() }
    }

    /// A phase starts.
    #[inline(always)]
    pub(super) fn start() {
        TICKS.with(|c| {
            let mut a = c.get();
            a[5] = now();
            c.set(a)
        });
    }

    /// Phase k ends (and the next one starts).
    #[inline(always)]
    pub(super) fn end(k: usize) {
        TICKS.with(|c| {
            let mut a = c.get();
            let t = now();
            a[k] += t - a[5];
            a[5] = t;
            c.set(a)
        });
    }

    /// Count a batch's sliding lanes (flags: 1.0 where the lane slides).
    pub(super) fn count_sliding(flags: &[f64]) {
        LANES.with(|c| {
            let mut a = c.get();
            for g in flags.chunks(4) {
                let s = g.iter().filter(|&&f| f != 0.0).count() as u64;
                a[0] += g.len() as u64;
                a[1] += s;
                a[2] += 1;
                a[3] += (s > 0) as u64;
            }
            c.set(a)
        });
    }

    /// This thread's totals since the last call; resets them.
    pub fn take() -> Profile {
        let t = TICKS.with(|c| c.replace([0; 6]));
        let l = LANES.with(|c| c.replace([0; 4]));
        Profile { ticks: [t[0], t[1], t[2], t[3], t[4]], lanes: l }
    }
}

/// Marks of the phase profile (`phases`); nothing without the feature.
macro_rules! phase {
    (start) => {
        #[cfg(all(feature = "phase-timing", target_arch = "x86_64"))]
        phases::start();
    };
    ($k:expr) => {
        #[cfg(all(feature = "phase-timing", target_arch = "x86_64"))]
        phases::end($k);
    };
}

/// Which candidate loop the batched Hertz kernel runs: `ADAPTIVE` (the default: per batch, by the
/// previous batch's share of touching candidates), `LEAN` or `FULL` always. Both loops fill a
/// batch alike, so this changes no result; the setting exists so that tests can show that.
pub static CANDIDATE_LOOP: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(CandidateLoop::ADAPTIVE);

/// Whether the candidate loops test four candidates at a time where the processor has AVX2 (the
/// default); off, they test one at a time (the same bits: for tests to compare the two).
pub static SIMD_CANDIDATES: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

/// Values of `CANDIDATE_LOOP`.
pub struct CandidateLoop;

impl CandidateLoop {
    pub const ADAPTIVE: u8 = 0;
    pub const LEAN: u8 = 1;
    pub const FULL: u8 = 2;
}

/// Contacts gathered per batch (structure of arrays, so the contact loop vectorises).
const BATCH: usize = 128;
const _: () = assert!(BATCH.is_power_of_two());

/// One batch of touching pairs, structure of arrays.
///
/// Only what the evaluation needs per lane is stored: no radii in monodisperse scenes (D = false:
/// they are the constant `r0`), and the torques come back already scaled by the contact radii, so
/// the scatter adds them without multiplying (and without `cri`/`crj` per lane).
struct Batch {
    n: usize,
    /// The particle (i < j) of each lane.
    i: [u32; BATCH],
    k: [u32; BATCH],
    j: [u32; BATCH],
    d: [[f64; BATCH]; 3],
    rsq: [f64; BATCH],
    vr: [[f64; BATCH]; 3],
    oi: [[f64; BATCH]; 3],
    oj: [[f64; BATCH]; 3],
    /// Polydisperse only (D).
    ri: [f64; BATCH],
    rj: [f64; BATCH],
    mi: [f64; BATCH],
    mj: [f64; BATCH],
    kn: [f64; BATCH],
    kt: [f64; BATCH],
    gn: [f64; BATCH],
    gt: [f64; BATCH],
    mu: [f64; BATCH],
    shear: [[f64; BATCH]; 3],
    // Results.
    force: [[f64; BATCH]; 3],
    /// The torque on i, tor * -cri (T).
    tor_i: [[f64; BATCH]; 3],
    /// The torque on j, tor * -crj (T and D; without D, crj = cri and this is tor_i).
    tor_j: [[f64; BATCH]; 3],
    deltan: [f64; BATCH],
    /// 1.0 where the lane slides (feature `phase-timing` only).
    #[cfg(all(feature = "phase-timing", target_arch = "x86_64"))]
    slide: [f64; BATCH],
    /// deltan / min(ri, rj) (D only; monodisperse scenes compare deltan).
    ratio: [f64; BATCH],
}

/// Hertz contacts of particles a..b in passes over batches of touching pairs: gather (the distance
/// test without a branch, in pair order, then the touching lanes' velocities, spins and
/// histories), evaluate (lane by lane: the loop vectorises; branches of the tangential law as
/// selects), scatter (forces and torques added in exactly the order of the one-contact-at-a-time
/// kernel `pairs`, so the sums and their bits are the same).
#[inline(always)]
fn batched<const T: bool, const P: bool, const M: bool, const D: bool, const V: bool>(c: &Ctx, a: usize, b: usize) -> PassStats {
    let mut n_contacts = 0usize;
    let mut worst = Worst::default();
    let mut worst_deltan = 0.0f64;
    let props0 = c.mats.pair(0, 0);
    let consts0 = LawConsts::new(props0);
    let (x, vel, omega, radius, mass) = (c.x, c.v, c.omega, c.radius, c.mass);
    let mut bt: Box<Batch> = BATCH_BUF.with(|cell| cell.take()).unwrap_or_else(|| {
        // SAFETY: Batch is plain numbers; all-zero is a valid value.
        unsafe { Box::new(std::mem::zeroed()) }
    });
    let (r_eff0, m_eff0) = (c.r_eff0, c.m_eff0);
    // Monodisperse: every radius is this one (`Features::polydisperse` is false only then).
    let r0 = if a < b { get(radius, a) } else { 0.0 };
    let forced = CANDIDATE_LOOP.load(std::sync::atomic::Ordering::Relaxed);
    let mut lean = forced == CandidateLoop::LEAN;
    #[allow(unused_variables)]
    let simd = V && SIMD_CANDIDATES.load(std::sync::atomic::Ordering::Relaxed);
    // The vector forms of the evaluation only where AVX2 is known to be there (V).
    let evaluation = if V { c.evaluation } else { Evaluation::LOOP };
    let mut i = a;
    while i < b {
        // A batch is the particles i0..i1 whose candidate pairs (a contiguous range of the list)
        // fit together: the last i1 with start[i1] - start[i0] <= BATCH, which is the owner of
        // pair start[i0] + BATCH (or b, if the slab's pairs end before it). A particle is never
        // split between batches, and batches are processed in order, so every force and torque
        // is summed in pair order whatever the batch boundaries are.
        let i0 = i;
        let ka = get(c.start, i0) as usize;
        let t = ka + BATCH;
        let i1 = if t >= get(c.start, b) as usize { b } else { get(c.owner, t) as usize };
        debug_assert_eq!(i1, i0 + c.start[i0..=b].partition_point(|&s| s as usize - ka <= BATCH) - 1);
        if i1 == i0 {
            // More candidates than a batch holds (extreme polydispersity): one at a time.
            let st = pairs::<T, P, M, D, true>(c, i0, i0 + 1);
            n_contacts += st.n_contacts;
            if D {
                worst.merge(&st.worst);
            } else if st.worst.deltan > worst_deltan {
                worst_deltan = st.worst.deltan;
                worst = Worst { ratio: 0.0, ..st.worst };
            }
            i = i0 + 1;
            continue;
        }
        i = i1;
        let kb = get(c.start, i1) as usize;
        // The distance test over the batch's candidates as one flat loop (the owner of each pair
        // from `NeighborList::owner`), rather than a loop per particle: those have a few
        // iterations each, a different number every time, and their exits are mispredicted.
        // Lanes filled so far, kept in a local (not `bt.n`) so that the raw shear stores below
        // do not force it to be re-read from memory for every contact.
        // The displacement of pair k, as `pairs` computes it.
        let displacement = |k: usize| {
            let ip = get(c.owner, k) as usize;
            let j = get(c.partner, k) as usize;
            let mut d = fast::sub(v(&get(x, ip)), v(&get(x, j)));
            if P && get(c.wrap, ip) {
                let mut dv = Vec3::new(d[0], d[1], d[2]);
                c.geo.min_image(&mut dv, &c.len);
                d = v(&dv);
            }
            (ip, j, d)
        };
        phase!(start);
        let mut n = 0usize;
        // Without a branch: the candidate is written to the next lane whether or not it touches,
        // and the lane is kept only if it does (else the next candidate overwrites it). A branch
        // on touching is mispredicted often (a third of the candidates of a dense bed do not
        // touch, in no pattern the predictor learns). `n` < BATCH: the batch's candidates fit
        // (kb - ka <= BATCH); the mask (a no-op, BATCH is a power of two) tells the compiler so
        // and removes the bounds checks. The negation of `pairs`' non-touching test, so that a
        // NaN distance counts the same way there and here.
        // Two loops rather than one with the full loop's stores under a condition: the compiler
        // does not unswitch that one, and it cost 2% (gas) to 4% (bed) more instructions.
        // Candidate k: its particles, displacement, squared distance, radii, and whether it
        // touches.
        let candidate = |k: usize| {
            let (ip, j, d) = displacement(k);
            let rsq = fast::dot(d, d);
            let ri = if D { get(radius, ip) } else { r0 };
            let rj = if D { get(radius, j) } else { ri };
            let radsum = ri + rj;
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            let touching = !(rsq >= radsum * radsum);
            (ip, j, d, rsq, ri, rj, touching)
        };
        if lean {
            // Only the pair index per candidate, one store: the touching lanes' particles and
            // displacements are recomputed below (the same operations, so the same values).
            #[allow(unused_mut)]
            let mut k0 = ka;
            #[cfg(target_arch = "x86_64")]
            if simd {
                // SAFETY: V (so simd) only from `slab_hertz_avx2`; ka..kb are this batch's pairs.
                (n, k0) = unsafe { candidates4::lean::<P, D>(c, ka, kb, r0, &mut bt.k, n) };
            }
            for k in k0..kb {
                let touching = candidate(k).6;
                bt.k[n & (BATCH - 1)] = k as u32;
                n += touching as usize;
            }
        } else {
            // Everything the evaluation needs of the candidate, kept if it touches.
            #[allow(unused_mut)]
            let mut k0 = ka;
            #[cfg(target_arch = "x86_64")]
            if simd {
                // SAFETY: V (so simd) only from `slab_hertz_avx2`; ka..kb are this batch's pairs, at most
                // BATCH of them.
                (n, k0) = unsafe { full_candidates_avx2::<P, D>(c, ka, kb, r0, &mut bt, n) };
            }
            for k in k0..kb {
                let (ip, j, d, rsq, ri, rj, touching) = candidate(k);
                let l = n & (BATCH - 1);
                bt.k[l] = k as u32;
                bt.i[l] = ip as u32;
                bt.j[l] = j as u32;
                for q in 0..3 {
                    bt.d[q][l] = d[q];
                }
                bt.rsq[l] = rsq;
                if D {
                    bt.ri[l] = ri;
                    bt.rj[l] = rj;
                }
                n += touching as usize;
            }
        }
        // Dilute neighbourhoods (under half of the candidates touching, as in the previous
        // batch) take the lean candidate loop: most of the full loop's stores would be
        // overwritten. Either loop fills the batch alike, so the choice changes no result.
        let recompute = lean;
        if forced == CandidateLoop::ADAPTIVE {
            lean = 2 * n < kb - ka;
        }
        phase!(0);
        // The rest of the touching pairs' inputs: with AVX2 and the pairs' particles stored, the
        // relative velocities, spins and histories of whole groups of four lanes at once.
        #[allow(unused_mut)]
        let mut l0 = 0;
        #[cfg(target_arch = "x86_64")]
        if simd && !recompute {
            // SAFETY: V (so simd) only from `slab_hertz_avx2`; lanes 0..n hold pairs of this slab.
            l0 = unsafe { gather_inputs_avx2::<T, M, D>(c, &mut bt, n) };
        }
        // (l0 is 0 when the lanes are recomputed.)
        for l in l0..n {
            let (k, ip, j) = if recompute {
                let k = bt.k[l] as usize;
                let (ip, j, d) = displacement(k);
                bt.i[l] = ip as u32;
                bt.j[l] = j as u32;
                for q in 0..3 {
                    bt.d[q][l] = d[q];
                }
                bt.rsq[l] = fast::dot(d, d);
                if D {
                    bt.ri[l] = get(radius, ip);
                    bt.rj[l] = get(radius, j);
                }
                (k, ip, j)
            } else {
                (bt.k[l] as usize, bt.i[l] as usize, bt.j[l] as usize)
            };
            let vr = fast::sub(v(&get(vel, ip)), v(&get(vel, j)));
            for q in 0..3 {
                bt.vr[q][l] = vr[q];
            }
            if T {
                let (oi, oj) = (v(&get(omega, ip)), v(&get(omega, j)));
                // SAFETY: pair k belongs to particle ip of this slab.
                let sh = unsafe { v(&*c.shear.0.add(k)) };
                for q in 0..3 {
                    bt.oi[q][l] = oi[q];
                    bt.oj[q][l] = oj[q];
                    bt.shear[q][l] = sh[q];
                }
            }
            if D {
                bt.mi[l] = get(mass, ip);
                bt.mj[l] = get(mass, j);
            }
            if M {
                let cs = LawConsts::new(c.mats.pair(get(c.material, ip), get(c.material, j)));
                bt.kn[l] = cs.kn_coef;
                bt.kt[l] = cs.kt_coef;
                bt.gn[l] = cs.gn_coef;
                bt.gt[l] = cs.gt_coef;
                bt.mu[l] = cs.mu;
            }
        }
        phase!(1);
        if T {
            // The history of a pair that does not touch is zero. Rather than a store per such
            // pair (behind the branch avoided above), zero the histories of all the batch's
            // pairs, one contiguous range (they have been read into the batch above); the
            // scatter writes the touching ones back.
            // SAFETY: pairs ka..kb belong to particles i0..i1 of this slab; all-zero bytes are
            // Vec3::zeros() (+0.0 in every component), the value the history is reset to.
            unsafe { c.shear.0.add(ka).write_bytes(0, kb - ka) };
        }
        phase!(2);
        bt.n = n;
        match evaluation {
            // SAFETY: `Evaluation::chosen` picked these forms only where the processor has their
            // instruction sets.
            #[cfg(target_arch = "x86_64")]
            Evaluation::AVX512 => unsafe { lanes4::avx512::<T, M, D>(&mut bt, &consts0, r0, r_eff0, m_eff0, c.limit, c.dt) },
            #[cfg(target_arch = "x86_64")]
            Evaluation::AVX2 => unsafe { lanes4::avx2::<T, M, D>(&mut bt, &consts0, r0, r_eff0, m_eff0, c.limit, c.dt) },
            _ => evaluate::<T, M, D>(&mut bt, &consts0, r0, r_eff0, m_eff0, c.limit, c.dt),
        }
        #[cfg(all(feature = "phase-timing", target_arch = "x86_64"))]
        if T {
            phases::count_sliding(&bt.slide[..n]);
        }
        phase!(3);
        // Scatter in pair order: the lanes of one particle are consecutive; its own force and
        // torque are added once, after its partners', as `pairs` does.
        let mut l = 0;
        while l < n {
            let p = bt.i[l] as usize;
            let mut fi = [0.0; 3];
            let mut ti = [0.0; 3];
            while l < n && bt.i[l] as usize == p {
                let j = bt.j[l] as usize;
                let force = [bt.force[0][l], bt.force[1][l], bt.force[2][l]];
                fi = fast::add(fi, force);
                if T {
                    let tor_i = [bt.tor_i[0][l], bt.tor_i[1][l], bt.tor_i[2][l]];
                    let tor_j = if D { [bt.tor_j[0][l], bt.tor_j[1][l], bt.tor_j[2][l]] } else { tor_i };
                    sub_add(unsafe { c.f.0.add(j) }, force, unsafe { c.torque.0.add(j) }, tor_j);
                    ti = fast::add(ti, tor_i);
                    let k = bt.k[l] as usize;
                    // SAFETY: pair k belongs to particle p of this slab.
                    unsafe { *c.shear.0.add(k) = Vec3::new(bt.shear[0][l], bt.shear[1][l], bt.shear[2][l]) };
                } else {
                    sub_from(unsafe { c.f.0.add(j) }, force);
                }
                if D {
                    let ratio = bt.ratio[l];
                    if ratio > worst.ratio {
                        worst = Worst { ratio, i: p as u32, j: j as u32, deltan: bt.deltan[l] };
                    }
                } else {
                    let deltan = bt.deltan[l];
                    if deltan > worst_deltan {
                        worst_deltan = deltan;
                        worst = Worst { ratio: 0.0, i: p as u32, j: j as u32, deltan };
                    }
                }
                l += 1;
            }
            if T {
                add_add(unsafe { c.f.0.add(p) }, fi, unsafe { c.torque.0.add(p) }, ti);
            } else {
                add_to(unsafe { c.f.0.add(p) }, fi);
            }
        }
        phase!(4);
        n_contacts += n;
    }
    BATCH_BUF.with(|cell| cell.set(Some(bt)));
    if !D && worst_deltan > 0.0 {
        worst.ratio = worst_deltan / c.radius[worst.i as usize];
    }
    PassStats { n_contacts, worst, wall_force: 0.0 }
}

thread_local! {
    /// One batch buffer per thread, reused from step to step (no allocation once warm).
    static BATCH_BUF: std::cell::Cell<Option<Box<Batch>>> = const { std::cell::Cell::new(None) };
}

/// The Hertz contact (`fast::contact::<T, true>`) for every lane of the batch: the same operations
/// in the same order, the branches as selects. `r0` is the radius of a monodisperse scene (D =
/// false; the batch then holds no radii).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn evaluate<const T: bool, const M: bool, const D: bool>(
    bt: &mut Batch,
    c0: &LawConsts,
    r0: f64,
    r_eff0: f64,
    m_eff0: f64,
    limit: bool,
    dt: f64,
) {
    let n = bt.n.min(BATCH);
    for l in 0..n {
        let rsq = bt.rsq[l];
        let (ri, rj) = if D { (bt.ri[l], bt.rj[l]) } else { (r0, r0) };
        let radsum = ri + rj;
        let r = rsq.sqrt();
        let deltan = radsum - r;
        let (r_eff, m_eff) = if D {
            let (mi, mj) = (bt.mi[l], bt.mj[l]);
            (ri * rj / radsum, mi * mj / (mi + mj))
        } else {
            (r_eff0, m_eff0)
        };
        let (kn_coef, kt_coef, gn_coef, gt_coef, mu) =
            if M { (bt.kn[l], bt.kt[l], bt.gn[l], bt.gt[l], bt.mu[l]) } else { (c0.kn_coef, c0.kt_coef, c0.gn_coef, c0.gt_coef, c0.mu) };
        let inv_r = 1.0 / r;
        let en = [bt.d[0][l] * inv_r, bt.d[1][l] * inv_r, bt.d[2][l] * inv_r];
        let vr = [bt.vr[0][l], bt.vr[1][l], bt.vr[2][l]];
        let vn = fast::dot(vr, en);
        let sqrtval = (r_eff * deltan).sqrt();
        let kn = kn_coef * sqrtval;
        let kt = kt_coef * sqrtval;
        let root = (m_eff * sqrtval).sqrt();
        let gamman = gn_coef * root;
        let gammat = gt_coef * root;
        let fn_raw = kn * deltan - gamman * vn;
        let fn_ = if limit && fn_raw < 0.0 { 0.0 } else { fn_raw };
        let mut force = fast::scale(en, fn_);
        let cri = ri - 0.5 * deltan;
        let crj = if D { rj - 0.5 * deltan } else { cri };
        if T {
            let oi = [bt.oi[0][l], bt.oi[1][l], bt.oi[2][l]];
            let oj = [bt.oj[0][l], bt.oj[1][l], bt.oj[2][l]];
            let vt = fast::sub(vr, fast::scale(en, vn));
            let wr = fast::add(fast::scale(oi, cri), fast::scale(oj, crj));
            let vtr = fast::add(vt, fast::cross(en, wr));
            let sh = [bt.shear[0][l], bt.shear[1][l], bt.shear[2][l]];
            let mut s = fast::add(sh, fast::scale(vtr, dt));
            let rsht = fast::dot(s, en);
            s = fast::sub(s, fast::scale(en, rsht));
            let shrmag = fast::dot(s, s).sqrt();
            let ft0 = fast::scale(s, -kt);
            let ft_shear = kt * shrmag;
            let ft_friction = mu * fn_.abs();
            let slide = ft_shear > ft_friction;
            #[cfg(all(feature = "phase-timing", target_arch = "x86_64"))]
            {
                bt.slide[l] = if slide { 1.0 } else { 0.0 };
            }
            let nonzero = shrmag != 0.0;
            // Sliding: ft scaled to the Coulomb limit (zero if there is no shear), the shear
            // rescaled to match; sticking: the damping term.
            let ft_slide = fast::scale(ft0, ft_friction / ft_shear);
            let s_slide = fast::scale(ft_slide, -1.0 / kt);
            let ft_stick = fast::sub(ft0, fast::scale(vtr, gammat));
            let mut ft = [0.0; 3];
            for q in 0..3 {
                ft[q] = if slide {
                    if nonzero {
                        ft_slide[q]
                    } else {
                        0.0
                    }
                } else {
                    ft_stick[q]
                };
                let sq = if slide && nonzero { s_slide[q] } else { s[q] };
                bt.shear[q][l] = sq;
            }
            force = fast::add(force, ft);
            // The torques on i and j as `pairs` computes them (tor * -cri, tor * -crj), here
            // where they vectorise rather than lane by lane in the scatter.
            let tor = fast::cross(en, ft);
            let tor_i = fast::scale(tor, -cri);
            for q in 0..3 {
                bt.tor_i[q][l] = tor_i[q];
            }
            if D {
                let tor_j = fast::scale(tor, -crj);
                for q in 0..3 {
                    bt.tor_j[q][l] = tor_j[q];
                }
            }
        }
        for q in 0..3 {
            bt.force[q][l] = force[q];
        }
        bt.deltan[l] = deltan;
        if D {
            bt.ratio[l] = deltan / ri.min(rj);
        }
    }
}

/// Which form of the batch evaluation the batched Hertz kernel runs (`EVALUATION`): `AUTO` (the
/// default: `lanes4` compiled for AVX-512VL where the processor has it, else `lanes4` for AVX2
/// where it has that, else the compiler's vectorisation of `evaluate`), or one of them always (`LOOP`: `evaluate`; `AVX2`, `AVX512`:
/// `lanes4` for that instruction set, if the processor has it). All give the same bits for
/// every number (a NaN may come out with another sign bit: the compiler may swap the operands
/// of an addition or multiplication, and x86 returns the first operand's NaN; a NaN state stops
/// the run as non-finite anyway); the setting exists so that tests can show that.
pub static EVALUATION: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(Evaluation::AUTO);

/// Values of `EVALUATION`.
pub struct Evaluation;

impl Evaluation {
    pub const AUTO: u8 = 0;
    pub const LOOP: u8 = 1;
    pub const AVX2: u8 = 2;
    pub const AVX512: u8 = 3;

    /// The form `batched` runs on this processor for the setting `EVALUATION` (AVX-512 needs
    /// AVX-512F and -VL, AVX2 needs AVX2; without them, `LOOP`). On an AVX2 processor without
    /// AVX-512, `AUTO` is `AVX2`: on a first-generation EPYC (Zen 1, whose 256-bit operations
    /// are two 128-bit halves) it ran the bed 1.05x - 1.08x and the poly 1.12x - 1.18x faster
    /// than the loop; on the Intel Xeon (AVX-512) of the earlier rounds the two were level
    /// (docs/performance.md, eleventh round).
    pub fn chosen() -> u8 {
        #[cfg(target_arch = "x86_64")]
        {
            let avx2 = std::is_x86_feature_detected!("avx2");
            let avx512 = avx2 && std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vl");
            match EVALUATION.load(std::sync::atomic::Ordering::Relaxed) {
                Evaluation::AUTO | Evaluation::AVX512 if avx512 => Evaluation::AVX512,
                Evaluation::AUTO | Evaluation::AVX2 if avx2 => Evaluation::AVX2,
                _ => Evaluation::LOOP,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        Evaluation::LOOP
    }
}

/// `evaluate` four lanes at a time in AVX intrinsics: the same operations in the same order (no
/// fused multiply-add), the branches as the same selects, so the same bits (for numbers; see
/// `EVALUATION` on NaNs). Compiled for
/// AVX-512F/VL (`avx512`), the same 256-bit operations get 32 vector registers instead of 16 and
/// mask-register selects, and the bed's evaluation takes about 15% fewer ticks; the compiler's own
/// vectorisation of `evaluate` would use 512-bit vectors there, which were slower
/// (docs/performance.md, sixth and tenth rounds). `avx2` is the same source for AVX2 alone: the
/// default on AVX2 processors without AVX-512 (eleventh round), and checked by the tests on any
/// AVX2 processor.
#[cfg(target_arch = "x86_64")]
mod lanes4 {
    use super::{Batch, LawConsts, BATCH};
    use std::arch::x86_64::*;

    type W = __m256d;

    /// SAFETY (every function here): the processor has AVX2 (and the callers' features).
    #[inline(always)]
    unsafe fn ld(a: &[f64; BATCH], l: usize) -> W {
        debug_assert!(l + 4 <= BATCH);
        _mm256_loadu_pd(a.as_ptr().add(l))
    }
    #[inline(always)]
    unsafe fn st(a: &mut [f64; BATCH], l: usize, v: W) {
        debug_assert!(l + 4 <= BATCH);
        _mm256_storeu_pd(a.as_mut_ptr().add(l), v)
    }
    #[inline(always)]
    unsafe fn ld3(a: &[[f64; BATCH]; 3], l: usize) -> [W; 3] {
        [ld(&a[0], l), ld(&a[1], l), ld(&a[2], l)]
    }
    #[inline(always)]
    unsafe fn st3(a: &mut [[f64; BATCH]; 3], l: usize, v: [W; 3]) {
        for q in 0..3 {
            st(&mut a[q], l, v[q]);
        }
    }
    #[inline(always)]
    unsafe fn add(a: W, b: W) -> W {
        _mm256_add_pd(a, b)
    }
    #[inline(always)]
    unsafe fn sub(a: W, b: W) -> W {
        _mm256_sub_pd(a, b)
    }
    #[inline(always)]
    unsafe fn mul(a: W, b: W) -> W {
        _mm256_mul_pd(a, b)
    }
    #[inline(always)]
    unsafe fn splat(x: f64) -> W {
        _mm256_set1_pd(x)
    }
    // The 3-vector operations of `fast`, component by component in the same order.
    #[inline(always)]
    unsafe fn add3(a: [W; 3], b: [W; 3]) -> [W; 3] {
        [add(a[0], b[0]), add(a[1], b[1]), add(a[2], b[2])]
    }
    #[inline(always)]
    unsafe fn sub3(a: [W; 3], b: [W; 3]) -> [W; 3] {
        [sub(a[0], b[0]), sub(a[1], b[1]), sub(a[2], b[2])]
    }
    #[inline(always)]
    unsafe fn scale3(a: [W; 3], s: W) -> [W; 3] {
        [mul(a[0], s), mul(a[1], s), mul(a[2], s)]
    }
    #[inline(always)]
    unsafe fn dot3(a: [W; 3], b: [W; 3]) -> W {
        add(add(mul(a[0], b[0]), mul(a[1], b[1])), mul(a[2], b[2]))
    }
    #[inline(always)]
    unsafe fn cross3(a: [W; 3], b: [W; 3]) -> [W; 3] {
        [sub(mul(a[1], b[2]), mul(a[2], b[1])), sub(mul(a[2], b[0]), mul(a[0], b[2])), sub(mul(a[0], b[1]), mul(a[1], b[0]))]
    }

    /// Every lane group 0, 4, .. below `bt.n`: lanes past `bt.n` in the last group hold stale
    /// values of earlier candidates and are evaluated too, but nothing reads their results.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn lanes<const T: bool, const M: bool, const D: bool>(
        bt: &mut Batch,
        c0: &LawConsts,
        r0: f64,
        r_eff0: f64,
        m_eff0: f64,
        limit: bool,
        dt: f64,
    ) {
        const _: () = assert!(BATCH.is_multiple_of(4));
        let n = bt.n.min(BATCH);
        let zero = _mm256_setzero_pd();
        let half = splat(0.5);
        let one = splat(1.0);
        let minus_one = splat(-1.0);
        let sign = splat(-0.0);
        let dtv = splat(dt);
        let mut l = 0;
        while l < n {
            let rsq = ld(&bt.rsq, l);
            let (ri, rj) = if D { (ld(&bt.ri, l), ld(&bt.rj, l)) } else { (splat(r0), splat(r0)) };
            let radsum = add(ri, rj);
            let r = _mm256_sqrt_pd(rsq);
            let deltan = sub(radsum, r);
            let (r_eff, m_eff) = if D {
                let (mi, mj) = (ld(&bt.mi, l), ld(&bt.mj, l));
                (_mm256_div_pd(mul(ri, rj), radsum), _mm256_div_pd(mul(mi, mj), add(mi, mj)))
            } else {
                (splat(r_eff0), splat(m_eff0))
            };
            let (kn_coef, kt_coef, gn_coef, gt_coef, mu) = if M {
                (ld(&bt.kn, l), ld(&bt.kt, l), ld(&bt.gn, l), ld(&bt.gt, l), ld(&bt.mu, l))
            } else {
                (splat(c0.kn_coef), splat(c0.kt_coef), splat(c0.gn_coef), splat(c0.gt_coef), splat(c0.mu))
            };
            let inv_r = _mm256_div_pd(one, r);
            let d = ld3(&bt.d, l);
            let en = [mul(d[0], inv_r), mul(d[1], inv_r), mul(d[2], inv_r)];
            let vr = ld3(&bt.vr, l);
            let vn = dot3(vr, en);
            let sqrtval = _mm256_sqrt_pd(mul(r_eff, deltan));
            let kn = mul(kn_coef, sqrtval);
            let kt = mul(kt_coef, sqrtval);
            let root = _mm256_sqrt_pd(mul(m_eff, sqrtval));
            let gamman = mul(gn_coef, root);
            let gammat = mul(gt_coef, root);
            let fn_raw = sub(mul(kn, deltan), mul(gamman, vn));
            // `limit && fn_raw < 0.0` (false for NaN): +0.0 there.
            let fn_ = if limit { _mm256_andnot_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(fn_raw, zero), fn_raw) } else { fn_raw };
            let mut force = scale3(en, fn_);
            let cri = sub(ri, mul(half, deltan));
            let crj = if D { sub(rj, mul(half, deltan)) } else { cri };
            if T {
                let oi = ld3(&bt.oi, l);
                let oj = ld3(&bt.oj, l);
                let vt = sub3(vr, scale3(en, vn));
                let wr = add3(scale3(oi, cri), scale3(oj, crj));
                let vtr = add3(vt, cross3(en, wr));
                let sh = ld3(&bt.shear, l);
                let mut s = add3(sh, scale3(vtr, dtv));
                let rsht = dot3(s, en);
                s = sub3(s, scale3(en, rsht));
                let shrmag = _mm256_sqrt_pd(dot3(s, s));
                let ft0 = scale3(s, _mm256_xor_pd(kt, sign));
                let ft_shear = mul(kt, shrmag);
                let ft_friction = mul(mu, _mm256_andnot_pd(sign, fn_));
                // `ft_shear > ft_friction` (false for NaN), `shrmag != 0.0` (true for NaN).
                let slide = _mm256_cmp_pd::<_CMP_GT_OQ>(ft_shear, ft_friction);
                #[cfg(feature = "phase-timing")]
                st(&mut bt.slide, l, _mm256_and_pd(slide, one));
                let ft_stick = sub3(ft0, scale3(vtr, gammat));
                let mut ft = ft_stick;
                let mut s_out = s;
                if _mm256_movemask_pd(slide) != 0 {
                    let nonzero = _mm256_cmp_pd::<_CMP_NEQ_UQ>(shrmag, zero);
                    let ft_slide = scale3(ft0, _mm256_div_pd(ft_friction, ft_shear));
                    let s_slide = scale3(ft_slide, _mm256_div_pd(minus_one, kt));
                    let slide_nonzero = _mm256_and_pd(slide, nonzero);
                    for q in 0..3 {
                        ft[q] = _mm256_blendv_pd(ft_stick[q], _mm256_and_pd(nonzero, ft_slide[q]), slide);
                        s_out[q] = _mm256_blendv_pd(s[q], s_slide[q], slide_nonzero);
                    }
                }
                st3(&mut bt.shear, l, s_out);
                force = add3(force, ft);
                let tor = cross3(en, ft);
                st3(&mut bt.tor_i, l, scale3(tor, _mm256_xor_pd(cri, sign)));
                if D {
                    st3(&mut bt.tor_j, l, scale3(tor, _mm256_xor_pd(crj, sign)));
                }
            }
            st3(&mut bt.force, l, force);
            st(&mut bt.deltan, l, deltan);
            if D {
                // `ri.min(rj)` as the loop's code gives it: ri when the two are equal (+0.0 and
                // -0.0 included). `_mm256_min_pd(a, b)` is `a < b ? a : b`, so rj goes first.
                st(&mut bt.ratio, l, _mm256_div_pd(deltan, _mm256_min_pd(rj, ri)));
            }
            l += 4;
        }
    }

    /// `lanes` for AVX-512F/VL (256-bit operations, 32 registers).
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn avx512<const T: bool, const M: bool, const D: bool>(
        bt: &mut Batch,
        c0: &LawConsts,
        r0: f64,
        r_eff0: f64,
        m_eff0: f64,
        limit: bool,
        dt: f64,
    ) {
        lanes::<T, M, D>(bt, c0, r0, r_eff0, m_eff0, limit, dt)
    }

    /// `lanes` for AVX2.
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn avx2<const T: bool, const M: bool, const D: bool>(
        bt: &mut Batch,
        c0: &LawConsts,
        r0: f64,
        r_eff0: f64,
        m_eff0: f64,
        limit: bool,
        dt: f64,
    ) {
        lanes::<T, M, D>(bt, c0, r0, r_eff0, m_eff0, limit, dt)
    }
}

/// Particle-particle contacts of particles a..b.
#[inline(always)]
fn pairs<const T: bool, const P: bool, const M: bool, const D: bool, const HERTZ: bool>(c: &Ctx, a: usize, b: usize) -> PassStats {
    let mut n_contacts = 0usize;
    let mut worst = Worst::default();
    // Monodisperse: the worst ratio deltan / r is found as the largest deltan (division by a
    // positive constant is monotonic), divided once at the end.
    let mut worst_deltan = 0.0f64;
    let props0 = c.mats.pair(0, 0);
    let consts0 = LawConsts::new(props0);
    let (x, vel, omega, radius, mass) = (c.x, c.v, c.omega, c.radius, c.mass);
    for i in a..b {
        let xi = v(&get(x, i));
        let vi = v(&get(vel, i));
        let oi = if T { v(&get(omega, i)) } else { [0.0; 3] };
        let ri = get(radius, i);
        let mi = if D { get(mass, i) } else { 0.0 };
        let mat_i = if M { get(c.material, i) } else { 0 };
        let wrap_i = P && get(c.wrap, i);
        let mut fi = [0.0; 3];
        let mut ti = [0.0; 3];
        let (k0, k1) = (get(c.start, i) as usize, get(c.start, i + 1) as usize);
        for k in k0..k1 {
            let j = get(c.partner, k) as usize;
            let mut d = fast::sub(xi, v(&get(x, j)));
            if wrap_i {
                let mut dv = Vec3::new(d[0], d[1], d[2]);
                c.geo.min_image(&mut dv, &c.len);
                d = v(&dv);
            }
            let rsq = fast::dot(d, d);
            let rj = if D { get(radius, j) } else { ri };
            let radsum = ri + rj;
            // SAFETY (all raw writes below): pair k belongs to particle i of this slab; j lies in
            // this slab or one no other task of the colour writes (module docs).
            if rsq >= radsum * radsum {
                if T {
                    unsafe { *c.shear.0.add(k) = Vec3::zeros() };
                }
                continue;
            }
            let r = rsq.sqrt();
            let deltan = radsum - r;
            let (r_eff, m_eff) = if D {
                let mj = get(mass, j);
                (ri * rj / radsum, mi * mj / (mi + mj))
            } else {
                (c.r_eff0, c.m_eff0)
            };
            let cri = ri - 0.5 * deltan;
            let crj = if D { rj - 0.5 * deltan } else { cri };
            let kin = Kin {
                en: fast::scale(d, 1.0 / r),
                deltan,
                vr: fast::sub(vi, v(&get(vel, j))),
                omega_i: oi,
                omega_j: if T { v(&get(omega, j)) } else { [0.0; 3] },
                cri,
                crj,
                r_eff,
                m_eff,
            };
            let (props, consts) = if M {
                let pp = c.mats.pair(mat_i, get(c.material, j));
                (pp, LawConsts::new(pp))
            } else {
                (props0, consts0)
            };
            // Without tangential history the list keeps no histories (`NeighborList::no_history`):
            // the law does not touch this one.
            let mut unused: V = [0.0; 3];
            let shear = if T { unsafe { &mut *(c.shear.0.add(k) as *mut V) } } else { &mut unused };
            let cf = fast::contact::<T, HERTZ>(c.law, c.limit, &kin, &consts, props, shear, c.dt);
            fi = fast::add(fi, cf.force);
            sub_from(unsafe { c.f.0.add(j) }, cf.force);
            if T {
                let tor_j = fast::scale(cf.tor, -crj);
                add_to(unsafe { c.torque.0.add(j) }, tor_j);
                ti = fast::add(ti, fast::scale(cf.tor, -cri));
            }
            n_contacts += 1;
            if D {
                let ratio = deltan / ri.min(rj);
                if ratio > worst.ratio {
                    worst = Worst { ratio, i: i as u32, j: j as u32, deltan };
                }
            } else if deltan > worst_deltan {
                worst_deltan = deltan;
                worst = Worst { ratio: 0.0, i: i as u32, j: j as u32, deltan };
            }
        }
        add_to(unsafe { c.f.0.add(i) }, fi);
        if T {
            add_to(unsafe { c.torque.0.add(i) }, ti);
        }
    }
    if !D && worst_deltan > 0.0 {
        worst.ratio = worst_deltan / c.radius[worst.i as usize];
    }
    PassStats { n_contacts, worst, wall_force: 0.0 }
}

/// Particle-wall contacts of particles a..b (the wall list is sorted by particle).
#[inline(always)]
fn wall_contacts<const T: bool, const M: bool, const HERTZ: bool>(c: &Ctx, a: usize, b: usize) -> PassStats {
    let mut st = PassStats::default();
    if c.wall_pairs.is_empty() {
        return st;
    }
    let from = c.wall_pairs.partition_point(|&(i, _)| (i as usize) < a);
    let props0 = c.mats.pair(0, 0);
    let consts0 = LawConsts::new(props0);
    for k in from..c.wall_pairs.len() {
        let (i, w) = c.wall_pairs[k];
        let (i, w) = (i as usize, w as usize);
        if i >= b {
            break;
        }
        let wall = &c.walls[w];
        let ri = c.radius[i];
        let deltan = ri - wall.distance(&c.x[i]);
        // SAFETY: wall pair k and particle i belong to this slab.
        if deltan <= 0.0 {
            if T {
                unsafe { *c.wall_shear.0.add(k) = Vec3::zeros() };
            }
            continue;
        }
        let cri = ri - 0.5 * deltan;
        let kin = Kin {
            en: v(&wall.normal),
            deltan,
            vr: v(&(c.v[i] - wall.velocity_vector())),
            omega_i: v(&c.omega[i]),
            omega_j: [0.0; 3],
            cri,
            crj: 0.0,
            r_eff: ri,
            m_eff: c.mass[i],
        };
        let (props, consts) = if M {
            let pp = c.mats.pair(c.material[i], wall.material);
            (pp, LawConsts::new(pp))
        } else {
            (props0, consts0)
        };
        let mut unused: V = [0.0; 3];
        let shear = if T { unsafe { &mut *(c.wall_shear.0.add(k) as *mut V) } } else { &mut unused };
        let cf = fast::contact::<T, HERTZ>(c.law, c.limit, &kin, &consts, props, shear, c.dt);
        add_to(unsafe { c.f.0.add(i) }, cf.force);
        if T {
            add_to(unsafe { c.torque.0.add(i) }, fast::scale(cf.tor, -cri));
        }
        if wall.driven {
            st.wall_force += cf.fn_;
        }
        st.n_contacts += 1;
        let ratio = deltan / ri;
        if ratio > st.worst.ratio {
            st.worst = Worst { ratio, i: i as u32, j: WALL_BASE - w as u32, deltan };
        }
    }
    st
}
