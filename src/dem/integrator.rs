//! Velocity Verlet for spheres, as LIGGGHTS `fix nve/sphere`:
//! initial: v += dt/2 f/m, x += dt v, omega += dt/2 torque/I;
//! final:   v += dt/2 f/m, omega += dt/2 torque/I.

use crate::dem::forces::{Exec, SharedMut, Slabs};
use crate::dem::particles::{Particles, INERTIA};
use crate::math::Vec3;

/// First half-kick and drift of one contiguous range (plain slices, so the loops compile tight);
/// the largest squared displacement since the last build.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn initial_range<const ROTATION: bool>(
    x: &mut [Vec3],
    v: &mut [Vec3],
    omega: &mut [Vec3],
    f: &[Vec3],
    torque: &[Vec3],
    inv_mass: &[f64],
    inv_inertia: &[f64],
    xb: &[Vec3],
    dt: f64,
) -> f64 {
    let half = 0.5 * dt;
    let n = x.len();
    let (v, f, inv_mass, xb) = (&mut v[..n], &f[..n], &inv_mass[..n], &xb[..n]);
    let mut m = 0.0f64;
    for i in 0..n {
        let h = half * inv_mass[i];
        let (vi, xi, fi, bi) = (&mut v[i], &mut x[i], &f[i], &xb[i]);
        vi.x += fi.x * h;
        vi.y += fi.y * h;
        vi.z += fi.z * h;
        xi.x += vi.x * dt;
        xi.y += vi.y * dt;
        xi.z += vi.z * dt;
        let (dx, dy, dz) = (xi.x - bi.x, xi.y - bi.y, xi.z - bi.z);
        m = m.max(dx * dx + dy * dy + dz * dz);
    }
    if ROTATION {
        let (omega, torque, inv_inertia) = (&mut omega[..n], &torque[..n], &inv_inertia[..n]);
        for i in 0..n {
            let h = half * inv_inertia[i];
            let (o, t) = (&mut omega[i], &torque[i]);
            o.x += t.x * h;
            o.y += t.y * h;
            o.z += t.z * h;
        }
    }
    m
}

/// Second half-kick of one range: (largest |v|^2, 2 x kinetic energy). The rotational energy
/// uses the moment of inertia 0.4 m r^2 (a product, not a division by the stored inverse).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn finalize_range<const ROTATION: bool>(
    v: &mut [Vec3],
    omega: &mut [Vec3],
    f: &[Vec3],
    torque: &[Vec3],
    inv_mass: &[f64],
    inv_inertia: &[f64],
    mass: &[f64],
    radius: &[f64],
    dt: f64,
) -> (f64, f64) {
    let half = 0.5 * dt;
    let n = v.len();
    let (f, inv_mass, mass) = (&f[..n], &inv_mass[..n], &mass[..n]);
    let mut max_speed_sq = 0.0f64;
    let mut ke2 = 0.0f64;
    for i in 0..n {
        let h = half * inv_mass[i];
        let (vi, fi) = (&mut v[i], &f[i]);
        vi.x += fi.x * h;
        vi.y += fi.y * h;
        vi.z += fi.z * h;
        let sq = vi.x * vi.x + vi.y * vi.y + vi.z * vi.z;
        max_speed_sq = max_speed_sq.max(sq);
        ke2 += mass[i] * sq;
    }
    if ROTATION {
        let (omega, torque, inv_inertia, radius) = (&mut omega[..n], &torque[..n], &inv_inertia[..n], &radius[..n]);
        for i in 0..n {
            let h = half * inv_inertia[i];
            let (o, t) = (&mut omega[i], &torque[i]);
            o.x += t.x * h;
            o.y += t.y * h;
            o.z += t.z * h;
            let inertia = INERTIA * mass[i] * radius[i] * radius[i];
            ke2 += (o.x * o.x + o.y * o.y + o.z * o.z) * inertia;
        }
    }
    (max_speed_sq, ke2)
}

/// # Safety
/// `p` points to at least `a + len` elements, and no one else accesses `a..a + len` meanwhile.
unsafe fn range_mut<'a, T>(p: SharedMut<T>, a: usize, len: usize) -> &'a mut [T] {
    std::slice::from_raw_parts_mut(p.0.add(a), len)
}

