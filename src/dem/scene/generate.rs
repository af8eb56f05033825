//! Random non-overlapping particle placement (random sequential addition) with a cell-grid hash.
//!
//! Each generated particle draws its radius, then candidate centres uniformly in its region until one
//! overlaps neither a particle placed before (of any block, periodic axes by minimum image) nor a wall
//! (the centre at least r on the particles' side of every wall plane), and lies with its whole sphere
//! inside the region (except along a periodic axis the region spans entirely). Randomness is
//! ChaCha8 seeded from the block's `seed`, with separate streams for placement, velocities and angular
//! velocities, so the result is bit-identical on every run (radii and positions across platforms too:
//! they use only IEEE + and *; Gaussian velocities go through the platform's ln and cos).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::error::AXES;
use super::{Domain, ParticleSpec, WallSpec};
use crate::math::Vec3;

/// Candidate positions tried for one particle before giving up.
pub const MAX_ATTEMPTS: u64 = 100_000;

/// Random sequential addition does not get beyond about this packing fraction (0.38 for equal
/// spheres in an infinite box; less with walls); asking for more than `HOPELESS_FRACTION` fails at once.
pub const RSA_LIMIT: f64 = 0.3;
/// Above the jamming limit of random sequential addition (0.38 for equal spheres; somewhat more
/// for wide size distributions): such a block fails at once rather than after minutes of
/// attempts.
pub const HOPELESS_FRACTION: f64 = 0.45;

/// A cell grid holding every particle placed so far: over the domain along periodic axes, over
/// the box the particles occupy (`with_bounds`) along the others, so that a small region in a
/// large domain does not fall into a few crowded cells.
pub struct Placer {
    /// The domain (wrapping along periodic axes).
    lo: Vec3,
    len: Vec3,
    periodic: [bool; 3],
    /// The grid: origin and cells per unit length (positions outside it go to its edge cells).
    grid_lo: Vec3,
    n: [usize; 3],
    inv: Vec3,
    head: Vec<u32>,
    /// Placed particles, each with the next one of its cell (one cache line per visit).
    entries: Vec<Entry>,
}

#[derive(Clone, Copy)]
struct Entry {
    x: Vec3,
    r: f64,
    next: u32,
}

const NONE: u32 = u32::MAX;

impl Placer {
    /// `r_max`: the largest radius of any particle that will be inserted; `n_expected`: how many.
    /// The grid covers the whole domain.
    pub fn new(domain: &Domain, r_max: f64, n_expected: usize) -> Placer {
        Placer::with_bounds(domain, domain.lo, domain.hi, r_max, n_expected)
    }

    /// As `new`, with the grid over [lo, hi] along the non-periodic axes (clamped to the domain):
    /// the box that every particle inserted will lie in.
    pub fn with_bounds(domain: &Domain, lo: Vec3, hi: Vec3, r_max: f64, n_expected: usize) -> Placer {
        let mut grid_lo = domain.lo;
        let mut grid_len = domain.hi - domain.lo;
        for a in 0..3 {
            if !domain.periodic[a] {
                let (l, h) = (lo[a].max(domain.lo[a]), hi[a].min(domain.hi[a]));
                if l < h {
                    grid_lo[a] = l;
                    grid_len[a] = h - l;
                }
            }
        }
        let mut size = (2.0 * r_max).max(1e-300);
        let limit = 2.0 * n_expected as f64 + 64.0;
        let n = loop {
            let n = [0, 1, 2].map(|a| ((grid_len[a] / size).floor().min(1e9) as usize).max(1));
            if (n[0] as f64) * (n[1] as f64) * (n[2] as f64) <= limit {
                break n;
            }
            size *= 1.26;
        };
        let inv = Vec3::new(n[0] as f64 / grid_len[0], n[1] as f64 / grid_len[1], n[2] as f64 / grid_len[2]);
        Placer {
            lo: domain.lo,
            len: domain.hi - domain.lo,
            periodic: domain.periodic,
            grid_lo,
            n,
            inv,
            head: vec![NONE; n[0] * n[1] * n[2]],
            entries: Vec::with_capacity(n_expected.min(1 << 20)),
        }
    }

    /// Map onto [lo, lo + len) along periodic axes.
    pub fn wrap(&self, mut x: Vec3) -> Vec3 {
        for a in 0..3 {
            if self.periodic[a] {
                let hi = self.lo[a] + self.len[a];
                if x[a] < self.lo[a] || x[a] >= hi {
                    x[a] = self.lo[a] + (x[a] - self.lo[a]).rem_euclid(self.len[a]);
                    if x[a] >= hi {
                        x[a] = self.lo[a];
                    }
                }
            }
        }
        x
    }

