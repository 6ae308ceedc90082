//! Threading: the persistent thread team ([`team`]) and the data-parallel loop helpers built
//! on it (`for_each_par`, `par_map`, `par_columns`, `filled`, `max_par`, …), which run
//! serially below `PAR_MIN` (16 384) entries or on one thread.

mod loops;
pub mod team;

pub(crate) use loops::{PAR_MIN, blocks_if, parallel};
pub use loops::{filled, for_each_par, max_par, par_columns, par_copy, par_map, par_map_from};
