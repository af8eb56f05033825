//! Reading an STL file (ASCII or binary, with the `stl_io` crate) into triangles in scene units,
//! refusing what the contact pass cannot use: non-finite vertices, degenerate triangles, more
//! triangles than `MAX_MESH_TRIANGLES`, and (where the scene requires it) a surface that is not
//! closed.

use crate::dem::scene::read_regular;
use crate::math::Vec3;
use std::collections::HashMap;
use std::path::Path;

/// Most triangles one mesh may have.
pub const MAX_MESH_TRIANGLES: usize = 1_000_000;

/// Largest STL file read (binary STL takes 50 bytes per triangle, ASCII about 250).
pub const MAX_STL_FILE_BYTES: u64 = 512 << 20;

/// A triangle is degenerate when twice its area is at most this fraction of its longest edge
/// squared (its smallest angle is then below about 1e-10 rad, and its normal is not defined).
pub const DEGENERATE_RATIO: f64 = 1e-10;

/// A triangle mesh in scene units: shared vertices and triangles as vertex indices (vertices with
/// the same coordinates in the file are one vertex).
#[derive(Clone, Debug, PartialEq)]
pub struct TriMesh {
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
}

/// Read `path`, scale every vertex by `scale` and then add `offset`. With `closed`, every edge must
/// belong to exactly two triangles. The error is the reason only (the caller names the file); it
/// names the triangle (1-based, in file order) where there is one.
pub fn read(path: &Path, scale: f64, offset: Vec3, closed: bool) -> Result<TriMesh, String> {
    let bytes = read_regular(path, MAX_STL_FILE_BYTES, "STL file")?;
    parse(&bytes, scale, offset, closed)
}

/// As `read`, from the bytes of an STL file.
pub fn parse(bytes: &[u8], scale: f64, offset: Vec3, closed: bool) -> Result<TriMesh, String> {
    let mut cursor = std::io::Cursor::new(bytes);
    let reader = stl_io::create_stl_reader(&mut cursor).map_err(|e| format!("not a readable STL file (ASCII or binary): {e}"))?;
    let mut vertices: Vec<Vec3> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut index: HashMap<[u32; 3], u32> = HashMap::new();
    for (k, t) in reader.enumerate() {
        let t = t.map_err(|e| format!("triangle {}: cannot be read: {e}", k + 1))?;
        if k >= MAX_MESH_TRIANGLES {
            return Err(format!("has more than {MAX_MESH_TRIANGLES} triangles, the most a mesh may have"));
        }
        let mut tri = [0u32; 3];
        let raw = t.vertices.map(|v| Vec3::new(v.0[0] as f64, v.0[1] as f64, v.0[2] as f64));
        for (c, v) in t.vertices.iter().enumerate() {
            if !v.0.iter().all(|x| x.is_finite()) {
                return Err(format!("triangle {}: vertex {} ({}, {}, {}) is not finite", k + 1, c + 1, v.0[0], v.0[1], v.0[2]));
            }
            let x = Vec3::new(v.0[0] as f64, v.0[1] as f64, v.0[2] as f64) * scale + offset;
            if !crate::math::is_finite(&x) {
                return Err(format!(
                    "triangle {}: vertex {} scaled by {scale:e} and moved by the offset is not finite ({:e}, {:e}, {:e})",
                    k + 1,
                    c + 1,
                    x[0],
                    x[1],
                    x[2]
                ));
            }
            let n = vertices.len() as u32;
            let id = *index.entry(v.0.map(f32::to_bits)).or_insert(n);
            if id == n {
                vertices.push(x);
            }
            tri[c] = id;
        }
        // On the file's coordinates (a uniform scale does not change degeneracy, and cannot overflow).
        let [a, b, c] = raw;
        let longest = (b - a).norm_squared().max((c - b).norm_squared()).max((a - c).norm_squared());
        let twice_area = (b - a).cross(&(c - a)).norm();
        // Also true for NaN.
        let flat = twice_area.partial_cmp(&(DEGENERATE_RATIO * longest)) != Some(std::cmp::Ordering::Greater);
        if tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0] || flat {
            return Err(format!(
                "triangle {}: degenerate (vertices ({}), ({}), ({}): {}), which has no normal",
                k + 1,
                fmt(&a),
                fmt(&b),
                fmt(&c),
                if tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0] { "two vertices are the same point" } else { "zero area" }
            ));
        }
        triangles.push(tri);
    }
    if triangles.is_empty() {
        return Err("has no triangles".into());
    }
    if closed {
        closed_check(&triangles)?;
    }
    Ok(TriMesh { vertices, triangles })
}

