//! Verification entries of the coupling numerics (`./fsi verify coupling`): mapping and acceleration on problems with known answers.