    fn coord(&self, x: &Vec3, a: usize) -> usize {
        let c = ((x[a] - self.grid_lo[a]) * self.inv[a]).floor();
        if c.is_nan() || c <= 0.0 {
            0
        } else if c >= (self.n[a] - 1) as f64 {
            self.n[a] - 1
        } else {
            c as usize
        }
    }

    fn cell(&self, x: &Vec3) -> usize {
        (self.coord(x, 2) * self.n[1] + self.coord(x, 1)) * self.n[0] + self.coord(x, 0)
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The particles placed so far: (wrapped position, radius).
    pub fn iter(&self) -> impl Iterator<Item = (&Vec3, f64)> + '_ {
        self.entries.iter().map(|e| (&e.x, e.r))
    }

    /// Add a particle (its position wrapped along periodic axes).
    pub fn insert(&mut self, x: Vec3, r: f64) {
        let x = self.wrap(x);
        let c = self.cell(&x);
        let k = self.entries.len() as u32;
        self.entries.push(Entry { x, r, next: self.head[c] });
        self.head[c] = k;
    }

    /// The neighbouring cell indices along axis a, the own cell first (deduplicated, wrapped on
    /// periodic axes).
    fn axis_cells(&self, c: usize, a: usize) -> ([usize; 3], usize) {
        let n = self.n[a];
        let mut out = [0usize; 3];
        let mut m = 0;
        for d in [0i64, -1, 1] {
            let mut q = c as i64 + d;
            if self.periodic[a] {
                q = q.rem_euclid(n as i64);
            } else if q < 0 || q >= n as i64 {
                continue;
            }
            let q = q as usize;
            if !out[..m].contains(&q) {
                out[m] = q;
                m += 1;
            }
        }
        (out, m)
    }

    /// Minimum-image displacement along periodic axes (positions are inside the box).
    #[inline]
    fn min_image(&self, d: &mut Vec3) {
        for a in 0..3 {
            if self.periodic[a] {
                let l = self.len[a];
                if d[a] > 0.5 * l {
                    d[a] -= l;
                } else if d[a] < -0.5 * l {
                    d[a] += l;
                }
            }
        }
    }

    /// Would a sphere (x, r) overlap a particle already placed? (Touching is not overlapping.)
    pub fn overlaps(&self, x: &Vec3, r: f64) -> bool {
        let (cx, nx) = self.axis_cells(self.coord(x, 0), 0);
        let (cy, ny) = self.axis_cells(self.coord(x, 1), 1);
        let (cz, nz) = self.axis_cells(self.coord(x, 2), 2);
        for &z in &cz[..nz] {
            for &y in &cy[..ny] {
                for &xc in &cx[..nx] {
                    let mut k = self.head[(z * self.n[1] + y) * self.n[0] + xc];
                    while k != NONE {
                        let e = &self.entries[k as usize];
                        let mut d = x - e.x;
                        self.min_image(&mut d);
                        let s = r + e.r;
                        if d.norm_squared() < s * s {
                            return true;
                        }
                        k = e.next;
                    }
                }
            }
        }
        false
    }
}

/// A generated `[[particles]]` block, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct Generated {
    pub count: usize,
    pub r_min: f64,
    pub r_max: f64,
    /// 0-based.
    pub material: usize,
    pub region_lo: Vec3,
    pub region_hi: Vec3,
    pub velocity_mean: Vec3,
    pub velocity_sigma: f64,
    pub omega_mean: Vec3,
    pub omega_sigma: f64,
    pub seed: u64,
}

impl Generated {
    /// Expected volume of one particle (radius uniform in [r_min, r_max]).
    pub fn mean_volume(&self) -> f64 {
        let (a, b) = (self.r_min, self.r_max);
        let r3 = if b > a { (b.powi(4) - a.powi(4)) / (4.0 * (b - a)) } else { a * a * a };
        4.0 / 3.0 * std::f64::consts::PI * r3
    }
}

/// One standard normal deviate (Box-Muller, one of the pair).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - rng.gen::<f64>(); // (0, 1]
    let u2 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

fn gaussian3(rng: &mut ChaCha8Rng, mean: &Vec3, sigma: f64) -> Vec3 {
    if sigma == 0.0 {
        return *mean;
    }
    let x = normal(rng);
    let y = normal(rng);
    let z = normal(rng);
    mean + Vec3::new(x, y, z) * sigma
}

fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// `earlier`: particles of earlier blocks inside this block's region (counted in `phi`).
fn fail_message(g: &Generated, k: usize, attempts: u64, phi: f64, earlier: usize) -> String {
    if attempts == 0 {
        // Refused before any placement.
        let with = if earlier > 0 {
            format!(" together with the {earlier} particles of earlier blocks inside this region")
        } else {
            String::new()
        };
        return format!(
            "{} particles do not fit without overlap{with}: region too small; the packing fraction asked is {:.3}, random placement reaches about {} (refused at once above {})",
            g.count, phi, RSA_LIMIT, HOPELESS_FRACTION
        );
    }
    let after = format!(" after {attempts} attempts");
    format!(
        "could not place particle {} of {} without overlap{after}: region too small; the packing fraction asked is {:.3}, random placement reaches about {}",
        k + 1,
        g.count,
        phi,
        RSA_LIMIT
    )
}

