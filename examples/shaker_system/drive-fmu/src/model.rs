//! The drive: an electrodynamic (voice-coil) shaker whose armature carries the bed's floor, and a
//! PI controller that holds the armature's vibration amplitude.
//!
//! Armature (mass m on a suspension of stiffness k and damping c, x measured from its unloaded
//! rest position, so that its own weight is balanced by the suspension preload):
//!
//!   m x'' = Bl i - k x - c x' - F_load
//!
//! Coil: i = (V - Bl x') / R (the inductance is left out: at the drive frequency its reactance is
//! far below R). Amplifier: V = U sin(2 pi f t), U in [0, U_max]. Amplitude estimate by synchronous
//! demodulation: 2 x sin(2 pi f t) and 2 x cos(2 pi f t) each pass two cascaded first-order
//! low-pass filters of time constant tau (I1' = (2 x sin - I1) / tau, I' = (I1 - I) / tau, the same
//! for Q), A = sqrt(I^2 + Q^2); the second stage keeps the ripple at twice the drive frequency small
//! (1 / (1 + (4 pi f tau)^2) of A). Controller: U = kp e + ki z with e = A_ref(t) - A, z' = e (held while U is
//! saturated in the direction of e), A_ref rising linearly from 0 to `amplitude_ref` over `ramp_time`.
//!
//! Each communication step is integrated with the classical Runge-Kutta method in the smallest
//! number of equal sub-steps not longer than `dt_max`, the load force held constant over the step.

use std::f64::consts::PI;

/// Parameters, in SI units.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    pub mass: f64,
    pub stiffness: f64,
    pub damping: f64,
    pub force_constant: f64,
    pub resistance: f64,
    pub frequency: f64,
    pub amplitude_ref: f64,
    pub ramp_time: f64,
    pub kp: f64,
    pub ki: f64,
    pub tau_amplitude: f64,
    pub voltage_max: f64,
    pub dt_max: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            mass: 0.03,
            stiffness: 500.0,
            damping: 0.4,
            force_constant: 3.0,
            resistance: 3.5,
            frequency: 15.0,
            amplitude_ref: 0.002,
            ramp_time: 0.2,
            kp: 200.0,
            ki: 4000.0,
            tau_amplitude: 0.03,
            voltage_max: 5.0,
            dt_max: 1e-5,
        }
    }
}

impl Params {
    /// The first parameter with an unusable value, as a message naming it.
    pub fn check(&self) -> Result<(), String> {
        let positive = [
            ("mass", self.mass),
            ("force_constant", self.force_constant),
            ("resistance", self.resistance),
            ("tau_amplitude", self.tau_amplitude),
            ("dt_max", self.dt_max),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("parameter {name} = {v} must be finite and > 0"));
            }
        }
        let non_negative = [
            ("stiffness", self.stiffness),
            ("damping", self.damping),
            ("frequency", self.frequency),
            ("amplitude_ref", self.amplitude_ref),
            ("ramp_time", self.ramp_time),
            ("kp", self.kp),
            ("ki", self.ki),
            ("voltage_max", self.voltage_max),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("parameter {name} = {v} must be finite and >= 0"));
            }
        }
        Ok(())
    }
}

/// State: armature position and velocity, the demodulated components after the first (i1, q1) and
/// the second (i, q) filter stage, the controller's integral.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct State {
    pub x: f64,
    pub v: f64,
    pub i1: f64,
    pub q1: f64,
    pub i: f64,
    pub q: f64,
    pub z: f64,
}

impl State {
    fn axpy(&self, k: f64, d: &State) -> State {
        State {
            x: self.x + k * d.x,
            v: self.v + k * d.v,
            i1: self.i1 + k * d.i1,
            q1: self.q1 + k * d.q1,
            i: self.i + k * d.i,
            q: self.q + k * d.q,
            z: self.z + k * d.z,
        }
    }

    fn values(&self) -> [f64; 7] {
        [self.x, self.v, self.i1, self.q1, self.i, self.q, self.z]
    }
}

/// Everything the FMU reports at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outputs {
    pub position: f64,
    pub velocity: f64,
    pub acceleration: f64,
    pub current: f64,
    pub voltage: f64,
    pub coil_force: f64,
    pub amplitude: f64,
    pub amplitude_ref: f64,
    pub voltage_amplitude: f64,
}

/// Relative tolerance of the sub-step rule, absorbing rounding noise in the master's step size.
const STEP_TOLERANCE: f64 = 1e-12;
/// Most sub-steps in one communication step.
pub const MAX_SUBSTEPS: u64 = 100_000_000;

/// Smallest n with h / n <= dt_max (1 + tolerance), or None if that is not a usable count.
pub fn substeps(h: f64, dt_max: f64) -> Option<u64> {
    if !(h.is_finite() && h > 0.0 && dt_max.is_finite() && dt_max > 0.0) {
        return None;
    }
    let n = (h / (dt_max * (1.0 + STEP_TOLERANCE))).ceil().max(1.0);
    if n > MAX_SUBSTEPS as f64 {
        return None;
    }
    Some(n as u64)
}

pub struct Drive {
    pub p: Params,
    pub s: State,
}

impl Drive {
    pub fn new(p: Params) -> Self {
        Drive { p, s: State::default() }
    }

    fn omega(&self) -> f64 {
        2.0 * PI * self.p.frequency
    }

    fn reference(&self, t: f64) -> f64 {
        if self.p.ramp_time > 0.0 && t < self.p.ramp_time {
            self.p.amplitude_ref * (t / self.p.ramp_time).max(0.0)
        } else {
            self.p.amplitude_ref
        }
    }

