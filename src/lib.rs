//! granular: event-driven molecular dynamics of heated granular gases (inelastic hard spheres).
//!
//! See `README.md` for the physics, the commands and the design.

pub mod accuracy;
pub mod bench;
pub mod collision;
pub mod engine;
pub mod geometry;
pub mod init;
pub mod observables;
pub mod philox;
pub mod plot;
pub mod reference;
pub mod run;
pub mod scene;
pub mod snapshot;
pub mod stages;
pub mod state;
pub mod theory;
