//! granular: event-driven molecular dynamics of heated granular gases (inelastic hard spheres).
//!
//! See `README.md` for the physics, the commands and the design.

pub mod collision;
pub mod geometry;
pub mod observables;
pub mod philox;
pub mod stages;
