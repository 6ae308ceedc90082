//! The fluid side of a coupled run: [`interface::FluidInterface`], the tank solver with its
//! moving interface (no transport), and [`participant::FluidParticipant`], the participant
//! of `fsi run` over the coupler's transport; [`channel::ChannelParticipant`], the fluid of
//! the Turek–Hron FSI cases; both are built on `core` (the window's checkpoint and restore,
//! the input check, the commit, the history files and VTK series, the restart checkpoint).

pub mod channel;
mod core;
pub mod interface;
pub mod participant;
