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

use crate::dem::contact::{self, Kinematics, NormalLaw};
use crate::dem::material::MaterialTable;
use crate::dem::neighbor::{Geometry, NeighborList};
use crate::dem::particles::Particles;
use crate::dem::walls::Wall;
use crate::math::Vec3;

/// What a scene uses; each `false` selects a cheaper kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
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
#[derive(Clone, Copy, Debug, Default, PartialEq)]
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
#[derive(Clone, Debug, Default, PartialEq)]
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
    wall_pairs: &'a [(u32, u32)],
    f: SharedMut<Vec3>,
    torque: SharedMut<Vec3>,
    shear: SharedMut<Vec3>,
    wall_shear: SharedMut<Vec3>,
    /// Monodisperse, single-material constants (used when the features say so).
    r_eff0: f64,
    m_eff0: f64,
}

unsafe impl Sync for Ctx<'_> {}

/// Runs independent tasks: in order on this thread, or on a rayon pool owned by the world (no
/// process-global pool, so FMU instances stay independent). Results come back in task order.
#[derive(Clone, Default)]
pub enum Exec {
    #[default]
    Serial,
    Pool(std::sync::Arc<rayon::ThreadPool>),
}

impl Exec {
    /// An executor with `threads` threads (1 or less: serial).
    pub fn with_threads(threads: usize) -> Exec {
        if threads <= 1 {
            return Exec::Serial;
        }
        match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
            Ok(pool) => Exec::Pool(std::sync::Arc::new(pool)),
            Err(_) => Exec::Serial,
        }
    }

    pub fn threads(&self) -> usize {
        match self {
            Exec::Serial => 1,
            Exec::Pool(p) => p.current_num_threads(),
        }
    }

    pub fn run<R: Send>(&self, tasks: &[usize], f: &(dyn Fn(usize) -> R + Sync)) -> Vec<R> {
        match self {
            Exec::Serial => tasks.iter().map(|&s| f(s)).collect(),
            Exec::Pool(pool) if tasks.len() > 1 => {
                use rayon::prelude::*;
                pool.install(|| tasks.par_iter().map(|&s| f(s)).collect())
            }
            Exec::Pool(_) => tasks.iter().map(|&s| f(s)).collect(),
        }
    }
}

impl std::fmt::Debug for Exec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Exec({} threads)", self.threads())
    }
}

/// The executor is not simulation state: two worlds compare equal whatever they run on.
impl PartialEq for Exec {
    fn eq(&self, _: &Exec) -> bool {
        true
    }
}

