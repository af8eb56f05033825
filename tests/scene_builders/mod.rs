//! Scene builders for the physics tests (plain `Scene` values, no files).
#![allow(dead_code)]

use dem_step_monitor::dem::scene::*;
use dem_step_monitor::dem::world::World;
use dem_step_monitor::math::{v3, Vec3};

pub fn material(youngs_modulus: f64, poisson_ratio: f64, density: f64) -> MaterialSpec {
    MaterialSpec { youngs_modulus, poisson_ratio, density }
}

/// A practically rigid wall material (contributes nothing to Y* and G*).
pub fn rigid() -> MaterialSpec {
    material(1e300, 0.3, 1.0)
}

pub fn contact(tangential: bool) -> ContactOptions {
    ContactOptions {
        normal: NormalModel::Hertz,
        tangential: if tangential { TangentialModel::History } else { TangentialModel::None },
        limit_force: false,
    }
}

pub fn particle(radius: f64, material: usize, position: Vec3, velocity: Vec3, omega: Vec3) -> ParticleSpec {
    ParticleSpec { radius, material, position, velocity, omega }
}

/// A big open box around the origin, no walls, no gravity.
pub fn empty_scene(materials: Vec<MaterialSpec>, e: f64, mu: f64, contact: ContactOptions) -> Scene {
    let n = materials.len();
    Scene {
        source: "test scene".into(),
        gravity: Vec3::zeros(),
        domain: Domain { lo: v3(-1.0, -1.0, -1.0), hi: v3(1.0, 1.0, 1.0), periodic: [false; 3] },
        contact,
        materials,
        restitution: vec![vec![e; n]; n],
        friction: vec![vec![mu; n]; n],
        walls: vec![],
        meshes: vec![],
        particles: vec![],
    }
}

/// Two spheres approaching head-on along x, touching at the origin after `gap`.
pub fn head_on(radius: f64, mat: MaterialSpec, e: f64, speed_each: f64, gap: f64) -> Scene {
    let mut s = empty_scene(vec![mat], e, 0.0, contact(false));
    let d = radius + 0.5 * gap;
    s.particles.push(particle(radius, 0, v3(-d, 0.0, 0.0), v3(speed_each, 0.0, 0.0), Vec3::zeros()));
    s.particles.push(particle(radius, 0, v3(d, 0.0, 0.0), v3(-speed_each, 0.0, 0.0), Vec3::zeros()));
    s
}

/// One sphere (material 0) moving towards a floor z = 0 (material 1) with velocity `v` (v.z < 0),
/// its surface `gap` above the floor.
#[allow(clippy::too_many_arguments, reason = "each argument is one physical quantity of the case")]
pub fn on_floor(
    radius: f64,
    sphere: MaterialSpec,
    wall: MaterialSpec,
    e: f64,
    mu: f64,
    tangential: bool,
    v: Vec3,
    omega: Vec3,
    gap: f64,
) -> Scene {
    let mut s = empty_scene(vec![sphere, wall], e, mu, contact(tangential));
    s.walls.push(WallSpec { point: Vec3::zeros(), normal: v3(0.0, 0.0, 1.0), material: 1, driven: false, drive: None });
    s.particles.push(particle(radius, 0, v3(0.0, 0.0, radius + gap), v, omega));
    s
}

/// Index of the particle with scene index `id`.
pub fn index_of(w: &World, id: u32) -> usize {
    w.particles.id.iter().position(|&k| k == id).expect("particle id")
}

/// What a single collision looked like.
#[derive(Debug, Clone, Copy)]
pub struct Collision {
    /// Contact duration, start and end interpolated linearly in the gap between steps.
    pub duration: f64,
    /// Largest overlap (parabola through the three samples around the maximum).
    pub max_overlap: f64,
    /// Largest normal force magnitude seen (sampled).
    pub max_force: f64,
    pub steps_in_contact: usize,
}

/// Run a world with one potential contact until it has ended (or `max_steps`); `gap(world)` is the
/// surface separation (negative = overlap), `force(world)` the contact force magnitude.
pub fn run_collision(w: &mut World, dt: f64, max_steps: usize, gap: impl Fn(&World) -> f64, force: impl Fn(&World) -> f64) -> Collision {
    let mut prev_gap = gap(w);
    let mut t = 0.0;
    let mut start = None;
    let mut end = None;
    let mut ov: Vec<f64> = Vec::new();
    let mut max_force: f64 = 0.0;
    let mut steps_in_contact = 0;
    for _ in 0..max_steps {
        w.step(dt, t).expect("step");
        t += dt;
        let g = gap(w);
        if start.is_none() && g < 0.0 && prev_gap >= 0.0 {
            start = Some(t - dt + dt * prev_gap / (prev_gap - g));
        }
        if start.is_some() && end.is_none() {
            if g < 0.0 {
                ov.push(-g);
                steps_in_contact += 1;
                max_force = max_force.max(force(w));
            } else {
                end = Some(t - dt + dt * prev_gap / (prev_gap - g));
            }
        }
        prev_gap = g;
        if end.is_some() {
            break;
        }
    }
    let (start, end) = (start.expect("contact started"), end.expect("contact ended"));
    // Parabolic refinement of the maximum overlap.
    let k = ov.iter().enumerate().fold(0, |b, (i, &x)| if x > ov[b] { i } else { b });
    let max_overlap = if k > 0 && k + 1 < ov.len() {
        let (a, b, c) = (ov[k - 1], ov[k], ov[k + 1]);
        let den = a - 2.0 * b + c;
        if den != 0.0 {
            b - 0.125 * (a - c) * (a - c) / den
        } else {
            b
        }
    } else {
        ov[k]
    };
    Collision { duration: end - start, max_overlap, max_force, steps_in_contact }
}

/// Relative difference.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}