    /// Controller output before and after saturation, and the amplitude error.
    fn control(&self, t: f64, s: &State) -> (f64, f64, f64) {
        let e = self.reference(t) - s.i.hypot(s.q);
        let raw = self.p.kp * e + self.p.ki * s.z;
        (raw, raw.clamp(0.0, self.p.voltage_max), e)
    }

    /// Time derivative of the state, and the outputs, at time t under the load force f.
    fn eval(&self, t: f64, s: &State, f: f64) -> (State, Outputs) {
        let p = &self.p;
        let (sin, cos) = (self.omega() * t).sin_cos();
        let (raw, u, e) = self.control(t, s);
        let voltage = u * sin;
        let current = (voltage - p.force_constant * s.v) / p.resistance;
        let coil_force = p.force_constant * current;
        let acceleration = (coil_force - p.stiffness * s.x - p.damping * s.v - f) / p.mass;
        let windup = (raw >= p.voltage_max && e > 0.0) || (raw <= 0.0 && e < 0.0);
        let d = State {
            x: s.v,
            v: acceleration,
            i1: (2.0 * s.x * sin - s.i1) / p.tau_amplitude,
            q1: (2.0 * s.x * cos - s.q1) / p.tau_amplitude,
            i: (s.i1 - s.i) / p.tau_amplitude,
            q: (s.q1 - s.q) / p.tau_amplitude,
            z: if windup { 0.0 } else { e },
        };
        let out = Outputs {
            position: s.x,
            velocity: s.v,
            acceleration,
            current,
            voltage,
            coil_force,
            amplitude: s.i.hypot(s.q),
            amplitude_ref: self.reference(t),
            voltage_amplitude: u,
        };
        (d, out)
    }

    pub fn outputs(&self, t: f64, f: f64) -> Outputs {
        self.eval(t, &self.s, f).1
    }

    /// Advances from t0 by h under the constant load force f; false if h cannot be divided into
    /// sub-steps or the state is no longer finite (then the state is left as it was).
    pub fn step(&mut self, t0: f64, h: f64, f: f64) -> Result<(), String> {
        let n = substeps(h, self.p.dt_max)
            .ok_or_else(|| format!("step size {h} s cannot be split into sub-steps of at most dt_max = {} s", self.p.dt_max))?;
        let dt = h / n as f64;
        let mut s = self.s;
        for j in 0..n {
            let t = t0 + j as f64 * dt;
            let (k1, _) = self.eval(t, &s, f);
            let (k2, _) = self.eval(t + 0.5 * dt, &s.axpy(0.5 * dt, &k1), f);
            let (k3, _) = self.eval(t + 0.5 * dt, &s.axpy(0.5 * dt, &k2), f);
            let (k4, _) = self.eval(t + dt, &s.axpy(dt, &k3), f);
            let w = dt / 6.0;
            s = s.axpy(w, &k1).axpy(2.0 * w, &k2).axpy(2.0 * w, &k3).axpy(w, &k4);
        }
        if !s.values().iter().all(|v| v.is_finite()) {
            return Err(format!("the state became non-finite in the step from t = {t0} s (load force {f} N)"));
        }
        self.s = s;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Steady state of the armature without a load, against the closed-form amplitude of the
    /// driven oscillator, and the controller reaching the reference.
    #[test]
    fn controller_holds_the_amplitude_of_the_unloaded_armature() {
        let mut d = Drive::new(Params::default());
        let h = 1e-4;
        let mut t = 0.0;
        let mut peak: f64 = 0.0;
        let (mut u_sum, mut u_n) = (0.0, 0.0);
        for k in 0..20_000 {
            d.step(t, h, 0.0).unwrap();
            t = (k + 1) as f64 * h;
            if t > 1.8 {
                peak = peak.max(d.s.x.abs());
                u_sum += d.outputs(t, 0.0).voltage_amplitude;
                u_n += 1.0;
            }
        }
        assert!((peak - 0.002).abs() < 0.05 * 0.002, "peak {peak}");
        let p = &d.p;
        let w = 2.0 * PI * p.frequency;
        // The controller output carries a small ripple from the demodulator: its mean drives the armature.
        let u = u_sum / u_n;
        let c = p.damping + p.force_constant * p.force_constant / p.resistance;
        let x = (p.force_constant / p.resistance) * u / ((p.stiffness - p.mass * w * w).hypot(w * c));
        assert!((x - peak).abs() < 0.05 * peak, "closed form {x}, simulated {peak}");
    }

    #[test]
    fn a_static_load_sags_the_armature_by_f_over_k() {
        let p = Params { amplitude_ref: 0.0, ..Params::default() };
        let mut d = Drive::new(p);
        for k in 0..10_000 {
            d.step(k as f64 * 1e-4, 1e-4, 0.5).unwrap();
        }
        assert!((d.s.x + 0.5 / 500.0).abs() < 1e-9, "{}", d.s.x);
    }

    #[test]
    fn substeps_absorb_rounding_noise() {
        assert_eq!(substeps(1e-4, 1e-5), Some(10));
        assert_eq!(substeps(1.0000000000000026e-4, 1e-5), Some(10));
        assert_eq!(substeps(1e-4 * (1.0 + 1e-9), 1e-5), Some(11));
        assert_eq!(substeps(0.0, 1e-5), None);
        assert_eq!(substeps(1.0, 1e-300), None);
    }
}
