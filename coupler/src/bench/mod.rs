//! Benchmarks of the coupler: the transport's round trip ([`round_trip`]) and the coupled
//! runs timed by `coupler bench` ([`runs`]).

pub mod round_trip;
pub mod runs;
