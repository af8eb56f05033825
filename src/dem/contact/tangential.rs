//! Mindlin tangential spring with contact history, tangential damping and a Coulomb cap, as LIGGGHTS
//! `tangential history`: the shear displacement integrates the relative tangential velocity at the
//! contact point, is projected back onto the tangent plane as the contact rotates, and is rescaled to
//! the Coulomb limit when sliding (damping applies only while sticking).

use crate::math::Vec3;

#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn history(shear: &mut Vec3, vtr: &Vec3, en: &Vec3, dt: f64, kt: f64, gammat: f64, mu: f64, fn_: f64) -> Vec3 {
    *shear += vtr * dt;
    let rsht = shear.dot(en);
    *shear -= en * rsht;
    let shrmag = shear.norm();
    let mut ft = *shear * (-kt);
    let ft_shear = kt * shrmag;
    let ft_friction = mu * fn_.abs();
    if ft_shear > ft_friction {
        if shrmag != 0.0 {
            ft *= ft_friction / ft_shear;
            *shear = ft * (-1.0 / kt);
        } else {
            ft = Vec3::zeros();
        }
    } else {
        ft -= vtr * gammat;
    }
    ft
}
