//! Linear spring-dashpot as LIGGGHTS `model hooke`: constant stiffness chosen so that a contact at the
//! characteristic velocity V has the Hertzian overlap,
//! kn = 16/15 sqrt(R*) Y* (15 m* V^2 / (16 sqrt(R*) Y*))^(1/5), kt = kn,
//! gamma_n = sqrt(4 m* kn ln^2 e / (ln^2 e + pi^2)), gamma_t = gamma_n.

use super::Normal;
use crate::dem::material::PairProps;

#[inline(always)]
pub fn normal(deltan: f64, vn: f64, r_eff: f64, m_eff: f64, p: &PairProps, characteristic_velocity: f64, limit_force: bool) -> Normal {
    let sqrt_r = r_eff.sqrt();
    let v = characteristic_velocity;
    let kn = 16.0 / 15.0 * sqrt_r * p.y_eff * (15.0 * m_eff * v * v / (16.0 * sqrt_r * p.y_eff)).powf(0.2);
    let l2 = p.log_e * p.log_e;
    let gamman = (4.0 * m_eff * kn * l2 / (l2 + std::f64::consts::PI * std::f64::consts::PI)).sqrt();
    let mut fn_ = kn * deltan - gamman * vn;
    if limit_force && fn_ < 0.0 {
        fn_ = 0.0;
    }
    Normal { fn_, kt: kn, gammat: gamman }
}
