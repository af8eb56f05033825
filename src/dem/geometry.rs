//! The simulation box: its bounds, which axes are periodic, and the minimum image.

use crate::math::Vec3;

/// The box the bins cover, and which axes are periodic.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geometry {
    pub lo: Vec3,
    pub hi: Vec3,
    pub periodic: [bool; 3],
}

impl Geometry {
    pub fn length(&self) -> Vec3 {
        self.hi - self.lo
    }

    /// Minimum-image displacement on periodic axes (valid while |d| < L, which holds between builds).
    #[inline(always)]
    pub fn min_image(&self, d: &mut Vec3, len: &Vec3) {
        for a in 0..3 {
            if self.periodic[a] {
                let half = 0.5 * len[a];
                if d[a] > half {
                    d[a] -= len[a];
                } else if d[a] < -half {
                    d[a] += len[a];
                }
            }
        }
    }

    /// Map positions on periodic axes back into [lo, hi).
    pub fn wrap(&self, x: &mut [Vec3]) {
        let len = self.length();
        for p in x.iter_mut() {
            for a in 0..3 {
                if self.periodic[a] {
                    let mut v = p[a];
                    if v < self.lo[a] || v >= self.hi[a] {
                        v = self.lo[a] + (v - self.lo[a]).rem_euclid(len[a]);
                        if v >= self.hi[a] {
                            v = self.lo[a];
                        }
                        p[a] = v;
                    }
                }
            }
        }
    }
}
