//! The DEM integrator: spheres, Hertz/Hooke normal contact, Mindlin tangential history, planar walls,
//! triangle-mesh walls, periodic axes, gravity; velocity Verlet as LIGGGHTS `fix nve/sphere`.
//!
//! `world` spells out the order of a time step; the force laws in `contact` are small functions over
//! plain data; all simulation state is plain data (`Clone`), so it can be copied and serialized.

pub mod contact;
pub mod exec;
pub mod forces;
pub mod geometry;
pub mod integrator;
pub mod material;
pub mod memory;
pub mod mesh;
pub mod neighbor;
pub mod particles;
pub mod scene;
pub mod walls;
pub mod world;
