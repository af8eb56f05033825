//! Per-particle state as plain arrays (structure of arrays), kept sorted by neighbour cell.

use crate::math::Vec3;

/// Moment of inertia factor of a solid sphere: I = 0.4 m r^2.
pub const INERTIA: f64 = 0.4;

#[derive(Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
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
    /// With the second-order integrator: the estimates of the velocities and spins at the end of
    /// the current step, which the force pass reads (empty with the LIGGGHTS scheme).
    pub v_end: Vec<Vec3>,
    pub omega_end: Vec<Vec3>,
}

field_wise_clone!(Particles { x, v, omega, f, torque, radius, mass, inv_mass, inv_inertia, material, id, v_end, omega_end });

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

    /// Move the large arrays to huge-page-advised allocations (`memory::rehome`; values unchanged).
    pub fn rehome(&mut self) {
        use crate::dem::memory::rehome;
        for a in [&mut self.x, &mut self.v, &mut self.omega, &mut self.f, &mut self.torque] {
            rehome(a);
        }
        for a in [&mut self.radius, &mut self.mass, &mut self.inv_mass, &mut self.inv_inertia] {
            rehome(a);
        }
        rehome(&mut self.material);
        rehome(&mut self.id);
    }

    /// Every particle has the radius, mass and material of the first.
    pub fn uniform(&self) -> bool {
        let same = |a: &[f64]| a.iter().all(|&v| v.to_bits() == a[0].to_bits());
        self.is_empty()
            || (same(&self.radius)
                && same(&self.mass)
                && same(&self.inv_mass)
                && same(&self.inv_inertia)
                && self.material.iter().all(|&m| m == self.material[0]))
    }

    /// Reorder as `permute`, through reused buffers (no allocation once warm). Forces and torques
    /// are not carried: every reordering (a neighbour build) is followed by a force pass that
    /// overwrites them.
    /// `uniform`: every particle has the same radius, mass and material (so the same inverse
    /// mass and inertia): those arrays are the same in any order and are left as they are.
    pub fn permute_with(&mut self, order: &[u32], b: &mut PermuteBuffers, uniform: bool) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32], buf: &mut Vec<T>) {
            buf.clear();
            crate::dem::memory::reserve(buf, order.len());
            buf.extend(order.iter().map(|&o| v[o as usize]));
            std::mem::swap(v, buf);
        }
        apply(&mut self.x, order, &mut b.v3);
        apply(&mut self.v, order, &mut b.v3);
        apply(&mut self.omega, order, &mut b.v3);
        if !uniform {
            apply(&mut self.radius, order, &mut b.f64);
            apply(&mut self.mass, order, &mut b.f64);
            apply(&mut self.inv_mass, order, &mut b.f64);
            apply(&mut self.inv_inertia, order, &mut b.f64);
            apply(&mut self.material, order, &mut b.u32);
        }
        apply(&mut self.id, order, &mut b.u32);
        if !self.v_end.is_empty() {
            apply(&mut self.v_end, order, &mut b.v3);
            apply(&mut self.omega_end, order, &mut b.v3);
        }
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
        if !self.v_end.is_empty() {
            apply(&mut self.v_end, order);
            apply(&mut self.omega_end, order);
        }
    }
}

/// Spare arrays for `Particles::permute_with`.
#[derive(Clone, Debug, Default)]
pub struct PermuteBuffers {
    v3: Vec<Vec3>,
    f64: Vec<f64>,
    u32: Vec<u32>,
}
