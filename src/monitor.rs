//! The time-step monitor: `fix check/timestep/gran` (spec: check_timestep_gran.txt).
//!
//! Per-particle quantities that do not change while the particle set is the same (the Rayleigh time
//! and the Hertz prefactor (m_eff^2 / (r_eff Y_eff^2))^0.2) are reduced to their minima once, in
//! `Monitor::new`. A check then costs O(1): the largest particle speed is tracked by the integrator
//! during its final half-step, and the driven wall's speed is known.

use crate::dem::world::World;

/// dt > fraction_r * t_r.
pub const FLAG_RAYLEIGH: u32 = 1;
/// dt > fraction_h * t_h.
pub const FLAG_HERTZ: u32 = 2;
/// skin / (v_rel dt) < 1.
pub const FLAG_SKIN: u32 = 4;
/// v_rel dt > r_min.
pub const FLAG_RMIN: u32 = 8;

/// Reported for "infinite" (nothing moves): the largest finite double, so outputs stay finite.
pub const INFINITE: f64 = f64::MAX;

/// The tunable settings a check uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MonitorSettings {
    pub fraction_r: f64,
    pub fraction_h: f64,
    pub vmax: f64,
    pub skin: f64,
    pub liggghts_compatible: bool,
}

/// Precomputed minima over the particle set.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Monitor {
    /// min over particles of t_r = pi r sqrt(rho/G) / (0.1631 nu + 0.8766), G = Y / (2 (1 + nu)).
    pub rayleigh_time: f64,
    /// min over particles of (m_eff^2 / (r_eff Y_eff^2))^0.2, so that t_h = 2.87 * this * v_rel^-0.2.
    pub hertz_prefactor: f64,
    /// Smallest radius.
    pub r_min: f64,
    pub liggghts_compatible: bool,
}

/// One evaluation.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Check {
    pub fraction_rayleigh: f64,
    pub fraction_hertz: f64,
    pub skin_ratio: f64,
    pub rayleigh_time: f64,
    pub hertz_time: f64,
    /// max(2 v_p, v_p + v_wall), v_p raised to vmax.
    pub v_rel: f64,
    pub dt_limit: f64,
    pub r_min: f64,
    pub flags: u32,
}

/// Rayleigh time of one sphere.
pub fn rayleigh_time(radius: f64, density: f64, youngs_modulus: f64, poisson_ratio: f64) -> f64 {
    let shear_modulus = youngs_modulus / (2.0 * (1.0 + poisson_ratio));
    std::f64::consts::PI * radius * (density / shear_modulus).sqrt() / (0.1631 * poisson_ratio + 0.8766)
}

/// (m_eff^2 / (r_eff Y_eff^2))^0.2 for the collision of a sphere with itself, effective quantities
/// as in `pair gran`: m_eff = m/2 (LIGGGHTS 3.8's check uses m_eff = m: `liggghts_compatible`),
/// r_eff = r/2, Y_eff = Y / (2 (1 - nu^2)).
pub fn hertz_prefactor(radius: f64, mass: f64, youngs_modulus: f64, poisson_ratio: f64, liggghts_compatible: bool) -> f64 {
    let m_eff = if liggghts_compatible { mass } else { 0.5 * mass };
    let r_eff = 0.5 * radius;
    let y_eff = youngs_modulus / (2.0 * (1.0 - poisson_ratio * poisson_ratio));
    (m_eff * m_eff / (r_eff * y_eff * y_eff)).powf(0.2)
}

impl Monitor {
    /// Reduce the per-particle quantities of the current particle set.
    pub fn new(world: &World, liggghts_compatible: bool) -> Monitor {
        let p = &world.particles;
        let mut t_r = f64::INFINITY;
        let mut pref = f64::INFINITY;
        let mut r_min = f64::INFINITY;
        for i in 0..p.len() {
            let m = &world.materials[p.material[i] as usize];
            let r = p.radius[i];
            t_r = t_r.min(rayleigh_time(r, m.density, m.youngs_modulus, m.poisson_ratio));
            pref = pref.min(hertz_prefactor(r, p.mass[i], m.youngs_modulus, m.poisson_ratio, liggghts_compatible));
            r_min = r_min.min(r);
        }
        Monitor { rayleigh_time: t_r, hertz_prefactor: pref, r_min, liggghts_compatible }
    }

    /// Evaluate the criteria for step size dt at the world's current state.
    pub fn check(&self, world: &World, dt: f64, s: &MonitorSettings) -> Check {
        self.evaluate(world.max_speed(), world.max_wall_speed(), dt, s)
    }

    /// The criteria for a given largest particle speed and largest moving-wall speed.
    pub fn evaluate(&self, v_particles: f64, v_wall: f64, dt: f64, s: &MonitorSettings) -> Check {
        if self.r_min == f64::INFINITY {
            // No particles: nothing can go wrong.
            return Check {
                skin_ratio: INFINITE,
                rayleigh_time: INFINITE,
                hertz_time: INFINITE,
                dt_limit: INFINITE,
                r_min: INFINITE,
                ..Check::default()
            };
        }
        let v_p = v_particles.max(s.vmax);
        let v_rel = (2.0 * v_p).max(v_p + v_wall);
        let t_r = self.rayleigh_time;
        let moving = v_rel > 0.0;
        let t_h = if moving { 2.87 * self.hertz_prefactor * v_rel.powf(-0.2) } else { f64::INFINITY };
        let fraction_rayleigh = dt / t_r;
        let fraction_hertz = if moving { dt / t_h } else { 0.0 };
        let travel = v_rel * dt;
        let skin_ratio = if moving { s.skin / travel } else { f64::INFINITY };
        let mut dt_limit = s.fraction_r * t_r;
        if moving {
            dt_limit = dt_limit.min(s.fraction_h * t_h).min(s.skin / v_rel).min(self.r_min / v_rel);
        }
        let mut flags = 0;
        if fraction_rayleigh > s.fraction_r {
            flags |= FLAG_RAYLEIGH;
        }
        if fraction_hertz > s.fraction_h {
            flags |= FLAG_HERTZ;
        }
        if skin_ratio < 1.0 {
            flags |= FLAG_SKIN;
        }
        if travel > self.r_min {
            flags |= FLAG_RMIN;
        }
        let finite = |x: f64| if x.is_finite() { x } else { INFINITE };
        Check {
            fraction_rayleigh,
            fraction_hertz,
            skin_ratio: finite(skin_ratio),
            rayleigh_time: t_r,
            // Moving with an infinite Hertz time is an overflow (extreme materials), kept as it is
            // so that the model refuses it; at rest, "infinite" is the largest double.
            hertz_time: if moving { t_h } else { INFINITE },
            v_rel,
            dt_limit: finite(dt_limit),
            r_min: self.r_min,
            flags,
        }
    }
}