/// Along each axis: does the region span a periodic axis entirely (centres anywhere), or must the
/// sphere stay inside it?
fn full_axes(g: &Generated, domain: &Domain) -> [bool; 3] {
    [0, 1, 2].map(|a| domain.periodic[a] && g.region_lo[a] == domain.lo[a] && g.region_hi[a] == domain.hi[a])
}

/// Checks before any placement: the region is wide enough for the largest particle, and the block
/// alone does not ask for more than `HOPELESS_FRACTION` of its region.
pub fn check(g: &Generated, domain: &Domain) -> Result<(), String> {
    if g.count == 0 {
        return Ok(());
    }
    let full = full_axes(g, domain);
    for a in 0..3 {
        let width = g.region_hi[a] - g.region_lo[a];
        if !full[a] && width < 2.0 * g.r_max {
            return Err(format!(
                "region: it is {width} m wide along {}, less than the largest particle diameter {} m",
                AXES[a],
                2.0 * g.r_max
            ));
        }
    }
    let vol = (g.region_hi - g.region_lo).iter().product::<f64>();
    let phi = g.count as f64 * g.mean_volume() / vol;
    if phi > HOPELESS_FRACTION {
        return Err(fail_message(g, 0, 0, phi, 0));
    }
    Ok(())
}

/// Velocity and angular velocity of a single particle given by position (block `block`), drawn from
/// the same streams a generated block uses.
pub fn draw_velocities(g: &Generated, block: usize) -> (Vec3, Vec3) {
    let mut vel_rng = rng(g.seed, 4 * block as u64 + 1);
    let mut omega_rng = rng(g.seed, 4 * block as u64 + 2);
    (gaussian3(&mut vel_rng, &g.velocity_mean, g.velocity_sigma), gaussian3(&mut omega_rng, &g.omega_mean, g.omega_sigma))
}

