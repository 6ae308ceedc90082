//! St. Venant–Kirchhoff solid solver for the floating ice sheet (paper section 2.4).
//!
//! Total Lagrangian finite elements on a meshed rectangle (optionally minus a disc cutting its
//! left end, for the Turek–Hron flag on its cylinder): 9-node biquadratic quadrilaterals with
//! 3x3 Gauss integration (no shear locking for the 100 x 4 ice mesh), plane strain or plane
//! stress, implicit Newmark / generalized-α dynamics or a static load ramp, Newton with the
//! consistent tangent and a sparse Cholesky (LU fallback) whose symbolic factorization is
//! done once and reused.
//!
//! The executable (`src/main.rs`): `solid-solver run CASE_DIR [--out DIR]` (standalone, under
//! prescribed loads), `verify --out FILE [--quick]`, `bench --out FILE`, and
//! `couple CASE_DIR --out DIR` (alias `participate`; the solid participant of `fsi run`).
//!
//! * [`config`]: the `[solid]` case section, documented field by field.
//! * [`mesh`], [`element`], [`sparse`], [`envelope`]: discretization and linear algebra (the
//!   blocked envelope Cholesky factorizes the narrow-banded ice-sheet matrices).
//! * [`solver`]: [`Solid`], the participant API (interface geometry, nodal forces, save and
//!   restore, solve a step, advance).
//! * [`output`], [`run`]: histories and VTK of any solid model ([`output::Recorded`]), and
//!   the standalone run of a case.
//! * [`modal`], [`verify`], [`bench`](mod@bench): natural frequencies, the verification cases and the
//!   benchmark.

// Index loops over DOFs, nodes and tensor components mirror the equations they implement.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod beam;
pub mod bench;
pub mod config;
pub mod element;
pub mod envelope;
pub mod expr;
pub mod mesh;
pub mod modal;
pub mod output;
pub mod run;
pub mod solver;
pub mod sparse;
pub mod verify;

pub use config::SolidConfig;
pub use solver::{Energies, FailedSolve, Solid, SolidError, State, StepReport};