/// Compute all forces and torques. `features` selects the kernel.
#[allow(clippy::too_many_arguments)]
pub fn compute(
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
            run::<$t, $p, $g, $m, $d>(law, limit, gravity, p, nl, mats, walls, geo, slabs, exec, dt)
        };
    }
    macro_rules! d {
        ($t:literal, $p:literal, $g:literal, $m:literal) => {
            if features.polydisperse { go!($t, $p, $g, $m, true) } else { go!($t, $p, $g, $m, false) }
        };
    }
    macro_rules! m {
        ($t:literal, $p:literal, $g:literal) => {
            if features.multi_material { d!($t, $p, $g, true) } else { d!($t, $p, $g, false) }
        };
    }
    macro_rules! g {
        ($t:literal, $p:literal) => {
            if features.gravity { m!($t, $p, true) } else { m!($t, $p, false) }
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
    // Gravity (or zero) first, per slab in parallel (independent writes).
    {
        let f = SharedMut(p.f.as_mut_ptr());
        let t = SharedMut(p.torque.as_mut_ptr());
        let mass = &p.mass;
        let all: Vec<usize> = (0..slabs.len()).collect();
        exec.run(&all, &|s| {
            let (f, t) = (f, t);
            for i in slabs.bounds[s]..slabs.bounds[s + 1] {
                // SAFETY: slabs are disjoint ranges of particles.
                unsafe {
                    *f.0.add(i) = if G { gravity * mass[i] } else { Vec3::zeros() };
                    if T {
                        *t.0.add(i) = Vec3::zeros();
                    }
                }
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
        wall_pairs: &nl.wall_pairs,
        f: SharedMut(p.f.as_mut_ptr()),
        torque: SharedMut(p.torque.as_mut_ptr()),
        shear: SharedMut(nl.shear.as_mut_ptr()),
        wall_shear: SharedMut(nl.wall_shear.as_mut_ptr()),
        // The same expressions as the polydisperse path computes for two equal particles.
        r_eff0: r0 * r0 / (r0 + r0),
        m_eff0: m0 * m0 / (m0 + m0),
    };
    let mut total = PassStats::default();
    let nslab = slabs.len();
    for colour in 0..3usize.min(nslab) {
        let tasks: Vec<usize> = (colour..nslab).step_by(3).collect();
        let results = exec.run(&tasks, &|s| {
            let (a, b) = (slabs.bounds[s], slabs.bounds[s + 1]);
            let mut st = pairs::<T, P, M, D>(&ctx, a, b);
            let w = wall_contacts::<T, M>(&ctx, a, b);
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

/// Particle-particle contacts of particles a..b.
#[inline(always)]
fn pairs<const T: bool, const P: bool, const M: bool, const D: bool>(c: &Ctx, a: usize, b: usize) -> PassStats {
    let mut n_contacts = 0usize;
    let mut worst = Worst::default();
    let props0 = c.mats.pair(0, 0);
    for i in a..b {
        let xi = c.x[i];
        let vi = c.v[i];
        let oi = c.omega[i];
        let ri = c.radius[i];
        let mi = c.mass[i];
        let mat_i = c.material[i];
        let mut fi = Vec3::zeros();
        let mut ti = Vec3::zeros();
        for k in c.start[i] as usize..c.start[i + 1] as usize {
            let j = c.partner[k] as usize;
            let mut d = xi - c.x[j];
            if P {
                c.geo.min_image(&mut d, &c.len);
            }
            let rsq = d.norm_squared();
            let rj = if D { c.radius[j] } else { ri };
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
                let mj = c.mass[j];
                (ri * rj / radsum, mi * mj / (mi + mj))
            } else {
                (c.r_eff0, c.m_eff0)
            };
            let kin = Kinematics {
                en: d * (1.0 / r),
                deltan,
                vr: vi - c.v[j],
                omega_i: oi,
                omega_j: if T { c.omega[j] } else { Vec3::zeros() },
                cri: ri - 0.5 * deltan,
                crj: rj - 0.5 * deltan,
                r_eff,
                m_eff,
            };
            let props = if M { c.mats.pair(mat_i, c.material[j]) } else { props0 };
            let shear = unsafe { &mut *c.shear.0.add(k) };
            let cf = contact::resolve::<T>(c.law, c.limit, &kin, props, shear, c.dt);
            fi += cf.force;
            unsafe {
                *c.f.0.add(j) -= cf.force;
                if T {
                    *c.torque.0.add(j) += cf.torque_j;
                }
            }
            if T {
                ti += cf.torque_i;
            }
            n_contacts += 1;
            let ratio = deltan / ri.min(rj);
            if ratio > worst.ratio {
                worst = Worst { ratio, i: i as u32, j: j as u32, deltan };
            }
        }
        unsafe {
            *c.f.0.add(i) += fi;
            if T {
                *c.torque.0.add(i) += ti;
            }
        }
    }
    PassStats { n_contacts, worst, wall_force: 0.0 }
}

/// Particle-wall contacts of particles a..b (the wall list is sorted by particle).
#[inline(always)]
fn wall_contacts<const T: bool, const M: bool>(c: &Ctx, a: usize, b: usize) -> PassStats {
    let mut st = PassStats::default();
    if c.wall_pairs.is_empty() {
        return st;
    }
    let from = c.wall_pairs.partition_point(|&(i, _)| (i as usize) < a);
    let props0 = c.mats.pair(0, 0);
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
        let kin = Kinematics {
            en: wall.normal,
            deltan,
            vr: c.v[i] - wall.velocity_vector(),
            omega_i: c.omega[i],
            omega_j: Vec3::zeros(),
            cri: ri - 0.5 * deltan,
            crj: 0.0,
            r_eff: ri,
            m_eff: c.mass[i],
        };
        let props = if M { c.mats.pair(c.material[i], wall.material) } else { props0 };
        let shear = unsafe { &mut *c.wall_shear.0.add(k) };
        let cf = contact::resolve::<T>(c.law, c.limit, &kin, props, shear, c.dt);
        unsafe {
            *c.f.0.add(i) += cf.force;
            if T {
                *c.torque.0.add(i) += cf.torque_i;
            }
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
