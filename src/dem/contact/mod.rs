//! Contact force laws, one small file each, over plain data. `resolve` combines them for one contact:
//! the same code serves particle-particle and particle-wall contacts.

pub mod fast;
pub mod hertz;
pub mod hooke;
pub mod lanes;
pub mod tangential;

use crate::dem::material::PairProps;
use crate::math::Vec3;

/// Normal force magnitude and the tangential spring and damping constants of one contact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Normal {
    /// Normal force (positive = repulsive); may be negative (pulling) unless limited.
    pub fn_: f64,
    pub kt: f64,
    pub gammat: f64,
}

/// Which normal law, resolved at initialization.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum NormalLaw {
    Hertz,
    Hooke { characteristic_velocity: f64 },
}

/// The kinematics of one contact. `en` is the unit normal pointing from j to i (for a wall: the wall
/// normal), `deltan` the overlap, `vr` = v_i - v_j, `cri`/`crj` the contact radii r - deltan/2.
#[derive(Clone, Copy, Debug)]
pub struct Kinematics {
    pub en: Vec3,
    pub deltan: f64,
    pub vr: Vec3,
    pub omega_i: Vec3,
    pub omega_j: Vec3,
    pub cri: f64,
    pub crj: f64,
    pub r_eff: f64,
    pub m_eff: f64,
}

/// Force on i (j gets the opposite) and torques on i and j; `fn_` for wall-force bookkeeping.
#[derive(Clone, Copy, Debug)]
pub struct ContactForce {
    pub force: Vec3,
    pub torque_i: Vec3,
    pub torque_j: Vec3,
    pub fn_: f64,
}

/// Evaluate one contact: the normal law, then (if `TANGENTIAL`) the tangential history law, which
/// updates `shear` in place.
#[inline(always)]
pub fn resolve<const TANGENTIAL: bool>(
    law: NormalLaw,
    limit_force: bool,
    k: &Kinematics,
    p: &PairProps,
    shear: &mut Vec3,
    dt: f64,
) -> ContactForce {
    let vn = k.vr.dot(&k.en);
    let normal = match law {
        NormalLaw::Hertz => hertz::normal(k.deltan, vn, k.r_eff, k.m_eff, p, limit_force),
        NormalLaw::Hooke { characteristic_velocity } => {
            hooke::normal(k.deltan, vn, k.r_eff, k.m_eff, p, characteristic_velocity, limit_force)
        }
    };
    let mut force = k.en * normal.fn_;
    let mut torque_i = Vec3::zeros();
    let mut torque_j = Vec3::zeros();
    if TANGENTIAL {
        let vt = k.vr - k.en * vn;
        let wr = k.omega_i * k.cri + k.omega_j * k.crj;
        let vtr = vt + k.en.cross(&wr);
        let ft = tangential::history(shear, &vtr, &k.en, dt, normal.kt, normal.gammat, p.mu, normal.fn_);
        force += ft;
        let tor = k.en.cross(&ft);
        torque_i = tor * (-k.cri);
        torque_j = tor * (-k.crj);
    }
    ContactForce { force, torque_i, torque_j, fn_: normal.fn_ }
}