/// Place block `g` (`block`: its 0-based index among the `[[particles]]` blocks, which selects the
/// random streams) avoiding everything in `placer`, and append the particles to `out`.
/// The error is the reason only; the caller adds the file and the block.
pub fn generate(
    g: &Generated,
    block: usize,
    domain: &Domain,
    walls: &[WallSpec],
    placer: &mut Placer,
    out: &mut Vec<ParticleSpec>,
) -> Result<(), String> {
    if g.count == 0 {
        return Ok(());
    }
    check(g, domain)?;
    let full = full_axes(g, domain);
    let asked = |placer: &Placer, remaining: usize| -> f64 {
        let vol = (g.region_hi - g.region_lo).iter().product::<f64>();
        let inside: f64 = placer
            .iter()
            .filter(|(x, _)| (0..3).all(|a| x[a] >= g.region_lo[a] && x[a] <= g.region_hi[a]))
            .map(|(_, r)| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
            .sum();
        (inside + remaining as f64 * g.mean_volume()) / vol
    };
    let fail = |k: usize, attempts: u64, phi: f64| fail_message(g, k, attempts, phi, 0);
    let phi0 = asked(placer, g.count);
    if phi0 > HOPELESS_FRACTION {
        let earlier = placer.iter().filter(|(x, _)| (0..3).all(|a| x[a] >= g.region_lo[a] && x[a] <= g.region_hi[a])).count();
        return Err(fail_message(g, 0, 0, phi0, earlier));
    }

    let mut place_rng = rng(g.seed, 4 * block as u64);
    let mut vel_rng = rng(g.seed, 4 * block as u64 + 1);
    let mut omega_rng = rng(g.seed, 4 * block as u64 + 2);
    // Grown as particles are placed beyond this (never the whole count at once: a count that
    // cannot be placed fails without its memory having been taken).
    out.reserve(g.count.min(1 << 20));
    for k in 0..g.count {
        let r = if g.r_max > g.r_min { g.r_min + (g.r_max - g.r_min) * place_rng.gen::<f64>() } else { g.r_min };
        let mut lo = [0.0; 3];
        let mut width = [0.0; 3];
        for a in 0..3 {
            if full[a] {
                lo[a] = g.region_lo[a];
                width[a] = g.region_hi[a] - g.region_lo[a];
            } else {
                lo[a] = g.region_lo[a] + r;
                width[a] = (g.region_hi[a] - r) - lo[a];
            }
        }
        let mut placed = None;
        let mut wall_rejections = 0u64;
        let mut last_wall = 0usize;
        for _ in 0..MAX_ATTEMPTS {
            let mut x = Vec3::zeros();
            for a in 0..3 {
                x[a] = lo[a] + width[a] * place_rng.gen::<f64>();
            }
            let x = placer.wrap(x);
            if let Some(w) = walls.iter().position(|w| w.normal.dot(&(x - w.point)) < r) {
                wall_rejections += 1;
                last_wall = w;
                continue;
            }
            if placer.overlaps(&x, r) {
                continue;
            }
            placed = Some(x);
            break;
        }
        let x = match placed {
            Some(x) => x,
            None if wall_rejections == MAX_ATTEMPTS => {
                return Err(format!(
                    "could not place particle {} of {} after {} attempts: every candidate centre was behind wall {} or closer to it than the radius {:.4e} m; the region must lie on the particles' side of every wall",
                    k + 1,
                    g.count,
                    MAX_ATTEMPTS,
                    last_wall + 1,
                    r
                ));
            }
            None => return Err(fail(k, MAX_ATTEMPTS, asked(placer, g.count - k))),
        };
        placer.insert(x, r);
        let v = gaussian3(&mut vel_rng, &g.velocity_mean, g.velocity_sigma);
        let omega = gaussian3(&mut omega_rng, &g.omega_mean, g.omega_sigma);
        out.push(ParticleSpec { radius: r, material: g.material, position: x, velocity: v, omega });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn domain(periodic: [bool; 3]) -> Domain {
        Domain { lo: Vec3::zeros(), hi: Vec3::new(0.02, 0.02, 0.02), periodic }
    }

    fn block(count: usize) -> Generated {
        Generated {
            count,
            r_min: 0.001,
            r_max: 0.0012,
            material: 0,
            region_lo: Vec3::zeros(),
            region_hi: Vec3::new(0.02, 0.02, 0.02),
            velocity_mean: Vec3::zeros(),
            velocity_sigma: 0.0,
            omega_mean: Vec3::zeros(),
            omega_sigma: 0.0,
            seed: 7,
        }
    }

    #[test]
    fn placer_periodic_minimum_image() {
        let d = domain([true, false, false]);
        let mut p = Placer::new(&d, 0.001, 10);
        p.insert(Vec3::new(0.0195, 0.01, 0.01), 0.001);
        assert!(p.overlaps(&Vec3::new(0.0005, 0.01, 0.01), 0.001));
        assert!(!p.overlaps(&Vec3::new(0.0015, 0.01, 0.01), 0.001));
        // Not periodic along y.
        p.insert(Vec3::new(0.01, 0.0195, 0.01), 0.001);
        assert!(!p.overlaps(&Vec3::new(0.01, 0.0005, 0.01), 0.001));
    }

    /// The grid covers the given box along non-periodic axes (a small region in a large domain
    /// gets cells of about the particle size, not a few huge ones) and the domain along periodic
    /// ones.
    #[test]
    fn placer_grid_follows_the_bounds() {
        let d = Domain { lo: Vec3::zeros(), hi: Vec3::new(100.0, 0.05, 100.0), periodic: [false, true, false] };
        let p = Placer::with_bounds(&d, Vec3::zeros(), Vec3::new(0.05, 0.05, 0.05), 0.0002, 20_000);
        assert!(p.n[0] >= 30 && p.n[2] >= 30, "cells {:?}", p.n);
        assert!(p.n[1] >= 30, "periodic axis over the domain: {:?}", p.n);
        let whole = Placer::new(&d, 0.0002, 20_000);
        assert!(whole.n[0] * whole.n[2] <= 2 * 20_000 + 64, "{:?}", whole.n);
        assert!(100.0 / whole.n[0] as f64 > 0.5, "the whole domain's cells are huge: {:?}", whole.n);
    }

    #[test]
    fn all_pairs_disjoint_and_inside() {
        let d = domain([false; 3]);
        let g = block(300);
        let mut placer = Placer::new(&d, g.r_max, g.count);
        let mut out = Vec::new();
        generate(&g, 0, &d, &[], &mut placer, &mut out).unwrap();
        assert_eq!(out.len(), 300);
        for (i, a) in out.iter().enumerate() {
            for a_ in 0..3 {
                assert!(a.position[a_] - a.radius >= 0.0 && a.position[a_] + a.radius <= 0.02);
            }
            for b in &out[i + 1..] {
                assert!((a.position - b.position).norm() >= a.radius + b.radius);
            }
        }
    }

    #[test]
    fn hopeless_fraction_fails_at_once() {
        let d = domain([false; 3]);
        let g = block(10_000);
        let mut placer = Placer::new(&d, g.r_max, g.count);
        let e = generate(&g, 0, &d, &[], &mut placer, &mut Vec::new()).unwrap_err();
        assert!(e.contains("10000 particles do not fit without overlap"), "{e}");
    }
}
