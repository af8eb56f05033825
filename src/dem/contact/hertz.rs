//! Hertz normal contact with LIGGGHTS' restitution-derived viscous damping (`model hertz`):
//! kn = 4/3 Y* sqrt(R* d), Sn = 2 Y* sqrt(R* d), St = 8 G* sqrt(R* d),
//! gamma_n = -2 sqrt(5/6) beta sqrt(Sn m*), gamma_t = -2 sqrt(5/6) beta sqrt(St m*),
//! Fn = kn d - gamma_n vn (vn < 0 when approaching).

use super::Normal;
use crate::dem::material::PairProps;

#[inline(always)]
pub fn normal(deltan: f64, vn: f64, r_eff: f64, m_eff: f64, p: &PairProps, limit_force: bool) -> Normal {
    let sqrtval = (r_eff * deltan).sqrt();
    let kn = 4.0 / 3.0 * p.y_eff * sqrtval;
    let kt = 8.0 * p.g_eff * sqrtval;
    // sqrt(Sn m*) = sqrt(2 Y*) sqrt(m* sqrtval), and likewise for St: one square root for both.
    let root = (m_eff * sqrtval).sqrt();
    let gamman = p.gn_coef * root;
    let gammat = p.gt_coef * root;
    let mut fn_ = kn * deltan - gamman * vn;
    if limit_force && fn_ < 0.0 {
        fn_ = 0.0;
    }
    Normal { fn_, kt, gammat }
}

/// Hertz theory for an elastic normal impact at relative speed v: maximum overlap
/// (15 m* v^2 / (16 Y* sqrt(R*)))^(2/5).
pub fn max_overlap(m_eff: f64, r_eff: f64, y_eff: f64, v: f64) -> f64 {
    (15.0 * m_eff * v * v / (16.0 * y_eff * r_eff.sqrt())).powf(0.4)
}

/// Hertz theory: contact duration 2.868 (m*^2 / (R* Y*^2 v))^(1/5) (constant 2.86827 to 6 digits).
pub fn contact_time(m_eff: f64, r_eff: f64, y_eff: f64, v: f64) -> f64 {
    HERTZ_TC_CONSTANT * (m_eff * m_eff / (r_eff * y_eff * y_eff * v)).powf(0.2)
}

/// t_c = 2 (2/5) B(2/5, 1/2) delta_max / v = C (m*^2 / (R* Y*^2 v))^(1/5) with
/// C = 2 (2/5) B(2/5, 1/2) (15/16)^(2/5) = 2.8682656991953315 (B the Beta function).
pub const HERTZ_TC_CONSTANT: f64 = 2.868_265_699_195_331_5;
