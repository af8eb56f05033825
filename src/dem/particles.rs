//! Per-particle state as plain arrays (structure of arrays), kept sorted by neighbour cell.

use crate::math::Vec3;

/// Moment of inertia factor of a solid sphere: I = 0.4 m r^2.
pub const INERTIA: f64 = 0.4;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
    pub omega: Vec<Vec3>,
    pub f: Vec<Vec3>,
    pub torque: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
    pub inv_mass: Vec<f64>,
    /// 1 / (0.4 m r^2).
    pub inv_inertia: Vec<f64>,
    /// 0-based material index.
    pub material: Vec<u32>,
    /// Stable identity: the particle's index in the scene (0-based), unchanged by sorting.
    pub id: Vec<u32>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    pub fn push(&mut self, x: Vec3, v: Vec3, omega: Vec3, radius: f64, density: f64, material: u32) {
        let mass = 4.0 * std::f64::consts::PI / 3.0 * radius * radius * radius * density;
        let id = self.x.len() as u32;
        self.x.push(x);
        self.v.push(v);
        self.omega.push(omega);
        self.f.push(Vec3::zeros());
        self.torque.push(Vec3::zeros());
        self.radius.push(radius);
        self.mass.push(mass);
        self.inv_mass.push(1.0 / mass);
        self.inv_inertia.push(1.0 / (INERTIA * mass * radius * radius));
        self.material.push(material);
        self.id.push(id);
    }

    /// Reorder: new index k holds the particle that was at `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            let new: Vec<T> = order.iter().map(|&o| v[o as usize]).collect();
            *v = new;
        }
        apply(&mut self.x, order);
        apply(&mut self.v, order);
        apply(&mut self.omega, order);
        apply(&mut self.f, order);
        apply(&mut self.torque, order);
        apply(&mut self.radius, order);
        apply(&mut self.mass, order);
        apply(&mut self.inv_mass, order);
        apply(&mut self.inv_inertia, order);
        apply(&mut self.material, order);
        apply(&mut self.id, order);
    }
}
