// Throwaway timing of the kernel on a settling lattice bed (not a benchmark of record).
use dem_step_monitor::dem::scene::*;
use dem_step_monitor::dem::world::World;
use dem_step_monitor::math::{v3, Vec3};
use std::time::Instant;

fn main() {
    let r = 0.002;
    let n = [20usize, 20, 25];
    let a = 0.0042;
    let hi = v3(n[0] as f64 * a, n[1] as f64 * a, 0.3);
    let mat = MaterialSpec { youngs_modulus: 5e6, poisson_ratio: 0.45, density: 2500.0 };
    let mut walls = vec![];
    for (p, nn) in [(Vec3::zeros(), v3(0.0, 0.0, 1.0)), (Vec3::zeros(), v3(1.0, 0.0, 0.0)), (Vec3::zeros(), v3(0.0, 1.0, 0.0)), (hi, v3(-1.0, 0.0, 0.0)), (hi, v3(0.0, -1.0, 0.0))] {
        walls.push(WallSpec { point: p, normal: nn, material: 0, driven: false, drive: None });
    }
    let mut particles = vec![];
    for i in 0..n[0] { for j in 0..n[1] { for k in 0..n[2] {
        let x = v3(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * a + v3(((i * 7 + k) % 5) as f64 * 1e-5, ((j * 3 + k) % 7) as f64 * 1e-5, 0.0);
        particles.push(ParticleSpec { radius: r, material: 0, position: x, velocity: Vec3::zeros(), omega: Vec3::zeros() });
    }}}
    let scene = Scene { source: "quick".into(), gravity: v3(0.0, 0.0, -9.81), domain: Domain { lo: Vec3::zeros(), hi, periodic: [false; 3] },
        contact: ContactOptions { normal: NormalModel::Hertz, tangential: TangentialModel::History, limit_force: false },
        materials: vec![mat], restitution: vec![vec![0.5]], friction: vec![vec![0.5]], walls, particles };
    let mut w = World::new(&scene, 0.0005).unwrap();
    let dt = 1e-5;
    let mut t = 0.0;
    let t0 = Instant::now();
    for _ in 0..3000 { w.step(dt, t).unwrap(); t += dt; }
    println!("settle: {:.2} s, contacts/particle {:.2}, KE {:.3e}", t0.elapsed().as_secs_f64(), w.stats.n_contacts as f64 / w.n_particles() as f64, w.stats.kinetic_energy);
    let t0 = Instant::now();
    let steps = 5000;
    let b0 = w.neighbor.builds;
    for _ in 0..steps { w.step(dt, t).unwrap(); t += dt; }
    let el = t0.elapsed().as_secs_f64();
    println!("settled: {:.1} ns per particle-step, contacts/particle {:.2}, builds {}", el / (steps as f64 * w.n_particles() as f64) * 1e9, w.stats.n_contacts as f64 / w.n_particles() as f64, w.neighbor.builds - b0);
}
