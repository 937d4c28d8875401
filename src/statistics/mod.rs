//! The statistics of the program, plain functions of its samples and rows: a task's
//! steady-state averages and their batch-means errors ([`steady()`], [`mean_and_error`]), weighted least squares
//! ([`fit`]), the dt -> 0 extrapolation of `granular bench accuracy` ([`accuracy`]) and the
//! n -> 0 extrapolation of `granular bench density` ([`density`]). The run, the drivers that
//! run the series (`src/accuracy/`, `src/density/`) and the figures call them.

pub mod accuracy;
pub mod density;
pub mod fit;
pub mod steady;

pub use steady::{mean_and_error, over_seeds, steady};
