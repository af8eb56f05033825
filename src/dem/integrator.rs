//! Velocity Verlet for spheres, as LIGGGHTS `fix nve/sphere`:
//! initial: v += dt/2 f/m, x += dt v, omega += dt/2 torque/I;
//! final:   v += dt/2 f/m, omega += dt/2 torque/I.

use crate::dem::forces::{Exec, SharedMut, Slabs};
use crate::dem::particles::Particles;
use crate::math::Vec3;

/// First half-kick and drift over the slabs (in parallel where the executor has threads); the
/// largest squared displacement since the last build.
pub fn initial_par<const ROTATION: bool>(p: &mut Particles, x_build: &[Vec3], dt: f64, slabs: &Slabs, exec: &Exec) -> f64 {
    if slabs.len() <= 1 {
        return initial::<ROTATION>(p, x_build, dt);
    }
    let half = 0.5 * dt;
    let (x, v, o) = (SharedMut(p.x.as_mut_ptr()), SharedMut(p.v.as_mut_ptr()), SharedMut(p.omega.as_mut_ptr()));
    let (f, t, im, ii) = (&p.f, &p.torque, &p.inv_mass, &p.inv_inertia);
    let tasks: Vec<usize> = (0..slabs.len()).collect();
    let parts = exec.run(&tasks, &|s| {
        let (x, v, o) = (x, v, o);
        let mut m = 0.0f64;
        for i in slabs.bounds[s]..slabs.bounds[s + 1] {
            // SAFETY: slabs are disjoint particle ranges.
            unsafe {
                let vi = &mut *v.0.add(i);
                *vi += f[i] * (half * im[i]);
                let xi = &mut *x.0.add(i);
                *xi += *vi * dt;
                m = m.max((*xi - x_build[i]).norm_squared());
                if ROTATION {
                    *o.0.add(i) += t[i] * (half * ii[i]);
                }
            }
        }
        m
    });
    parts.into_iter().fold(0.0, f64::max)
}

/// Second half-kick over the slabs; per-slab partial sums combined in slab order, so the result
/// does not depend on the number of threads.
pub fn finalize_par<const ROTATION: bool>(p: &mut Particles, dt: f64, slabs: &Slabs, exec: &Exec) -> KickStats {
    if slabs.len() <= 1 {
        return finalize::<ROTATION>(p, dt);
    }
    let half = 0.5 * dt;
    let (v, o) = (SharedMut(p.v.as_mut_ptr()), SharedMut(p.omega.as_mut_ptr()));
    let (f, t, im, ii, mass) = (&p.f, &p.torque, &p.inv_mass, &p.inv_inertia, &p.mass);
    let tasks: Vec<usize> = (0..slabs.len()).collect();
    let parts = exec.run(&tasks, &|s| {
        let (v, o) = (v, o);
        let mut max_speed_sq = 0.0f64;
        let mut ke2 = 0.0f64;
        for i in slabs.bounds[s]..slabs.bounds[s + 1] {
            // SAFETY: slabs are disjoint particle ranges.
            unsafe {
                let vi = &mut *v.0.add(i);
                *vi += f[i] * (half * im[i]);
                let sq = vi.norm_squared();
                max_speed_sq = max_speed_sq.max(sq);
                ke2 += mass[i] * sq;
            }
        }
        if ROTATION {
            for i in slabs.bounds[s]..slabs.bounds[s + 1] {
                unsafe {
                    let oi = &mut *o.0.add(i);
                    *oi += t[i] * (half * ii[i]);
                    ke2 += oi.norm_squared() / ii[i];
                }
            }
        }
        (max_speed_sq, ke2)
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
    let half = 0.5 * dt;
    let mut max_disp_sq = 0.0f64;
    let n = p.len();
    let (x, v, f) = (&mut p.x[..n], &mut p.v[..n], &p.f[..n]);
    let inv_mass = &p.inv_mass[..n];
    let xb = &x_build[..n];
    for i in 0..n {
        v[i] += f[i] * (half * inv_mass[i]);
        x[i] += v[i] * dt;
        max_disp_sq = max_disp_sq.max((x[i] - xb[i]).norm_squared());
    }
    if ROTATION {
        let (omega, torque, inv_inertia) = (&mut p.omega[..n], &p.torque[..n], &p.inv_inertia[..n]);
        for i in 0..n {
            omega[i] += torque[i] * (half * inv_inertia[i]);
        }
    }
    max_disp_sq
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
    let half = 0.5 * dt;
    let n = p.len();
    let mut max_speed_sq = 0.0f64;
    let mut ke2 = 0.0f64;
    {
        let (v, f, inv_mass, mass) = (&mut p.v[..n], &p.f[..n], &p.inv_mass[..n], &p.mass[..n]);
        for i in 0..n {
            v[i] += f[i] * (half * inv_mass[i]);
            let s = v[i].norm_squared();
            max_speed_sq = max_speed_sq.max(s);
            ke2 += mass[i] * s;
        }
    }
    if ROTATION {
        let (omega, torque, inv_inertia) = (&mut p.omega[..n], &p.torque[..n], &p.inv_inertia[..n]);
        for i in 0..n {
            omega[i] += torque[i] * (half * inv_inertia[i]);
            ke2 += omega[i].norm_squared() / inv_inertia[i];
        }
    }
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
        ke2 += p.mass[i] * s + p.omega[i].norm_squared() / p.inv_inertia[i];
    }
    KickStats { max_speed_sq, kinetic_energy: 0.5 * ke2 }
}
