//! Shared contract of the wave–ice co-simulation.
//!
//! * [`case`]: reading one participant's section of a case file (`cases/<name>/case.toml`),
//!   with errors that name the file, the line, the field and the value.
//! * [`report`]: the `results/verify/<area>.json` and `results/bench/<area>.json` writers.
//! * [`logging`]: one `tracing` set-up for every executable.
//!
//! The shared-memory transport (message types, schema version, service names, the
//! participant trait and driver) lives here too, so that a new solver needs this crate only.

pub mod case;
pub mod logging;
pub mod report;
