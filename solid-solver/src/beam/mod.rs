//! `beam-solver`: a geometrically exact plane beam as a second, swappable solid of the
//! coupled run (issue 21). The same sheet as the continuum solid ([`crate::solver`]), reduced
//! to its centreline: Reissner's beam (Timoshenko, shear correction 5/6), 3-node elements,
//! the continuum solid's Newmark / generalized-α integrator, gravity, the paper's drift
//! constraint; its interface is the sheet's outline, placed from the centreline by the
//! cross-section's rotation.
//!
//! * [`config`]: the `[beam]` case section, field by field.
//! * [`model`]: [`Beam`], the element, Newton, time integration, interface, probes.
//! * [`band`]: the band LU of its Newton and mass matrices.
//! * [`output`]: the beam as a [`crate::output::Recorded`] model, so that the solid's own
//!   writer gives it `points.csv`, `energy.csv`, `solid_*.vtu` + `solid.pvd`.
//! * [`verify`]: frequencies and the large-rotation cantilever for `beam-solver verify`.
//!
//! The executable is `src/bin/beam-solver.rs`.

pub mod band;
pub mod config;
pub mod model;
pub mod output;
pub mod verify;

pub use config::BeamConfig;
pub use model::{Beam, BeamError, State};
