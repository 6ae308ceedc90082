//! Coupling numerics: predictor (see the crate documentation).
