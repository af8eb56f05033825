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
//!
//! The parts: this file dispatches (features to const generic parameters, colours to tasks);
//! `slabs` decomposes the particles; `batch` is the Hertz pass over batches of touching pairs, whose
//! candidate test, gather and evaluation `lanes` writes once for one or four lanes
//! (`contact::lanes`); `pairs` holds the one-contact-at-a-time kernels (the Hooke law, oversized
//! particles) and the walls; `write` the raw writes of a colour's tasks; `phases` the optional
//! phase profile; `options` the per-world choice of the kernel's forms.

mod batch;
mod lanes;
mod options;
mod pairs;
#[cfg(all(feature = "phase-timing", target_arch = "x86_64"))]
pub mod phases;
mod slabs;
mod write;

pub use crate::dem::exec::Exec;
pub use options::{CandidateLoop, Evaluation, KernelOptions, PREFETCH_MIN_PARTICLES};
pub use slabs::Slabs;
pub(crate) use write::SharedMut;

use crate::dem::contact::NormalLaw;
use crate::dem::geometry::Geometry;
use crate::dem::material::MaterialTable;
use crate::dem::neighbor::NeighborList;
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

/// The other side of a contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Partner {
    /// A particle, by its index.
    Particle(u32),
    /// A wall, by its index in the world's walls.
    Wall(u32),
}

impl Default for Partner {
    fn default() -> Partner {
        Partner::Particle(0)
    }
}

/// The worst overlap of a pass (for the explosion check).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Worst {
    /// Overlap / smaller radius.
    pub ratio: f64,
    pub i: u32,
    pub j: Partner,
    pub deltan: f64,
}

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
    /// The form of the batch evaluation the pass ran (none: no batched pass, as for the Hooke law).
    pub evaluation: Option<Evaluation>,
}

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
    /// The velocities and spins the contact laws see: the particles' (half-step) values, or their
    /// end-of-step estimates where the integrator provides them (`Particles::v_end`).
    v: &'a [Vec3],
    omega: &'a [Vec3],
    /// The velocities are end-of-step estimates (the second-order integrator): the tangential
    /// history by the trapezoidal rule (`contact::fast::tangential`) and the damping's onset weight
    /// (`contact::fast::hertz_normal`).
    second_order: bool,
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
    /// Prefetch the partners' lines in the dense candidate loop.
    prefetch: bool,
    /// The form of the batch evaluation (resolved for this processor).
    evaluation: Evaluation,
    candidate_loop: CandidateLoop,
    simd_candidates: bool,
}

// SAFETY: the raw pointers of a `Ctx` are written only by the tasks of one colour, each to
// elements no other task of the colour touches (module docs); everything else is shared reads.
unsafe impl Sync for Ctx<'_> {}

/// Compute all forces and torques. `features` selects the kernel.
///
/// `reset_done`: every force is already `gravity * mass` (or zero without gravity) and every
/// torque zero, as the fused integrator pass leaves them; else this pass sets them first.
#[allow(clippy::too_many_arguments)]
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
    options: &KernelOptions,
    dt: f64,
) -> PassStats {
    macro_rules! go {
        ($t:literal, $p:literal, $g:literal, $m:literal, $d:literal) => {
            run::<$t, $p, $g, $m, $d>(reset_done, law, limit, gravity, p, nl, mats, walls, geo, slabs, exec, options, dt)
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
fn run<const TANGENTIAL: bool, const PERIODIC: bool, const GRAVITY: bool, const MULTI_MATERIAL: bool, const POLYDISPERSE: bool>(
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
    options: &KernelOptions,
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
            // memset).
            // SAFETY: slabs are disjoint ranges of particles, so this task alone accesses elements
            // lo..hi of f and torque, which has n >= hi elements.
            let fs = unsafe { std::slice::from_raw_parts_mut(f.0.add(lo), hi - lo) };
            if GRAVITY {
                for (fi, &m) in fs.iter_mut().zip(&mass[lo..hi]) {
                    *fi = gravity * m;
                }
            } else {
                fs.fill(Vec3::zeros());
            }
            if TANGENTIAL {
                // SAFETY: as above, for torque.
                unsafe { std::slice::from_raw_parts_mut(t.0.add(lo), hi - lo) }.fill(Vec3::zeros());
            }
            PassStats::default()
        });
    }
    let (r0, m0) = if n > 0 { (p.radius[0], p.mass[0]) } else { (0.0, 0.0) };
    let end = !p.v_end.is_empty();
    let ctx = Ctx {
        law,
        limit,
        dt,
        len: geo.length(),
        geo,
        mats,
        walls,
        x: &p.x,
        v: if end { &p.v_end } else { &p.v },
        omega: if end { &p.omega_end } else { &p.omega },
        second_order: end,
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
        prefetch: n >= options.prefetch_from_particles,
        evaluation: options.evaluation.resolve(),
        candidate_loop: options.candidate_loop,
        simd_candidates: options.simd_candidates,
    };
    let mut total = PassStats::default();
    let nslab = slabs.len();
    for colour in 0..3usize.min(nslab) {
        let tasks: Vec<usize> = (colour..nslab).step_by(3).collect();
        let results = exec.run(&tasks, &|s| {
            let (a, b) = (slabs.bounds[s], slabs.bounds[s + 1]);
            let (mut st, w) = match law {
                NormalLaw::Hertz => batch::slab_hertz::<TANGENTIAL, PERIODIC, MULTI_MATERIAL, POLYDISPERSE>(&ctx, a, b),
                NormalLaw::Hooke { .. } => (
                    pairs::pairs::<TANGENTIAL, PERIODIC, MULTI_MATERIAL, POLYDISPERSE, false>(&ctx, a, b),
                    pairs::wall_contacts::<TANGENTIAL, MULTI_MATERIAL, false>(&ctx, a, b),
                ),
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
    if law == NormalLaw::Hertz && nslab > 0 {
        total.evaluation = Some(ctx.evaluation);
    }
    total
}

/// `s[i]` without a bounds check.
///
/// # Safety
/// `i < s.len()`.
#[inline(always)]
unsafe fn get<T: Copy>(s: &[T], i: usize) -> T {
    debug_assert!(i < s.len());
    // SAFETY: the caller's contract.
    unsafe { *s.get_unchecked(i) }
}

#[inline(always)]
fn v(a: &Vec3) -> [f64; 3] {
    [a.x, a.y, a.z]
}
