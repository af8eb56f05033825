//! Velocity Verlet for spheres, as LIGGGHTS `fix nve/sphere`:
//! initial: v += dt/2 f/m, x += dt v, omega += dt/2 torque/I;
//! final:   v += dt/2 f/m, omega += dt/2 torque/I.

use crate::dem::particles::Particles;
use crate::math::Vec3;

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
