//! Velocity Verlet for spheres, as LIGGGHTS `fix nve/sphere`:
//! initial: v += dt/2 f/m, x += dt v, omega += dt/2 torque/I;
//! final:   v += dt/2 f/m, omega += dt/2 torque/I.
//!
//! `fused` runs the final half-kick of one step and the initial half-kick and drift of the next in
//! one pass (both read the same forces): per particle the same operations in the same order as
//! `finalize` followed by `initial`, so the same bits, with one pass over the arrays instead of two.

use crate::dem::forces::{Exec, SharedMut, Slabs};
use crate::dem::particles::{Particles, INERTIA};
use crate::math::Vec3;

/// `m.max(x)` for a non-NaN running maximum m (x NaN leaves m): one compare-select instead of
/// `f64::max`'s NaN handling on both operands.
#[inline(always)]
fn max_nan_ignored(m: f64, x: f64) -> f64 {
    if x > m {
        x
    } else {
        m
    }
}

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
        m = max_nan_ignored(m, dx * dx + dy * dy + dz * dz);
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
        max_speed_sq = max_nan_ignored(max_speed_sq, sq);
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

/// What `fused_range` measured: the final half-kick's (largest |v|^2, 2 x kinetic energy), the
/// largest squared displacement since the last build after the next drift, and whether the pass
/// stopped at a non-finite speed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FusedStats {
    pub max_speed_sq: f64,
    pub ke2: f64,
    pub max_disp_sq: f64,
    /// A particle's speed after the final half-kick was not finite: from that particle on, only the
    /// final half-kick was done (the state is the full step's, for the error report).
    pub stopped: bool,
}

/// Final half-kick of one step, then the initial half-kick and drift of the next, for one range:
/// per particle exactly the operations of `finalize_range` followed by `initial_range` (same order,
/// so the same bits; the kinetic energy is summed over the translational part first, then the
/// rotational part, as `finalize_range` does). If a speed after the final half-kick is not finite
/// (the step has blown up and will be reported), the rest of the range gets the final half-kick
/// only, so the first non-finite particle is reported with its full-step state.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn fused_range<const ROTATION: bool>(
    x: &mut [Vec3],
    v: &mut [Vec3],
    omega: &mut [Vec3],
    f: &[Vec3],
    torque: &[Vec3],
    inv_mass: &[f64],
    inv_inertia: &[f64],
    mass: &[f64],
    radius: &[f64],
    xb: &[Vec3],
    dt: f64,
) -> FusedStats {
    let half = 0.5 * dt;
    let n = x.len();
    let (v, f, inv_mass, mass, xb) = (&mut v[..n], &f[..n], &inv_mass[..n], &mass[..n], &xb[..n]);
    let mut max_speed_sq = 0.0f64;
    let mut ke2 = 0.0f64;
    let mut m = 0.0f64;
    let mut i = 0;
    while i < n {
        let h = half * inv_mass[i];
        let (vi, xi, fi, bi) = (&mut v[i], &mut x[i], &f[i], &xb[i]);
        // finalize
        vi.x += fi.x * h;
        vi.y += fi.y * h;
        vi.z += fi.z * h;
        let sq = vi.x * vi.x + vi.y * vi.y + vi.z * vi.z;
        max_speed_sq = max_nan_ignored(max_speed_sq, sq);
        ke2 += mass[i] * sq;
        if !(sq < f64::INFINITY) {
            break;
        }
        // initial of the next step
        vi.x += fi.x * h;
        vi.y += fi.y * h;
        vi.z += fi.z * h;
        xi.x += vi.x * dt;
        xi.y += vi.y * dt;
        xi.z += vi.z * dt;
        let (dx, dy, dz) = (xi.x - bi.x, xi.y - bi.y, xi.z - bi.z);
        m = max_nan_ignored(m, dx * dx + dy * dy + dz * dz);
        i += 1;
    }
    if i < n {
        // Blown up at particle i (already kicked and measured): the rest at the full step only.
        let (mut ms, mut k2) = finalize_range::<ROTATION>(&mut v[i + 1..], &mut omega[i + 1..], &f[i + 1..], &torque[i + 1..], &inv_mass[i + 1..], &inv_inertia[i + 1..], &mass[i + 1..], &radius[i + 1..], dt);
        if ROTATION {
            let (m0, r0) = finalize_rot(&mut omega[..=i], &torque[..=i], &inv_inertia[..=i], mass, radius, dt);
            ms = ms.max(m0);
            k2 += r0;
        }
        return FusedStats { max_speed_sq: max_speed_sq.max(ms), ke2: ke2 + k2, max_disp_sq: m, stopped: true };
    }
    if ROTATION {
        let (omega, torque, inv_inertia, radius) = (&mut omega[..n], &torque[..n], &inv_inertia[..n], &radius[..n]);
        let mut i = 0;
        while i < n {
            let h = half * inv_inertia[i];
            let (o, t) = (&mut omega[i], &torque[i]);
            o.x += t.x * h;
            o.y += t.y * h;
            o.z += t.z * h;
            let inertia = INERTIA * mass[i] * radius[i] * radius[i];
            let e = (o.x * o.x + o.y * o.y + o.z * o.z) * inertia;
            ke2 += e;
            if !(e < f64::INFINITY) {
                break;
            }
            o.x += t.x * h;
            o.y += t.y * h;
            o.z += t.z * h;
            i += 1;
        }
        if i < n {
            let (_, k2) = finalize_rot(&mut omega[i + 1..], &torque[i + 1..], &inv_inertia[i + 1..], &mass[i + 1..], &radius[i + 1..], dt);
            return FusedStats { max_speed_sq, ke2: ke2 + k2, max_disp_sq: m, stopped: true };
        }
    }
    FusedStats { max_speed_sq, ke2, max_disp_sq: m, stopped: false }
}

