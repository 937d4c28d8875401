//! granular: event-driven molecular dynamics of heated granular gases (inelastic hard spheres).
//!
//! See `README.md` for the physics, the commands and the design.
//!
//! Features (all on by default): `gpu` (the WGSL stages through wgpu), `plot` (the figures,
//! plotters), `cli` (the `granular` program's command line and progress bar, and the
//! benchmarks of [`mod@bench`]). `cargo build --no-default-features` builds the core: engines,
//! CPU stages, scenes, runs (without figures), theory.

pub mod accuracy;
#[cfg(feature = "cli")]
pub mod bench;
pub mod collision;
pub mod density;
pub mod dsmc;
pub mod dynamics;
pub mod engine;
pub mod formats;
pub mod geometry;
pub mod init;
pub mod noise;
pub mod observables;
pub mod philox;
#[cfg(feature = "plot")]
pub mod plot;
pub mod reference;
pub mod run;
pub mod scene;
pub mod snapshot;
pub mod stages;
pub mod state;
pub mod statistics;
pub mod theory;