/// First half-kick and drift over the slabs (in parallel where the executor has threads); the
/// largest squared displacement since the last build.
pub fn initial_par<const ROTATION: bool>(p: &mut Particles, x_build: &[Vec3], dt: f64, slabs: &Slabs, exec: &Exec) -> f64 {
    if slabs.len() <= 1 {
        return initial::<ROTATION>(p, x_build, dt);
    }
    let (x, v, o) = (SharedMut(p.x.as_mut_ptr()), SharedMut(p.v.as_mut_ptr()), SharedMut(p.omega.as_mut_ptr()));
    let (f, t, im, ii) = (&p.f, &p.torque, &p.inv_mass, &p.inv_inertia);
    let tasks: Vec<usize> = (0..slabs.len()).collect();
    let parts = exec.run(&tasks, &|s| {
        let (x, v, o) = (x, v, o);
        let (a, b) = (slabs.bounds[s], slabs.bounds[s + 1]);
        // SAFETY: slabs are disjoint particle ranges.
        unsafe {
            initial_range::<ROTATION>(
                range_mut(x, a, b - a),
                range_mut(v, a, b - a),
                range_mut(o, a, b - a),
                &f[a..b],
                &t[a..b],
                &im[a..b],
                &ii[a..b],
                &x_build[a..b],
                dt,
            )
        }
    });
    parts.into_iter().fold(0.0, f64::max)
}

/// Second half-kick over the slabs; per-slab partial sums combined in slab order, so the result
/// does not depend on the number of threads.
pub fn finalize_par<const ROTATION: bool>(p: &mut Particles, dt: f64, slabs: &Slabs, exec: &Exec) -> KickStats {
    if slabs.len() <= 1 {
        return finalize::<ROTATION>(p, dt);
    }
    let (v, o) = (SharedMut(p.v.as_mut_ptr()), SharedMut(p.omega.as_mut_ptr()));
    let (f, t, im, ii, mass, radius) = (&p.f, &p.torque, &p.inv_mass, &p.inv_inertia, &p.mass, &p.radius);
    let tasks: Vec<usize> = (0..slabs.len()).collect();
    let parts = exec.run(&tasks, &|s| {
        let (v, o) = (v, o);
        let (a, b) = (slabs.bounds[s], slabs.bounds[s + 1]);
        // SAFETY: slabs are disjoint particle ranges.
        unsafe {
            finalize_range::<ROTATION>(range_mut(v, a, b - a), range_mut(o, a, b - a), &f[a..b], &t[a..b], &im[a..b], &ii[a..b], &mass[a..b], &radius[a..b], dt)
        }
    });
    let mut max_speed_sq = 0.0f64;
    let mut ke2 = 0.0f64;
    for (m, k) in parts {
        max_speed_sq = max_speed_sq.max(m);
        ke2 += k;
    }
    if ke2.is_nan() {
        max_speed_sq = f64::NAN;
    }
    KickStats { max_speed_sq, kinetic_energy: 0.5 * ke2 }
}

/// First half-kick and drift. Returns the largest squared displacement since the last neighbour
/// build (`x_build`), for the skin/2 rebuild trigger.
#[inline]
pub fn initial<const ROTATION: bool>(p: &mut Particles, x_build: &[Vec3], dt: f64) -> f64 {
    initial_range::<ROTATION>(&mut p.x, &mut p.v, &mut p.omega, &p.f, &p.torque, &p.inv_mass, &p.inv_inertia, x_build, dt)
}

/// What the final half-kick measures on the way (so no extra pass is needed).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KickStats {
    /// Largest |v|^2.
    pub max_speed_sq: f64,
    /// Translational + rotational kinetic energy.
    pub kinetic_energy: f64,
}

/// Second half-kick; measures the largest speed and the kinetic energy.
#[inline]
pub fn finalize<const ROTATION: bool>(p: &mut Particles, dt: f64) -> KickStats {
    let (mut max_speed_sq, ke2) =
        finalize_range::<ROTATION>(&mut p.v, &mut p.omega, &p.f, &p.torque, &p.inv_mass, &p.inv_inertia, &p.mass, &p.radius, dt);
    // max() drops NaN: keep it visible for the non-finite check.
    if ke2.is_nan() {
        max_speed_sq = f64::NAN;
    }
    KickStats { max_speed_sq, kinetic_energy: 0.5 * ke2 }
}

/// Kinetic energy and largest squared speed of the current state (no integration).
pub fn measure(p: &Particles) -> KickStats {
    let mut max_speed_sq = 0.0f64;
    let mut ke2 = 0.0;
    for i in 0..p.len() {
        let s = p.v[i].norm_squared();
        max_speed_sq = max_speed_sq.max(s);
        ke2 += p.mass[i] * s + p.omega[i].norm_squared() * (INERTIA * p.mass[i] * p.radius[i] * p.radius[i]);
    }
    KickStats { max_speed_sq, kinetic_energy: 0.5 * ke2 }
}
