//! The contact of `resolve` written out on plain components for the force kernel: the same
//! operations in the same order (so the same bits), with the per-pair constants of the normal law
//! hoisted out of the contact loop (`LawConsts`) and no intermediate structs. `resolve` stays the
//! readable reference; `tests` below check that both give identical bits.

use super::{hooke, NormalLaw};
use crate::dem::material::PairProps;

pub type V = [f64; 3];

#[inline(always)]
pub fn sub(a: V, b: V) -> V {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline(always)]
pub fn add(a: V, b: V) -> V {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline(always)]
pub fn scale(a: V, s: f64) -> V {
    [a[0] * s, a[1] * s, a[2] * s]
}
/// (a0 b0 + a1 b1) + a2 b2, as nalgebra's `dot` for 3-vectors.
#[inline(always)]
pub fn dot(a: V, b: V) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// As nalgebra's `cross`.
#[inline(always)]
pub fn cross(a: V, b: V) -> V {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// Constants of one material pair for the contact loop.
#[derive(Clone, Copy, Debug)]
pub struct LawConsts {
    /// Hertz: kn = kn_coef sqrt(R* delta), kn_coef = 4/3 Y*.
    pub kn_coef: f64,
    /// Hertz: kt = kt_coef sqrt(R* delta), kt_coef = 8 G*.
    pub kt_coef: f64,
    pub gn_coef: f64,
    pub gt_coef: f64,
    pub mu: f64,
}

impl LawConsts {
    #[inline(always)]
    pub fn new(p: &PairProps) -> LawConsts {
        LawConsts { kn_coef: 4.0 / 3.0 * p.y_eff, kt_coef: 8.0 * p.g_eff, gn_coef: p.gn_coef, gt_coef: p.gt_coef, mu: p.mu }
    }
}

/// The kinematics of one contact on components (see `Kinematics`).
#[derive(Clone, Copy, Debug)]
pub struct Kin {
    pub en: V,
    pub deltan: f64,
    pub vr: V,
    pub omega_i: V,
    pub omega_j: V,
    pub cri: f64,
    pub crj: f64,
    pub r_eff: f64,
    pub m_eff: f64,
}

/// Force on i and the torque factor: torque_i = tor * (-cri), torque_j = tor * (-crj).
#[derive(Clone, Copy, Debug)]
pub struct Out {
    pub force: V,
    /// en x ft (zero without tangential forces).
    pub tor: V,
    pub fn_: f64,
}

/// One contact (`HERTZ`: the Hertz law, else the law in `law`); updates `shear` if `T`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn contact<const T: bool, const HERTZ: bool>(
    law: NormalLaw,
    limit: bool,
    k: &Kin,
    c: &LawConsts,
    p: &PairProps,
    shear: &mut V,
    dt: f64,
) -> Out {
    let vn = dot(k.vr, k.en);
    let (fn_, kt, gammat) = if HERTZ {
        let sqrtval = (k.r_eff * k.deltan).sqrt();
        let kn = c.kn_coef * sqrtval;
        let kt = c.kt_coef * sqrtval;
        let root = (k.m_eff * sqrtval).sqrt();
        let gamman = c.gn_coef * root;
        let gammat = c.gt_coef * root;
        let mut fn_ = kn * k.deltan - gamman * vn;
        if limit && fn_ < 0.0 {
            fn_ = 0.0;
        }
        (fn_, kt, gammat)
    } else {
        let cv = match law {
            NormalLaw::Hooke { characteristic_velocity } => characteristic_velocity,
            NormalLaw::Hertz => unreachable!("the Hertz law takes the HERTZ path"),
        };
        let n = hooke::normal(k.deltan, vn, k.r_eff, k.m_eff, p, cv, limit);
        (n.fn_, n.kt, n.gammat)
    };
    let mut force = scale(k.en, fn_);
    let mut tor = [0.0; 3];
    if T {
        let vt = sub(k.vr, scale(k.en, vn));
        let wr = add(scale(k.omega_i, k.cri), scale(k.omega_j, k.crj));
        let vtr = add(vt, cross(k.en, wr));
        // tangential::history on components.
        let mut s = add(*shear, scale(vtr, dt));
        let rsht = dot(s, k.en);
        s = sub(s, scale(k.en, rsht));
        let shrmag = dot(s, s).sqrt();
        let mut ft = scale(s, -kt);
        let ft_shear = kt * shrmag;
        let ft_friction = c.mu * fn_.abs();
        if ft_shear > ft_friction {
            if shrmag != 0.0 {
                ft = scale(ft, ft_friction / ft_shear);
                s = scale(ft, -1.0 / kt);
            } else {
                ft = [0.0; 3];
            }
        } else {
            ft = sub(ft, scale(vtr, gammat));
        }
        *shear = s;
        force = add(force, ft);
        tor = cross(k.en, ft);
    }
    Out { force, tor, fn_ }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::contact::{resolve, Kinematics};
    use crate::dem::material::PairProps;
    use crate::dem::scene::MaterialSpec;
    use crate::math::Vec3;

    fn v(a: V) -> Vec3 {
        Vec3::new(a[0], a[1], a[2])
    }

    /// Bit-identical to `resolve` over sticking, sliding, pulling, clamped and zero-shear cases.
    #[test]
    fn same_bits_as_resolve() {
        let a = MaterialSpec { youngs_modulus: 5e6, poisson_ratio: 0.45, density: 2500.0 };
        let b = MaterialSpec { youngs_modulus: 2e7, poisson_ratio: 0.3, density: 1500.0 };
        let props = [PairProps::new(&a, &b, 0.5, 0.5), PairProps::new(&a, &a, 0.9, 0.0), PairProps::new(&b, &b, 0.3, 2.0)];
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut cases = 0;
        for law in [NormalLaw::Hertz, NormalLaw::Hooke { characteristic_velocity: 0.7 }] {
            for p in &props {
                for limit in [false, true] {
                    for _ in 0..300 {
                        let en0 = [rnd(), rnd(), rnd()];
                        let en = scale(en0, 1.0 / dot(en0, en0).sqrt());
                        let k = Kin {
                            en,
                            deltan: 1e-5 * (1.0 + rnd()),
                            vr: [rnd(), rnd(), rnd()],
                            omega_i: [50.0 * rnd(), 50.0 * rnd(), 50.0 * rnd()],
                            omega_j: [50.0 * rnd(), 50.0 * rnd(), 50.0 * rnd()],
                            cri: 0.002,
                            crj: 0.0015,
                            r_eff: 0.001,
                            m_eff: 3e-5,
                        };
                        let shear0 = if rnd() > 0.8 { [0.0; 3] } else { [1e-5 * rnd(), 1e-5 * rnd(), 1e-5 * rnd()] };
                        let kin = Kinematics {
                            en: v(k.en),
                            deltan: k.deltan,
                            vr: v(k.vr),
                            omega_i: v(k.omega_i),
                            omega_j: v(k.omega_j),
                            cri: k.cri,
                            crj: k.crj,
                            r_eff: k.r_eff,
                            m_eff: k.m_eff,
                        };
                        let mut s_ref = v(shear0);
                        let r = resolve::<true>(law, limit, &kin, p, &mut s_ref, 1e-5);
                        let mut s = shear0;
                        let c = LawConsts::new(p);
                        let o = match law {
                            NormalLaw::Hertz => contact::<true, true>(law, limit, &k, &c, p, &mut s, 1e-5),
                            _ => contact::<true, false>(law, limit, &k, &c, p, &mut s, 1e-5),
                        };
                        assert_eq!(v(o.force), r.force);
                        assert_eq!(v(scale(o.tor, -k.cri)), r.torque_i);
                        assert_eq!(v(scale(o.tor, -k.crj)), r.torque_j);
                        assert_eq!(v(s), s_ref);
                        assert_eq!(o.fn_.to_bits(), r.fn_.to_bits());
                        cases += 1;
                    }
                }
            }
        }
        assert_eq!(cases, 3600);
    }
}
