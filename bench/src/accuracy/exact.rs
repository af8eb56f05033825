//! The exact answer for a normal impact under LIGGGHTS' damped Hertz law, by integrating the 1-D
//! contact equation to round-off with an adaptive Dormand-Prince 5(4) scheme:
//!
//!   m* delta'' = -(kn delta + gamma_n delta') + m* a,   kn = 4/3 Y* sqrt(R* delta),
//!   gamma_n = gn_coef sqrt(m* sqrt(R* delta))            (`dem::material::PairProps`),
//!
//! from delta = 0 with delta' = v (the impact speed) until delta returns to 0. `a` is a constant
//! acceleration pushing into the contact (gravity towards a floor). For e = 1 (gamma_n = 0, a = 0)
//! this is Hertz theory: duration 2.868 (m*^2/(R* Y*^2 v))^(1/5), maximum overlap
//! (15 m* v^2/(16 Y* sqrt(R*)))^(2/5), rebound speed v (checked by the tests below).

/// One normal contact.
#[derive(Clone, Copy, Debug)]
pub struct ContactOde {
    pub m_eff: f64,
    pub r_eff: f64,
    pub y_eff: f64,
    pub gn_coef: f64,
    /// Constant acceleration into the contact (m/s^2).
    pub push: f64,
    pub limit_force: bool,
}

/// The exact outcome of one impact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impact {
    pub duration: f64,
    pub max_overlap: f64,
    /// Separation speed when the overlap returns to zero.
    pub rebound_speed: f64,
}

impl ContactOde {
    fn accel(&self, d: f64, u: f64) -> f64 {
        if d <= 0.0 {
            return self.push;
        }
        let sq = (self.r_eff * d).sqrt();
        let kn = 4.0 / 3.0 * self.y_eff * sq;
        let gamma = self.gn_coef * (self.m_eff * sq).sqrt();
        let mut f = kn * d + gamma * u;
        if self.limit_force && f < 0.0 {
            f = 0.0;
        }
        -f / self.m_eff + self.push
    }

    /// Integrate the impact at speed `v` with relative tolerance `rtol`.
    pub fn solve(&self, v: f64, rtol: f64) -> Impact {
        // Scale of the contact time and the overlap (elastic Hertz).
        let tc = 2.87 * (self.m_eff * self.m_eff / (self.r_eff * self.y_eff * self.y_eff * v)).powf(0.2);
        let dmax = (15.0 * self.m_eff * v * v / (16.0 * self.y_eff * self.r_eff.sqrt())).powf(0.4);
        let scale = [dmax, v];
        let f = |y: [f64; 2]| [y[1], self.accel(y[0], y[1])];
        let mut t = 0.0;
        let mut y = [0.0, v];
        let mut k1 = f(y);
        let mut h = 1e-9 * tc;
        let mut max_overlap = None;
        loop {
            let (y_new, k7, err) = dopri_step(&f, y, k1, h, &scale, rtol);
            if err > 1.0 {
                h *= (0.9 * err.powf(-0.2)).max(0.1);
                continue;
            }
            let t_new = t + h;
            // Maximum overlap: delta' changes sign in this step.
            if max_overlap.is_none() && y[1] > 0.0 && y_new[1] <= 0.0 {
                let s = root(|s| hermite(y[1], k1[1], y_new[1], k7[1], h, s));
                max_overlap = Some(hermite(y[0], y[1], y_new[0], y_new[1], h, s));
            }
            // End of contact: delta returns below zero.
            if t > 0.0 && y_new[0] < 0.0 && y_new[1] < 0.0 {
                let s = root(|s| hermite(y[0], y[1], y_new[0], y_new[1], h, s));
                let u = hermite(y[1], k1[1], y_new[1], k7[1], h, s);
                return Impact { duration: t + s * h, max_overlap: max_overlap.unwrap_or(0.0), rebound_speed: -u };
            }
            t = t_new;
            y = y_new;
            k1 = k7;
            h *= (0.9 * err.max(1e-10).powf(-0.2)).min(4.0);
            assert!(t < 100.0 * tc, "the contact does not end");
        }
    }
}

/// Cubic Hermite interpolant over one step of size h at s in [0, 1].
fn hermite(y0: f64, d0: f64, y1: f64, d1: f64, h: f64, s: f64) -> f64 {
    let (s2, s3) = (s * s, s * s * s);
    (2.0 * s3 - 3.0 * s2 + 1.0) * y0 + (s3 - 2.0 * s2 + s) * h * d0 + (-2.0 * s3 + 3.0 * s2) * y1 + (s3 - s2) * h * d1
}

