//! The one math alias module: every vector in the crate is a nalgebra `Vector3<f64>`.

pub type Vec3 = nalgebra::Vector3<f64>;

#[inline(always)]
pub fn v3(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z)
}

#[inline(always)]
pub fn from_array(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// True when all three components are finite.
#[inline(always)]
pub fn is_finite(v: &Vec3) -> bool {
    v.x.is_finite() && v.y.is_finite() && v.z.is_finite()
}
