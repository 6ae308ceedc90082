//! `fsi reproduce`: the study of Huang et al. (2019), issue 18.
//!
//! * [`table`] reads Table 1 (`cases/huang2019/table1.toml`, the study's one source of its
//!   physical quantities) and lists the runs it makes;
//! * [`generate`] writes each run's case folder from it and the numerics of
//!   `cases/huang2019/template.toml`, and one folder per wave condition for its companion
//!   run without ice;
//! * [`study`] is the plan: the levels (the study's resolution and the mesh study's
//!   others), their jobs and folders, and where each job stands on disk;
//! * [`run`] runs what has not finished, with the study's progress and time left;
//! * [`archive`] keeps the reduced outputs of every finished run in the repository
//!   (`docs/reproduction/runs/`), where the next checkout finds them done;
//! * [`report`] analyses the finished runs with their companions and writes
//!   `summary.json`, `report.md` and the figures.

pub mod archive;
pub mod generate;
pub mod report;
pub mod run;
pub mod study;
pub mod table;