/// Root in [0, 1] of a function that changes sign there (bisection to round-off).
fn root(g: impl Fn(f64) -> f64) -> f64 {
    let (mut a, mut b) = (0.0, 1.0);
    let ga = g(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        if (g(m) > 0.0) == (ga > 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// One Dormand-Prince 5(4) step (FSAL): the new state, its derivative, and the scaled error norm.
fn dopri_step(
    f: &impl Fn([f64; 2]) -> [f64; 2],
    y: [f64; 2],
    k1: [f64; 2],
    h: f64,
    scale: &[f64; 2],
    rtol: f64,
) -> ([f64; 2], [f64; 2], f64) {
    let add = |y: [f64; 2], terms: &[(f64, [f64; 2])]| {
        let mut r = y;
        for (c, k) in terms {
            r[0] += h * c * k[0];
            r[1] += h * c * k[1];
        }
        r
    };
    let k2 = f(add(y, &[(1.0 / 5.0, k1)]));
    let k3 = f(add(y, &[(3.0 / 40.0, k1), (9.0 / 40.0, k2)]));
    let k4 = f(add(y, &[(44.0 / 45.0, k1), (-56.0 / 15.0, k2), (32.0 / 9.0, k3)]));
    let k5 = f(add(y, &[(19372.0 / 6561.0, k1), (-25360.0 / 2187.0, k2), (64448.0 / 6561.0, k3), (-212.0 / 729.0, k4)]));
    let k6 = f(add(y, &[(9017.0 / 3168.0, k1), (-355.0 / 33.0, k2), (46732.0 / 5247.0, k3), (49.0 / 176.0, k4), (-5103.0 / 18656.0, k5)]));
    let y5 = add(y, &[(35.0 / 384.0, k1), (500.0 / 1113.0, k3), (125.0 / 192.0, k4), (-2187.0 / 6784.0, k5), (11.0 / 84.0, k6)]);
    let k7 = f(y5);
    let e = [71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0];
    let ks = [k1, k2, k3, k4, k5, k6, k7];
    let mut err: f64 = 0.0;
    for c in 0..2 {
        let mut s = 0.0;
        for (ek, k) in e.iter().zip(&ks) {
            s += ek * k[c];
        }
        err = err.max((h * s).abs() / (rtol * scale[c]));
    }
    (y5, k7, err)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ode(gn_coef: f64) -> ContactOde {
        // Two r = 2 mm spheres of the built-in material: m* = m/2, R* = r/2, Y* = Y/(2(1 - nu^2)).
        let m = 4.0 / 3.0 * std::f64::consts::PI * 0.002f64.powi(3) * 2500.0;
        ContactOde { m_eff: 0.5 * m, r_eff: 0.001, y_eff: 5e6 / (2.0 * (1.0 - 0.45 * 0.45)), gn_coef, push: 0.0, limit_force: false }
    }

    #[test]
    fn elastic_impact_is_hertz_theory() {
        let o = ode(0.0);
        let v = 1.0;
        let x = o.solve(v, 1e-12);
        let tc = dem_step_monitor::dem::contact::hertz::contact_time(o.m_eff, o.r_eff, o.y_eff, v);
        let dmax = dem_step_monitor::dem::contact::hertz::max_overlap(o.m_eff, o.r_eff, o.y_eff, v);
        assert!((x.duration / tc - 1.0).abs() < 1e-9, "duration {} vs {}", x.duration, tc);
        assert!((x.max_overlap / dmax - 1.0).abs() < 1e-9, "overlap {} vs {}", x.max_overlap, dmax);
        assert!((x.rebound_speed / v - 1.0).abs() < 1e-9, "rebound {}", x.rebound_speed);
    }

    #[test]
    fn damped_impact_restitution_is_e_and_converged() {
        for e in [0.9f64, 0.5] {
            let le = e.ln();
            let beta = le / (le * le + std::f64::consts::PI.powi(2)).sqrt();
            let o = ode(0.0);
            let gn = -2.0 * dem_step_monitor::dem::material::SQRT_5_6 * beta * (2.0 * o.y_eff).sqrt();
            let o = ContactOde { gn_coef: gn, ..o };
            let a = o.solve(1.0, 1e-11);
            let b = o.solve(1.0, 1e-13);
            // LIGGGHTS' damping gives restitution e exactly when the force may pull.
            assert!((a.rebound_speed - e).abs() < 1e-8, "e = {e}: rebound {}", a.rebound_speed);
            assert!((a.duration / b.duration - 1.0).abs() < 1e-10);
            assert!((a.max_overlap / b.max_overlap - 1.0).abs() < 1e-10);
        }
    }
}
