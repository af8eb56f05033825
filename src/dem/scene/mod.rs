//! Scenes: the TOML scene file (see docs/scenes.md), the LAMMPS/LIGGGHTS
//! `write_data` reader (`data_file`), random non-overlapping placement (`generate`), the built-in
//! scenes, and the resolved, validated description (`Scene`) from which `World::new` builds the
//! simulation.
//!
//! `resolve` (the `scene` parameter) -> `load::parse_str` (TOML, `file` types) -> `validate::build`
//! (defaults, checks, data files, generation) -> `Scene`.
//!
//! Everything below `Scene` is plain data, already validated: radii > 0, Poisson ratios in (-1, 0.5),
//! restitution in (0, 1], friction >= 0, symmetric n x n pair matrices, unit wall normals,
//! material indices in range (0-based here; 1-based in the file, like LIGGGHTS atom types).

use crate::math::Vec3;

/// Normal contact law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NormalModel {
    /// Hertz with LIGGGHTS' restitution-derived damping (default).
    Hertz,
    /// Linear spring-dashpot as LIGGGHTS `model hooke`: stiffness from the characteristic velocity.
    Hooke { characteristic_velocity: f64 },
}

/// Tangential contact law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TangentialModel {
    /// Mindlin spring with contact history, tangential damping, Coulomb cap (LIGGGHTS `tangential history`).
    History,
    /// No tangential force (and, if nothing else produces torque, no rotation).
    None,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactOptions {
    pub normal: NormalModel,
    pub tangential: TangentialModel,
    /// Clamp the normal force at zero (LIGGGHTS `limitForce on`). Default false: the damped force may
    /// pull briefly at the end of a contact, which makes the restitution equal the input e.
    pub limit_force: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Domain {
    pub lo: Vec3,
    pub hi: Vec3,
    pub periodic: [bool; 3],
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MaterialSpec {
    pub youngs_modulus: f64,
    pub poisson_ratio: f64,
    pub density: f64,
}

/// Prescribed sinusoidal motion of a driven wall along its normal, added to the FMU input
/// `wall_velocity`: v(t) = amplitude * 2 pi frequency * cos(2 pi frequency t), i.e. the displacement is
/// amplitude * sin(2 pi frequency t).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Drive {
    pub amplitude: f64,
    pub frequency: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct WallSpec {
    /// A point on the plane.
    pub point: Vec3,
    /// Unit normal, pointing into the region where particles live.
    pub normal: Vec3,
    /// 0-based material index.
    pub material: usize,
    /// At most one wall is driven: it moves along its normal with `wall_velocity` (+ `drive`), and
    /// its normal force is the FMU output `wall_force`.
    pub driven: bool,
    pub drive: Option<Drive>,
}

/// The rigid motion of a mesh (vectors unit where they are directions).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum MeshMotion {
    Fixed,
    /// Constant velocity; a driven mesh adds `wall_velocity` along `direction` (zero otherwise).
    Translate {
        velocity: Vec3,
        direction: Vec3,
    },
    /// About the axis through `point` along `axis` (right-handed) at `omega` rad/s; a driven mesh adds
    /// `wall_angular_velocity`.
    Rotate {
        point: Vec3,
        axis: Vec3,
        omega: f64,
    },
    /// Displacement amplitude * sin(2 pi frequency t) along `direction`; a driven mesh adds
    /// `wall_velocity` along it.
    Oscillate {
        direction: Vec3,
        amplitude: f64,
        frequency: f64,
    },
}

/// A triangle mesh wall, read from its STL file, scaled and moved into place.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshSpec {
    /// The STL file, for messages.
    pub file: String,
    pub vertices: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    /// 0-based material index.
    pub material: usize,
    pub motion: MeshMotion,
    /// Moves with the FMU inputs (at most one driven mesh or wall).
    pub driven: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ParticleSpec {
    pub radius: f64,
    /// 0-based material index.
    pub material: usize,
    pub position: Vec3,
    pub velocity: Vec3,
    pub omega: Vec3,
}

/// A resolved, validated scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// Where it came from, for messages ("built-in scene 'bed'", or a file path).
    pub source: String,
    pub gravity: Vec3,
    pub domain: Domain,
    pub contact: ContactOptions,
    pub materials: Vec<MaterialSpec>,
    /// Symmetric n x n, n = materials.len().
    pub restitution: Vec<Vec<f64>>,
    /// Symmetric n x n.
    pub friction: Vec<Vec<f64>>,
    pub walls: Vec<WallSpec>,
    pub meshes: Vec<MeshSpec>,
    pub particles: Vec<ParticleSpec>,
}

mod builtin;
pub mod data_file;
mod error;
mod file;
pub mod generate;
mod load;
mod read;
mod validate;

pub use builtin::{embedded as builtin_text, BUILTIN_SCENES};
pub use error::SceneError;
pub use load::{load_file, parse_str, resolve};
pub use read::{read_regular, MAX_DATA_FILE_BYTES, MAX_SCENE_FILE_BYTES};
pub use validate::{Origin, DENSITY_TOLERANCE, MAX_PARTICLES};
