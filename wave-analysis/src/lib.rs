//! Wave analysis (energy, R, T, overwash, vibration amplitude) and linear hydroelastic theory
//! (paper sections 3.1–3.3).

pub mod dispersion;
pub mod separation;
pub mod signal;
pub mod theory;
