//! Materials and the per-pair contact constants (effective moduli, damping, friction), as LIGGGHTS
//! `pair gran` derives them from the per-type properties and the `peratomtypepair` matrices.

use crate::dem::scene::MaterialSpec;

/// sqrt(5/6), the factor in LIGGGHTS' Hertz damping.
pub const SQRT_5_6: f64 = 0.912_870_929_175_276_9;

/// Constants for one material pair (a, b).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PairProps {
    /// Y*: 1/Y* = (1 - nu_a^2)/Y_a + (1 - nu_b^2)/Y_b.
    pub y_eff: f64,
    /// G*: 1/G* = 2 (2 - nu_a)(1 + nu_a)/Y_a + 2 (2 - nu_b)(1 + nu_b)/Y_b.
    pub g_eff: f64,
    /// beta = ln e / sqrt(ln^2 e + pi^2) (<= 0).
    pub beta: f64,
    /// ln e.
    pub log_e: f64,
    /// Coulomb friction coefficient.
    pub mu: f64,
    /// Hertz: gamma_n = gn_coef * sqrt(m* sqrt(R* delta)), gn_coef = -2 sqrt(5/6) beta sqrt(2 Y*).
    pub gn_coef: f64,
    /// Hertz: gamma_t = gt_coef * sqrt(m* sqrt(R* delta)), gt_coef = -2 sqrt(5/6) beta sqrt(8 G*).
    pub gt_coef: f64,
}

impl PairProps {
    pub fn new(a: &MaterialSpec, b: &MaterialSpec, restitution: f64, friction: f64) -> PairProps {
        let y_eff = 1.0
            / ((1.0 - a.poisson_ratio * a.poisson_ratio) / a.youngs_modulus + (1.0 - b.poisson_ratio * b.poisson_ratio) / b.youngs_modulus);
        let g_eff = 1.0
            / (2.0 * (2.0 - a.poisson_ratio) * (1.0 + a.poisson_ratio) / a.youngs_modulus
                + 2.0 * (2.0 - b.poisson_ratio) * (1.0 + b.poisson_ratio) / b.youngs_modulus);
        let log_e = restitution.ln();
        let beta = log_e / (log_e * log_e + std::f64::consts::PI * std::f64::consts::PI).sqrt();
        PairProps {
            y_eff,
            g_eff,
            beta,
            log_e,
            mu: friction,
            gn_coef: -2.0 * SQRT_5_6 * beta * (2.0 * y_eff).sqrt(),
            gt_coef: -2.0 * SQRT_5_6 * beta * (8.0 * g_eff).sqrt(),
        }
    }
}

/// All materials and the n x n pair table (row-major).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MaterialTable {
    pub materials: Vec<MaterialSpec>,
    pub pairs: Vec<PairProps>,
}

impl MaterialTable {
    pub fn new(materials: &[MaterialSpec], restitution: &[Vec<f64>], friction: &[Vec<f64>]) -> MaterialTable {
        let n = materials.len();
        let mut pairs = Vec::with_capacity(n * n);
        for a in 0..n {
            for b in 0..n {
                pairs.push(PairProps::new(&materials[a], &materials[b], restitution[a][b], friction[a][b]));
            }
        }
        MaterialTable { materials: materials.to_vec(), pairs }
    }

    pub fn len(&self) -> usize {
        self.materials.len()
    }

    pub fn is_empty(&self) -> bool {
        self.materials.is_empty()
    }

    #[inline(always)]
    pub fn pair(&self, a: u32, b: u32) -> &PairProps {
        &self.pairs[a as usize * self.materials.len() + b as usize]
    }
}

impl std::ops::Index<usize> for MaterialTable {
    type Output = MaterialSpec;
    fn index(&self, i: usize) -> &MaterialSpec {
        &self.materials[i]
    }
}
