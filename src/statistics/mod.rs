//! The fits of the benchmark series, plain functions of their rows: weighted least squares
//! ([`fit`]), the dt -> 0 extrapolation of `granular bench accuracy` ([`accuracy`]) and the
//! n -> 0 extrapolation of `granular bench density` ([`density`]). The drivers that run the
//! series (`src/accuracy/`, `src/density/`) and the figures both call them.

pub mod accuracy;
pub mod density;
pub mod fit;
