#![warn(missing_docs)]
//! Wave analysis (energy, R, T, overwash, vibration amplitude) and linear hydroelastic theory
//! (paper sections 3.1–3.3).

pub mod cases;
pub mod cli;
pub mod dispersion;
pub mod from_case;
pub mod plot;
pub mod run;
pub mod separation;
pub mod signal;
pub mod theory;
