//! Supervision of the three participant processes started by `fsi run`.
