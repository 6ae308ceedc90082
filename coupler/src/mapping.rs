//! Coupling numerics: mapping (see the crate documentation).
