//! The Hertz pair loop evaluated directly with AVX2, four candidate pairs of a particle at a time:
//! the partners' positions, velocities and spins and the pairs' shear histories are loaded straight
//! into 4-lane vectors (no copy into a batch and back), the contact is evaluated on all four lanes
//! (non-touching lanes masked), and the results are added to the particles lane by lane in pair
//! order. Every lane runs exactly the operations of `evaluate` (the batched kernel) in the same
//! order, without fused multiply-adds, and the sums are formed in the same order as there, so the
//! results are the same bits (`tests` in `forces.rs` compare the kernels).

#![allow(unused_unsafe)]

use std::arch::x86_64::*;

use super::{add_to, get, sub_from, Ctx, PassStats, Worst};
use crate::dem::contact::fast::{self, LawConsts};

/// Lanes per vector.
const L: usize = 4;

/// Components 0, 1, 2 of the 3-vectors at `base + 3 idx[l]` (l = 0..4) as three 4-lane vectors.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn gather3(base: *const f64, idx: [usize; L]) -> [__m256d; 3] {
    let p = [base.add(3 * idx[0]), base.add(3 * idx[1]), base.add(3 * idx[2]), base.add(3 * idx[3])];
    let a0 = _mm_loadu_pd(p[0]);
    let a1 = _mm_loadu_pd(p[1]);
    let a2 = _mm_loadu_pd(p[2]);
    let a3 = _mm_loadu_pd(p[3]);
    let t02 = _mm256_insertf128_pd(_mm256_castpd128_pd256(a0), a2, 1); // x0 y0 x2 y2
    let t13 = _mm256_insertf128_pd(_mm256_castpd128_pd256(a1), a3, 1); // x1 y1 x3 y3
    let xs = _mm256_unpacklo_pd(t02, t13); // x0 x1 x2 x3
    let ys = _mm256_unpackhi_pd(t02, t13);
    let zs = _mm256_set_pd(*p[3].add(2), *p[2].add(2), *p[1].add(2), *p[0].add(2));
    [xs, ys, zs]
}

#[inline]
#[target_feature(enable = "avx2")]
unsafe fn store(v: __m256d) -> [f64; L] {
    let mut out = [0.0; L];
    _mm256_storeu_pd(out.as_mut_ptr(), v);
    out
}

/// Lane-wise `if m { a } else { b }`.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn select(m: __m256d, a: __m256d, b: __m256d) -> __m256d {
    _mm256_blendv_pd(b, a, m)
}

/// (a0 b0 + a1 b1) + a2 b2, as `fast::dot`.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn dot(a: &[__m256d; 3], b: &[__m256d; 3]) -> __m256d {
    _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(a[0], b[0]), _mm256_mul_pd(a[1], b[1])), _mm256_mul_pd(a[2], b[2]))
}

/// As `fast::cross`.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn cross(a: &[__m256d; 3], b: &[__m256d; 3]) -> [__m256d; 3] {
    [
        _mm256_sub_pd(_mm256_mul_pd(a[1], b[2]), _mm256_mul_pd(a[2], b[1])),
        _mm256_sub_pd(_mm256_mul_pd(a[2], b[0]), _mm256_mul_pd(a[0], b[2])),
        _mm256_sub_pd(_mm256_mul_pd(a[0], b[1]), _mm256_mul_pd(a[1], b[0])),
    ]
}

#[inline]
#[target_feature(enable = "avx2")]
unsafe fn scale(a: &[__m256d; 3], s: __m256d) -> [__m256d; 3] {
    [_mm256_mul_pd(a[0], s), _mm256_mul_pd(a[1], s), _mm256_mul_pd(a[2], s)]
}

#[inline]
#[target_feature(enable = "avx2")]
unsafe fn add3(a: &[__m256d; 3], b: &[__m256d; 3]) -> [__m256d; 3] {
    [_mm256_add_pd(a[0], b[0]), _mm256_add_pd(a[1], b[1]), _mm256_add_pd(a[2], b[2])]
}

