//! The fluid side of a coupled run: the participant API on a tank solver ([`interface`])
//! and the participant of `fsi run` over the coupler's transport ([`participant`]).

pub mod interface;
pub mod participant;
