//! Two-phase finite-volume numerical wave tank with a floating, deforming ice sheet
//! (paper sections 2.1–2.3).
//!
//! Incompressible two-phase (VOF) Navier–Stokes on a moving, body-fitted 2D mesh: PISO (in
//! an optional PIMPLE outer loop) with Rhie–Chow face fluxes, a bounded MULES-type α step,
//! an AMG-preconditioned CG for the pressure, relaxation-zone waves, and the ice sheet as a
//! hole in the tank whose walls move with the solid.
//!
//! The executable (`src/main.rs`): `fluid-solver verify --out FILE [--quick]`,
//! `bench --out FILE`, `run CASE_DIR` and `couple CASE_DIR --out DIR` (the fluid participant
//! of `fsi run`).
//!
//! Case set-up:
//!
//! * [`config`]: the `[fluid.*]` and `[probes]` ([`config::probes`]) case sections,
//!   documented field by field (`[waves]` is in [`waves`], `[fluid.participant]` in
//!   [`coupling::participant`]).
//! * [`mesh`]: the polygonal mesh, the block mesher ([`mesh::blockmesh`]) and the interior
//!   mesh motion ([`mesh::motion`]).
//!
//! Numerics:
//!
//! * [`parallel`]: the thread team and the data-parallel loop helpers every module uses.
//! * [`fvm`]: finite-volume operators (face sums, gradients, face-to-cell reconstruction).
//! * [`linalg`]: CSR matrices on the mesh pattern, Gauss–Seidel, the AMG-preconditioned CG.
//! * [`solver`]: [`solver::Solver`], one time step of the flow (α, momentum, pressure),
//!   mesh motion fluxes and forces.
//!
//! Physics and drivers:
//!
//! * [`waves`]: Stokes waves and the relaxation zones.
//! * [`tank`]: the numerical wave tank (builder) and its run loop with checkpoints
//!   ([`tank::run`]).
//! * [`channel`]: the Turek–Hron channel (its solver, inflow, drag and lift).
//! * [`io`]: wave gauges, point probes and gauge records, VTK output, restart files.
//! * [`coupling`]: the participant API ([`coupling::interface`]) and the coupled fluid
//!   participant of `fsi run` ([`coupling::participant`]).
//!
//! Verification and benchmark:
//!
//! * [`verification`]: `fluid-solver verify` (cavity, dam break, still water, tank waves,
//!   GCL, forced heave) and the first-harmonic fits they use.
//! * [`bench`](mod@bench): `fluid-solver bench`, cost per cell and step of the paper tank.

#![warn(missing_docs)]
// Numerical kernels index several arrays by the same cell or face number.
#![allow(clippy::needless_range_loop)]

// case set-up
pub mod config;
pub mod mesh;

// numerics
pub mod fvm;
pub mod linalg;
pub mod parallel;
pub mod solver;

// physics and drivers
pub mod channel;
pub mod coupling;
pub mod io;
pub mod tank;
pub mod waves;

// verification and benchmark
pub mod bench;
pub mod verification;
