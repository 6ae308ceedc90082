//! Two-phase finite-volume numerical wave tank with a floating, deforming ice sheet
//! (paper sections 2.1–2.3).
// Numerical kernels index several arrays by the same cell or face number.
#![allow(clippy::needless_range_loop)]

pub mod api;
pub mod bench;
pub mod blockmesh;
pub mod cavity;
pub mod config;
pub mod dam_break;
pub mod forced_heave;
pub mod fvm;
pub mod gauge;
pub mod linalg;
pub mod mesh;
pub mod motion;
pub mod moving_mesh;
pub mod participant;
pub mod restart;
pub mod solver;
pub mod tank;
pub mod team;
pub mod verify;
pub mod vtk;
pub mod wave_tank;
pub mod waves;
