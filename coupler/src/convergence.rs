//! Coupling numerics: convergence (see the crate documentation).
