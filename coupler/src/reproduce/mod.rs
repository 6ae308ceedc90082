//! `fsi reproduce`: the study of Huang et al. (2019), issue 18.
//!
//! [`table`] reads Table 1 (`cases/huang2019/table1.toml`, the study's one source of its
//! physical quantities) and lists the runs it makes; [`generate`] writes each run's case
//! folder from it and the numerics of `cases/huang2019/template.toml`, and one folder per
//! wave condition for its companion run without ice.
//!
//! So far `fsi reproduce --generate-only` writes the case folders; running them, the
//! analysis with the companions and the report are still to come (issue 18).

pub mod generate;
pub mod table;
