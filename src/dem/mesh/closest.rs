//! The point of a triangle nearest to a point, and which feature of the triangle it lies on (the
//! face, an edge or a vertex), by the Voronoi regions of the triangle (Ericson, Real-Time Collision
//! Detection, 5.1.5).

use crate::math::Vec3;

/// Where on a triangle (a, b, c) the nearest point lies. Edge k joins vertex k and vertex k + 1
/// (mod 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    Face,
    Edge(u8),
    Vertex(u8),
}

/// The nearest point of triangle (a, b, c) to `p`, and its feature. For the face, the point is not
/// returned: the caller projects along the triangle's normal, which is exact on planes.
#[inline]
pub fn closest(p: &Vec3, a: &Vec3, b: &Vec3, c: &Vec3) -> (Vec3, Feature) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (*a, Feature::Vertex(0));
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (*b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, Feature::Edge(0));
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (*c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, Feature::Edge(1));
    }
    let denom = 1.0 / (va + vb + vc);
    (a + ab * (vb * denom) + ac * (vc * denom), Feature::Face)
}

/// Squared distance from `p` to the triangle (for the neighbour search).
#[inline]
pub fn distance_sq(p: &Vec3, a: &Vec3, b: &Vec3, c: &Vec3) -> f64 {
    (p - closest(p, a, b, c).0).norm_squared()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::v3;

    #[test]
    fn every_region_of_a_triangle() {
        let (a, b, c) = (v3(0.0, 0.0, 0.0), v3(1.0, 0.0, 0.0), v3(0.0, 1.0, 0.0));
        let cases = [
            (v3(0.2, 0.2, 1.0), v3(0.2, 0.2, 0.0), Feature::Face),
            (v3(-1.0, -1.0, 1.0), a, Feature::Vertex(0)),
            (v3(2.0, -0.5, 0.0), b, Feature::Vertex(1)),
            (v3(-0.5, 2.0, 0.0), c, Feature::Vertex(2)),
            (v3(0.5, -1.0, 0.3), v3(0.5, 0.0, 0.0), Feature::Edge(0)),
            (v3(1.0, 1.0, -0.2), v3(0.5, 0.5, 0.0), Feature::Edge(1)),
            (v3(-1.0, 0.5, 0.0), v3(0.0, 0.5, 0.0), Feature::Edge(2)),
        ];
        for (p, q, f) in cases {
            let (got, feature) = closest(&p, &a, &b, &c);
            assert_eq!(feature, f, "{p:?}");
            assert!((got - q).norm() < 1e-15, "{p:?}: {got:?} != {q:?}");
        }
    }
}