fn fmt(v: &Vec3) -> String {
    format!("{:e}, {:e}, {:e}", v[0], v[1], v[2])
}

/// Every edge belongs to exactly two triangles.
fn closed_check(triangles: &[[u32; 3]]) -> Result<(), String> {
    let mut edges: HashMap<(u32, u32), (u32, usize)> = HashMap::new();
    for (k, t) in triangles.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            let entry = edges.entry((a.min(b), a.max(b))).or_insert((0, k));
            entry.0 += 1;
        }
    }
    // The first triangle (in file order) with an edge that is not shared by exactly two.
    let mut bad: Vec<(usize, u32)> = edges.values().filter(|(n, _)| *n != 2).map(|&(n, k)| (k, n)).collect();
    bad.sort_unstable();
    if let Some(&(k, n)) = bad.first() {
        return Err(format!(
            "not closed: triangle {} has an edge that belongs to {n} triangle(s), where a closed mesh (closed = true) has exactly 2 at every edge ({} such edges in all)",
            k + 1,
            bad.len()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ascii(tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
        let mut s = String::from("solid t\n");
        for t in tris {
            s.push_str("facet normal 0 0 0\nouter loop\n");
            for v in t {
                s.push_str(&format!("vertex {} {} {}\n", v[0], v[1], v[2]));
            }
            s.push_str("endloop\nendfacet\n");
        }
        s.push_str("endsolid t\n");
        s.into_bytes()
    }

    fn tetra() -> Vec<[[f32; 3]; 3]> {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        vec![[p[0], p[2], p[1]], [p[0], p[1], p[3]], [p[1], p[2], p[3]], [p[0], p[3], p[2]]]
    }

    #[test]
    fn ascii_and_binary_give_the_same_mesh() {
        let a = parse(&ascii(&tetra()), 2.0, Vec3::new(1.0, 0.0, 0.0), true).unwrap();
        let mut bin = Vec::new();
        let tris: Vec<stl_io::Triangle> = tetra()
            .iter()
            .map(|t| stl_io::Triangle { normal: stl_io::Normal::new([0.0; 3]), vertices: t.map(stl_io::Vertex::new) })
            .collect();
        stl_io::write_stl(&mut bin, tris.iter()).unwrap();
        let b = parse(&bin, 2.0, Vec3::new(1.0, 0.0, 0.0), true).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.vertices.len(), 4);
        assert_eq!(a.vertices[1], Vec3::new(1.0, 2.0, 0.0));
    }

    #[test]
    fn an_open_mesh_is_refused_where_it_must_be_closed() {
        let mut t = tetra();
        t.pop();
        assert!(parse(&ascii(&t), 1.0, Vec3::zeros(), false).is_ok());
        let e = parse(&ascii(&t), 1.0, Vec3::zeros(), true).unwrap_err();
        assert!(e.contains("not closed: triangle 1 has an edge that belongs to 1 triangle(s)"), "{e}");
    }

    #[test]
    fn degenerate_and_non_finite_triangles_are_named() {
        let mut t = tetra();
        t.push([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]);
        let e = parse(&ascii(&t), 1.0, Vec3::zeros(), false).unwrap_err();
        assert!(e.starts_with("triangle 5: degenerate") && e.contains("zero area"), "{e}");
        let mut t = tetra();
        t[1][2] = [0.0, 0.0, 0.0];
        let e = parse(&ascii(&t), 1.0, Vec3::zeros(), false).unwrap_err();
        assert!(e.starts_with("triangle 2: degenerate") && e.contains("two vertices are the same point"), "{e}");
        let e = parse(&ascii(&tetra()), 1e300, Vec3::zeros(), false);
        assert!(e.is_ok(), "f32 coordinates up to 1 times 1e300 are finite");
        let e = parse(&ascii(&tetra()), f64::MAX, Vec3::new(f64::MAX, 0.0, 0.0), false).unwrap_err();
        assert!(e.contains("is not finite"), "{e}");
    }
}