/// The rotational half-kick of `finalize_range` alone (error path of `fused_range`): (0, its energy).
fn finalize_rot(omega: &mut [Vec3], torque: &[Vec3], inv_inertia: &[f64], mass: &[f64], radius: &[f64], dt: f64) -> (f64, f64) {
    let half = 0.5 * dt;
    let mut ke2 = 0.0;
    for i in 0..omega.len() {
        let h = half * inv_inertia[i];
        let (o, t) = (&mut omega[i], &torque[i]);
        o.x += t.x * h;
        o.y += t.y * h;
        o.z += t.z * h;
        ke2 += (o.x * o.x + o.y * o.y + o.z * o.z) * (INERTIA * mass[i] * radius[i] * radius[i]);
    }
    (0.0, ke2)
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

/// The final half-kick of this step and the initial half-kick and drift of the next (see
/// `fused_range`) over the slabs: (the final half-kick's measurements, the largest squared
/// displacement since the last build after the drift). Per-slab results are combined in slab order,
/// as `finalize_par` and `initial_par` do, so the result is theirs bit for bit.
pub fn fused_par<const ROTATION: bool>(p: &mut Particles, x_build: &[Vec3], dt: f64, slabs: &Slabs, exec: &Exec) -> (KickStats, f64) {
    let parts: Vec<FusedStats> = if slabs.len() <= 1 {
        vec![fused_range::<ROTATION>(&mut p.x, &mut p.v, &mut p.omega, &p.f, &p.torque, &p.inv_mass, &p.inv_inertia, &p.mass, &p.radius, x_build, dt)]
    } else {
        let (x, v, o) = (SharedMut(p.x.as_mut_ptr()), SharedMut(p.v.as_mut_ptr()), SharedMut(p.omega.as_mut_ptr()));
        let (f, t, im, ii, mass, radius) = (&p.f, &p.torque, &p.inv_mass, &p.inv_inertia, &p.mass, &p.radius);
        let tasks: Vec<usize> = (0..slabs.len()).collect();
        exec.run(&tasks, &|s| {
            let (x, v, o) = (x, v, o);
            let (a, b) = (slabs.bounds[s], slabs.bounds[s + 1]);
            // SAFETY: slabs are disjoint particle ranges.
            unsafe {
                fused_range::<ROTATION>(
                    range_mut(x, a, b - a),
                    range_mut(v, a, b - a),
                    range_mut(o, a, b - a),
                    &f[a..b],
                    &t[a..b],
                    &im[a..b],
                    &ii[a..b],
                    &mass[a..b],
                    &radius[a..b],
                    &x_build[a..b],
                    dt,
                )
            }
        })
    };
    let (mut max_speed_sq, mut ke2, mut disp) = (0.0f64, 0.0f64, 0.0f64);
    for r in parts {
        max_speed_sq = max_speed_sq.max(r.max_speed_sq);
        ke2 += r.ke2;
        disp = disp.max(r.max_disp_sq);
    }
    if ke2.is_nan() {
        max_speed_sq = f64::NAN;
    }
    (KickStats { max_speed_sq, kinetic_energy: 0.5 * ke2 }, disp)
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
