//! Benchmarks of the coupler: the transport's round trip ([`round_trip`]), the coupled
//! runs timed by `coupler bench` ([`runs`]) and a coupled case in developed waves timed by
//! `fsi bench coupled` ([`coupled`]).

pub mod coupled;
pub mod round_trip;
pub mod runs;
