#![warn(missing_docs)]

//! Shared contract of the wave–ice co-simulation.
//!
//! * [`case`]: reading one participant's section of a case file (`cases/<name>/case.toml`),
//!   with errors that name the file and the field, and the line (syntax, type, unknown and
//!   missing fields) or the value and what is allowed (values out of range).
//! * [`report`]: the `results/verify/<area>.json` and `results/bench/<area>.json` writers.
//! * [`logging`]: one `tracing` set-up for every executable.
//! * [`messages`]: the versioned messages ([`SCHEMA_VERSION`], [`StepHeader`], [`Command`],
//!   handshake), [`geometry`]: the interface geometry of the handshake.
//! * [`transport`]: the iceoryx2 domain of a run ([`Link`]), service names
//!   `fsi/<run-id>/<role>/<channel>`, bounded waits with dead-peer checks, cleanup.
//! * [`checkpoint`]: restart checkpoints of a coupled run on disk (atomic files, the
//!   manifest, identity checks) and the resumable CSV-history writer.
//! * [`vtk`]: the one VTK writer (a 2D unstructured grid as `.vtu`, time series with their
//!   `.pvd`) that every participant's field output goes through.
//! * [`fuzz`]: bad-input variants of case files for the readers' property tests.
//! * [`participant`]: the [`Participant`] trait and the driver [`participant::run`] that a
//!   solver calls, and the coupler's side of the same protocol ([`ParticipantLink`]).
//!
//! A new solver needs only this crate: implement [`Participant`], then
//! `ipc_schema::participant::run(&mut solver, &ipc_schema::Link::from_env()?)`.

pub mod case;
pub mod checkpoint;
pub mod fuzz;
pub mod geometry;
pub mod logging;
pub mod messages;
pub mod participant;
pub mod report;
pub mod transport;
pub mod vtk;

pub use geometry::InterfaceGeometry;
pub use messages::{Command, Role, SCHEMA_VERSION, Status, StepHeader, flags, monotonic_ns};
pub use participant::{BoxError, Participant, ParticipantLink, Window};
pub use transport::{Link, TransportError};
