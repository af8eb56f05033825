//! Infinite planar walls, contacting like LIGGGHTS `fix wall/gran ... primitive`: R* = r, m* = m,
//! Y* and G* from the particle's and the wall's materials. One wall may be driven along its normal.

use crate::dem::scene::{Drive, WallSpec};
use crate::math::Vec3;

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wall {
    /// A point on the plane at the start.
    pub point0: Vec3,
    /// Unit normal, pointing to the particles' side.
    pub normal: Vec3,
    pub material: u32,
    pub driven: bool,
    pub drive: Option<Drive>,
    /// Displacement along the normal since the start (driven wall only).
    pub offset: f64,
    /// Current velocity along the normal.
    pub velocity: f64,
    /// n . point0, cached plane constant at offset 0.
    pub plane0: f64,
}

impl Wall {
    pub fn new(spec: &WallSpec) -> Wall {
        let normal = spec.normal.normalize();
        Wall {
            point0: spec.point,
            normal,
            material: spec.material as u32,
            driven: spec.driven,
            drive: spec.drive,
            offset: 0.0,
            velocity: 0.0,
            plane0: normal.dot(&spec.point),
        }
    }

    /// Signed distance of a point from the plane (positive on the particles' side).
    #[inline(always)]
    pub fn distance(&self, x: &Vec3) -> f64 {
        self.normal.dot(x) - self.plane0 - self.offset
    }

    /// Velocity of the wall as a vector.
    #[inline(always)]
    pub fn velocity_vector(&self) -> Vec3 {
        self.normal * self.velocity
    }

    /// Scene drive velocity at time t (0 without a drive).
    pub fn drive_velocity(&self, t: f64) -> f64 {
        match self.drive {
            Some(d) => {
                let w = 2.0 * std::f64::consts::PI * d.frequency;
                d.amplitude * w * (w * t).cos()
            }
            None => 0.0,
        }
    }

    /// Scene drive displacement at time t.
    pub fn drive_displacement(&self, t: f64) -> f64 {
        match self.drive {
            Some(d) => d.amplitude * (2.0 * std::f64::consts::PI * d.frequency * t).sin(),
            None => 0.0,
        }
    }

    /// Advance a driven wall from t to t + dt: input velocity `input` (constant over the step) plus the
    /// exact displacement of the drive. Sets `velocity` to the velocity at t + dt.
    pub fn advance(&mut self, input: f64, t: f64, dt: f64) {
        if !self.driven {
            return;
        }
        self.offset += input * dt + (self.drive_displacement(t + dt) - self.drive_displacement(t));
        self.velocity = input + self.drive_velocity(t + dt);
    }
}
