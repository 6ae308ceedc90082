//! Coupling numerics: acceleration (see the crate documentation).
