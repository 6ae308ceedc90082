//! Output and records: wave gauges and point probes ([`probes`]), VTK for ParaView
//! ([`vtk`]) and restart files ([`restart`]).

pub mod probes;
pub mod restart;
pub mod vtk;
