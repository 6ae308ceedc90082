//! Coupler of the wave–ice co-simulation (paper section 2.5) and the `fsi` supervisor.
//!
//! The numerics (acceleration, convergence measures, mapping, predictors) import no
//! transport and are unit-tested in memory; the time loop and the supervisor use them.

pub mod acceleration;
pub mod agreement;
pub mod bench;
pub mod config;
pub mod convergence;
pub mod mapping;
pub mod predictor;
pub mod reproduce;
pub mod restart;
pub mod scheme;
pub mod supervisor;
pub mod verify;
