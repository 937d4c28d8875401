//! granular: event-driven molecular dynamics of heated granular gases (inelastic hard spheres
//! in a periodic box, heated by a white-noise thermostat), with the kinetic theory it is
//! measured against. The `granular` program runs scenes from the command line (README.md);
//! this library is the same code, for a physicist's own Rust: their own kicks, observables,
//! protocols or sweeps. The physics (the model, the protocol, the estimators, the theory) is
//! docs/physics.md; the design, and the layers the modules below keep, docs/design.md.
//!
//! # Three ways in
//!
//! **A scene, in memory.** A [`scene::Scene`] is everything that defines a run (a preset,
//! [`Scene::preset`](scene::Scene::preset), changed through its typed fields, or a TOML file);
//! [`run::run_in_memory`] runs all of its (seed, e) tasks on the scene's threads, writes
//! nothing and returns every task's typed result and their merge, the ensemble averages
//! against theory ([`run::EnsembleResult`], whose `summary` is `summary.json`'s type):
//!
//! ```no_run
//! # fn main() -> anyhow::Result<()> {
//! let mut scene = granular::scene::Scene::preset("quick")?;
//! scene.system.n = 2000;
//! scene.run.restitution = vec![0.9];
//! let run = granular::run::run_in_memory(&scene)?;
//! let r = &run.ensemble.summary.runs[0];
//! println!("e = {}: T_ss = {:?}, a2 = {} (theory {:?})", r.e, r.t_ss, r.a[0], r.theory.a);
//! # Ok(())
//! # }
//! ```
//!
//! [`run::run_scene`] is the same into a run directory (checkpoints, resume, job arrays, the
//! files and figures of `granular run`).
//!
//! **One task, step by step, with your own observables.** A [`run::TaskDriver`] owns one
//! task's state, dynamics and stages and follows the protocol a step at a time; it hands
//! every typed [`run::Sample`] (and every configuration snapshot due, and every finished
//! step) to a [`run::Observer`] of yours, which sees the whole state read-only and may stop the
//! task. [`run::run_in_memory_with`] gives each task of a scene its own observer
//! (`examples/scene_from_code.rs`).
//!
//! **An engine, with your own kicks.** Every engine implements [`dynamics::Dynamics`]: advance
//! a synchronised [`state::State`] exactly by h, every collision in time order, with counters
//! and errors common to all; between two calls you may change any velocity. The engines are
//! [`engine::Engine`] (the synchronised engine, for kicks every dt), [`engine::SweptEngine`]
//! (unheated runs), [`engine::FreeFlightEngine`] (the classic comparator) and [`dsmc::Dsmc`]
//! (the Boltzmann limit, velocities only), each built from the shared
//! [`collision::Physics`] and its own tuning. [`init::initial_state`] makes a state;
//! [`stages::Stages`] are the program's own per-step kick, centre-of-mass reset and moments
//! (on the CPU or the GPU), and [`observables`] turns moments into T and a2..a5
//! (`examples/custom_kick.rs`, `examples/heated_gas.rs`).
//!
//! # The modules
//!
//! Plain data: [`geometry`] (vectors, the periodic box), [`state`], [`collision`] (the
//! collision rule), [`philox`] (the counter-based random numbers that make every run
//! reproducible), [`noise`] (the law of the thermostat's xi), [`observables`], [`theory`]
//! (the Sonine hierarchy, T_ss, Haff's law), [`init`]. Engines and stages: [`engine`],
//! [`reference`](mod@reference) (a brute-force engine the tests compare with), [`dsmc`], [`stages`]. The
//! interface and the plain types: [`dynamics`], [`scene`], [`formats`] (every file's serde
//! type), [`snapshot`] (XYZ files), [`statistics`], [`chaos`] (molecular chaos measured: a
//! dynamics' collisions against the Boltzmann operator on the same velocities). Drivers:
//! [`run`], [`accuracy`] and [`density`] (the benchmarks `granular bench accuracy` and `bench
//! density`), `plot` (the figures) and `bench` (the performance benchmarks).
//!
//! Runs are reproducible bit for bit on a given build: the same scene gives the same files
//! whatever the thread count, a checkpoint and resume, or a job array's split (a build that
//! changes an engine's slot order may change the digits within the errors, the chaos of the
//! gas growing any last bit).
//!
//! # Features
//!
//! All on by default: `gpu` (the WGSL stages through wgpu), `plot` (the figures, plotters),
//! `cli` (the `granular` program's command line and progress bar, and the benchmarks of
//! `bench`). `cargo build --no-default-features` builds the core: engines, CPU stages,
//! scenes, runs (without figures), theory.

pub mod accuracy;
#[cfg(feature = "cli")]
pub mod bench;
pub mod chaos;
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