#[inline]
#[target_feature(enable = "avx2")]
unsafe fn sub3(a: &[__m256d; 3], b: &[__m256d; 3]) -> [__m256d; 3] {
    [_mm256_sub_pd(a[0], b[0]), _mm256_sub_pd(a[1], b[1]), _mm256_sub_pd(a[2], b[2])]
}

/// Hertz contacts of particles a..b, four candidate pairs at a time. The same results, bit for
/// bit, as `batched` (and `pairs`).
///
/// # Safety
/// The processor supports AVX2; the caller owns the force, torque and shear entries the slab
/// writes (module docs of `forces`).
#[target_feature(enable = "avx2")]
pub(super) unsafe fn pairs<const T: bool, const P: bool, const M: bool, const D: bool>(c: &Ctx, a: usize, b: usize) -> PassStats {
    let mut n_contacts = 0usize;
    let mut worst = Worst::default();
    let mut worst_deltan = 0.0f64;
    let consts0 = LawConsts::new(c.mats.pair(0, 0));
    let xp = c.x.as_ptr() as *const f64;
    let vp = c.v.as_ptr() as *const f64;
    let op = c.omega.as_ptr() as *const f64;
    let sp = c.shear.0 as *const f64;
    let half = 0.5 * c.len;
    let (lenv, halfv) = ([c.len[0], c.len[1], c.len[2]].map(|l| _mm256_set1_pd(l)), [half[0], half[1], half[2]].map(|h| _mm256_set1_pd(h)));
    let neg_halfv = halfv.map(|h| _mm256_sub_pd(_mm256_setzero_pd(), h));
    let zero = _mm256_setzero_pd();
    let dtv = _mm256_set1_pd(c.dt);
    let point_five = _mm256_set1_pd(0.5);
    let one = _mm256_set1_pd(1.0);
    let minus_one = _mm256_set1_pd(-1.0);
    let sign = _mm256_set1_pd(-0.0);
    let lane_id = _mm256_set_pd(3.0, 2.0, 1.0, 0.0);
    let (r_eff0, m_eff0) = (_mm256_set1_pd(c.r_eff0), _mm256_set1_pd(c.m_eff0));
    let c0 = [consts0.kn_coef, consts0.kt_coef, consts0.gn_coef, consts0.gt_coef, consts0.mu].map(|q| _mm256_set1_pd(q));
    for i in a..b {
        let (k0, k1) = (get(c.start, i) as usize, get(c.start, i + 1) as usize);
        let xi = get(c.x, i);
        let vi = get(c.v, i);
        let oi = get(c.omega, i);
        let ri = get(c.radius, i);
        let xiv = [xi.x, xi.y, xi.z].map(|q| _mm256_set1_pd(q));
        let viv = [vi.x, vi.y, vi.z].map(|q| _mm256_set1_pd(q));
        let oiv = [oi.x, oi.y, oi.z].map(|q| _mm256_set1_pd(q));
        let riv = _mm256_set1_pd(ri);
        let miv = if D { _mm256_set1_pd(get(c.mass, i)) } else { zero };
        let mat_i = if M { get(c.material, i) } else { 0 };
        let mut fi = [0.0; 3];
        let mut ti = [0.0; 3];
        let mut k = k0;
        while k < k1 {
            let nl = (k1 - k).min(L);
            let mut js = [get(c.partner, k) as usize; L];
            let mut ks = [k; L];
            for l in 1..nl {
                js[l] = get(c.partner, k + l) as usize;
                ks[l] = k + l;
            }
            let xj = gather3(xp, js);
            let mut d = sub3(&xiv, &xj);
            if P {
                for q in 0..3 {
                    if c.geo.periodic[q] {
                        // As Geometry::min_image: d > L/2: d - L; else d < -L/2: d + L.
                        let up = _mm256_cmp_pd::<_CMP_GT_OQ>(d[q], halfv[q]);
                        let down = _mm256_cmp_pd::<_CMP_LT_OQ>(d[q], neg_halfv[q]);
                        let dq = select(up, _mm256_sub_pd(d[q], lenv[q]), d[q]);
                        d[q] = select(down, _mm256_add_pd(d[q], lenv[q]), dq);
                    }
                }
            }
            let rsq = dot(&d, &d);
            let rjv = if D {
                _mm256_set_pd(get(c.radius, js[3]), get(c.radius, js[2]), get(c.radius, js[1]), get(c.radius, js[0]))
            } else {
                riv
            };
            let radsum = _mm256_add_pd(riv, rjv);
            // Touching unless rsq >= radsum^2 (a NaN distance counts as touching, as in `pairs`).
            let valid = _mm256_cmp_pd::<_CMP_LT_OQ>(lane_id, _mm256_set1_pd(nl as f64));
            let touch = _mm256_and_pd(_mm256_cmp_pd::<_CMP_NGE_UQ>(rsq, _mm256_mul_pd(radsum, radsum)), valid);
            let bits = _mm256_movemask_pd(touch) as u32;
            if bits == 0 {
                if T {
                    for &kk in &ks[..nl] {
                        *c.shear.0.add(kk) = crate::math::Vec3::zeros();
                    }
                }
                k += nl;
                continue;
            }
            // The contact on every lane (batched kernel's `evaluate`).
            let r = _mm256_sqrt_pd(rsq);
            let deltan = _mm256_sub_pd(radsum, r);
            let (r_eff, m_eff) = if D {
                let mjv = _mm256_set_pd(get(c.mass, js[3]), get(c.mass, js[2]), get(c.mass, js[1]), get(c.mass, js[0]));
                (_mm256_div_pd(_mm256_mul_pd(riv, rjv), radsum), _mm256_div_pd(_mm256_mul_pd(miv, mjv), _mm256_add_pd(miv, mjv)))
            } else {
                (r_eff0, m_eff0)
            };
            let [kn_coef, kt_coef, gn_coef, gt_coef, mu] = if M {
                let mut q = [[0.0; L]; 5];
                for l in 0..L {
                    let cs = LawConsts::new(c.mats.pair(mat_i, get(c.material, js[l])));
                    q[0][l] = cs.kn_coef;
                    q[1][l] = cs.kt_coef;
                    q[2][l] = cs.gn_coef;
                    q[3][l] = cs.gt_coef;
                    q[4][l] = cs.mu;
                }
                q.map(|a| _mm256_loadu_pd(a.as_ptr()))
            } else {
                c0
            };
            let inv_r = _mm256_div_pd(one, r);
            let en = scale(&d, inv_r);
            let vj = gather3(vp, js);
            let vr = sub3(&viv, &vj);
            let vn = dot(&vr, &en);
            let sqrtval = _mm256_sqrt_pd(_mm256_mul_pd(r_eff, deltan));
            let kn = _mm256_mul_pd(kn_coef, sqrtval);
            let kt = _mm256_mul_pd(kt_coef, sqrtval);
            let root = _mm256_sqrt_pd(_mm256_mul_pd(m_eff, sqrtval));
            let gamman = _mm256_mul_pd(gn_coef, root);
            let gammat = _mm256_mul_pd(gt_coef, root);
            let fn_raw = _mm256_sub_pd(_mm256_mul_pd(kn, deltan), _mm256_mul_pd(gamman, vn));
            let fn_ = if c.limit { select(_mm256_cmp_pd::<_CMP_LT_OQ>(fn_raw, zero), zero, fn_raw) } else { fn_raw };
            let mut force = scale(&en, fn_);
            let cri = _mm256_sub_pd(riv, _mm256_mul_pd(point_five, deltan));
            let crj = if D { _mm256_sub_pd(rjv, _mm256_mul_pd(point_five, deltan)) } else { cri };
            let mut tor = [zero; 3];
            let mut s_new = [zero; 3];
            if T {
                let oj = gather3(op, js);
                let sh = gather3(sp, ks);
                let vt = sub3(&vr, &scale(&en, vn));
                let wr = add3(&scale(&oiv, cri), &scale(&oj, crj));
                let vtr = add3(&vt, &cross(&en, &wr));
                let mut s = add3(&sh, &scale(&vtr, dtv));
                let rsht = dot(&s, &en);
                s = sub3(&s, &scale(&en, rsht));
                let shrmag = _mm256_sqrt_pd(dot(&s, &s));
                let neg_kt = _mm256_xor_pd(kt, sign);
                let ft0 = scale(&s, neg_kt);
                let ft_shear = _mm256_mul_pd(kt, shrmag);
                let ft_friction = _mm256_mul_pd(mu, _mm256_andnot_pd(sign, fn_));
                let slide = _mm256_cmp_pd::<_CMP_GT_OQ>(ft_shear, ft_friction);
                let nonzero = _mm256_cmp_pd::<_CMP_NEQ_UQ>(shrmag, zero);
                let ft_slide = scale(&ft0, _mm256_div_pd(ft_friction, ft_shear));
                let s_slide = scale(&ft_slide, _mm256_div_pd(minus_one, kt));
                let ft_stick = sub3(&ft0, &scale(&vtr, gammat));
                let slide_nz = _mm256_and_pd(slide, nonzero);
                let mut ft = [zero; 3];
                for q in 0..3 {
                    ft[q] = select(slide, select(nonzero, ft_slide[q], zero), ft_stick[q]);
                    s_new[q] = select(slide_nz, s_slide[q], s[q]);
                }
                force = add3(&force, &ft);
                tor = cross(&en, &ft);
            }
            // Lane by lane in pair order (the order of the batched kernel's scatter).
            let fa = force.map(|q| store(q));
            let dn = store(deltan);
            let (ta, sa, cria, crja) = if T { (tor.map(|q| store(q)), s_new.map(|q| store(q)), store(cri), store(crj)) } else { ([[0.0; L]; 3], [[0.0; L]; 3], [0.0; L], [0.0; L]) };
            let rja = if D { store(rjv) } else { [0.0; L] };
            for l in 0..nl {
                let kk = ks[l];
                if bits & (1 << l) == 0 {
                    if T {
                        *c.shear.0.add(kk) = crate::math::Vec3::zeros();
                    }
                    continue;
                }
                let j = js[l];
                let f = [fa[0][l], fa[1][l], fa[2][l]];
                fi = fast::add(fi, f);
                sub_from(c.f.0.add(j), f);
                if T {
                    let t = [ta[0][l], ta[1][l], ta[2][l]];
                    add_to(c.torque.0.add(j), fast::scale(t, -crja[l]));
                    ti = fast::add(ti, fast::scale(t, -cria[l]));
                    *c.shear.0.add(kk) = crate::math::Vec3::new(sa[0][l], sa[1][l], sa[2][l]);
                }
                let deltan = dn[l];
                if D {
                    let ratio = deltan / ri.min(rja[l]);
                    if ratio > worst.ratio {
                        worst = Worst { ratio, i: i as u32, j: j as u32, deltan };
                    }
                } else if deltan > worst_deltan {
                    worst_deltan = deltan;
                    worst = Worst { ratio: 0.0, i: i as u32, j: j as u32, deltan };
                }
                n_contacts += 1;
            }
            k += nl;
        }
        add_to(c.f.0.add(i), fi);
        if T {
            add_to(c.torque.0.add(i), ti);
        }
    }
    if !D && worst_deltan > 0.0 {
        worst.ratio = worst_deltan / c.radius[worst.i as usize];
    }
    PassStats { n_contacts, worst, wall_force: 0.0 }
}
