//! The coupler's side of restart checkpoints ([`ipc_schema::checkpoint`]): what it saves of
//! its own (`coupler.json`: the window, the interface state, the predictor's and the
//! acceleration's histories, the window-size controller, the history-file lengths), when
//! it saves (every `coupling.checkpoint_interval` of simulated time, at the end, and when
//! stopped by SIGINT or SIGTERM), and the stop request of those signals.

use crate::predictor::Predictor;
use ipc_schema::checkpoint::{self, CheckpointError, HistoryLengths, Manifest};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI32, Ordering};

/// The coupler's state at the start of a window (`coupler.json`). JSON numbers are written
/// shortest-exact and read back exactly (serde_json's `float_roundtrip`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CouplerState {
    /// The window to solve next (0-based).
    pub step: u64,
    /// Its start time, s.
    pub time: f64,
    /// Its size, s (the adaptive controller's choice; `coupling.dt` with fixed windows).
    pub dt: f64,
    /// The interface state `[d | v]` at the solid nodes that the window starts from: the
    /// displacements (m), then the velocities (m/s), 2 per node each.
    pub x: Vec<f64>,
    /// The predictor with its history of converged windows.
    pub predictor: Predictor,
    /// [`crate::acceleration::Acceleration::name`] of the run's acceleration.
    pub acceleration: String,
    /// Its configuration, `coupling.acceleration` in `Debug` form (empty in checkpoints
    /// written before it was recorded): a resume restores the state only into the same one.
    #[serde(default)]
    pub acceleration_config: String,
    /// Its history ([`crate::acceleration::Acceleration::save_state`]).
    pub acceleration_state: serde_json::Value,
    /// Coupling iterations since t = 0, for the run's summary.
    pub iterations: u64,
    /// Most coupling iterations of one window since t = 0.
    pub max_iterations_in_a_window: u32,
    /// Windows not converged since t = 0.
    pub non_converged_windows: u64,
    /// Lengths of `coupling_steps.csv` and `coupling_iterations.csv`.
    pub files: HistoryLengths,
}

impl CouplerState {
    /// Its file name in a checkpoint folder.
    pub const FILE: &'static str = "coupler.json";

    /// Writes [`FILE`](Self::FILE) into the checkpoint folder `dir`, atomically (a crash
    /// leaves the old file or the new one).
    ///
    /// # Errors
    /// [`CheckpointError::Format`] if the state does not encode, [`CheckpointError::Io`] if
    /// the file cannot be written.
    pub fn write(&self, dir: &Path) -> Result<(), CheckpointError> {
        let text = serde_json::to_string(self).map_err(|e| CheckpointError::Format {
            path: dir.join(Self::FILE),
            what: e.to_string(),
        })?;
        checkpoint::write_atomic(&dir.join(Self::FILE), text.as_bytes())
    }

    /// Reads [`FILE`](Self::FILE) from the checkpoint folder `dir`.
    ///
    /// # Errors
    /// [`CheckpointError::Io`] if it cannot be read, [`CheckpointError::Format`] if it is not
    /// a coupler state.
    pub fn read(dir: &Path) -> Result<CouplerState, CheckpointError> {
        let path = dir.join(Self::FILE);
        let text = std::fs::read_to_string(&path).map_err(|source| CheckpointError::Io {
            action: "read",
            path: path.clone(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| CheckpointError::Format {
            path,
            what: e.to_string(),
        })
    }
}

/// Where and how often a run writes checkpoints, and the one it resumes from.
#[derive(Debug, Clone)]
pub struct Checkpoints {
    /// `<run>/checkpoints`.
    pub root: PathBuf,
    /// `coupling.checkpoint_interval`, s (> 0).
    pub interval: f64,
    /// [`checkpoint::case_fingerprint`] of the case being run.
    pub case: u64,
    /// The checkpoint to resume from, already checked against the case.
    pub resume: Option<Manifest>,
    /// [`checkpoint::numerics_fingerprint`] of the case being run.
    pub numerics: u64,
    /// Resume from participant states of another build too (`--any-build`).
    pub any_build: bool,
    /// Simulated time of the next periodic checkpoint, s.
    next: f64,
}

impl Checkpoints {
    /// Checkpoints under `out/checkpoints` every `interval` s of the case `case_text`;
    /// `resume`: go on from the last complete one (refused if it is of another case).
    pub fn new(
        out: &Path,
        interval: f64,
        case_text: &str,
        resume: bool,
    ) -> Result<Checkpoints, CheckpointError> {
        let root = out.join("checkpoints");
        let resume = if resume {
            let m = Manifest::read(&root)?;
            m.check_case(&root, case_text)?;
            Some(m)
        } else {
            None
        };
        let start = resume.as_ref().map_or(0.0, |m| m.time);
        let mut c = Checkpoints {
            root,
            interval,
            case: checkpoint::case_fingerprint(case_text),
            numerics: checkpoint::numerics_fingerprint(case_text),
            any_build: false,
            resume,
            next: 0.0,
        };
        c.schedule_after(start);
        Ok(c)
    }

    /// Whether a periodic checkpoint is due at the start of a window at `time` (s) of size
    /// `dt`.
    pub fn due(&self, time: f64, dt: f64) -> bool {
        time >= self.next - 1e-9 * dt
    }

    /// The next periodic checkpoint comes after `time`.
    pub fn schedule_after(&mut self, time: f64) {
        let k = (time / self.interval).floor() + 1.0;
        self.next = k * self.interval;
        if self.next - time < 1e-9 * self.interval {
            self.next += self.interval;
        }
    }

    /// Whether the run resumes with other coupling numerics than the checkpoint's run
    /// ([`checkpoint::NUMERICS_CHANGES`]): it then starts its windows, predictor and (if
    /// that changed) acceleration afresh from the checkpoint's state.
    pub fn numerics_changed(&self) -> bool {
        self.resume
            .as_ref()
            .is_some_and(|m| m.numerics != self.numerics)
    }

    /// The folder of the checkpoint at the start of window `step`.
    pub fn dir(&self, step: u64) -> PathBuf {
        checkpoint::step_dir(&self.root, step)
    }

    /// Makes the complete checkpoint of window `step` the last one.
    pub fn publish(&self, step: u64, time: f64) -> Result<(), CheckpointError> {
        Manifest {
            step,
            time,
            schema: ipc_schema::SCHEMA_VERSION,
            case: self.case,
            numerics: self.numerics,
            dir: checkpoint::step_dir(Path::new(""), step)
                .display()
                .to_string(),
        }
        .publish(&self.root)
    }
}

/// The signal that asked the run to stop (0: none).
static STOP: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_stop(sig: libc::c_int) {
    STOP.store(sig, Ordering::SeqCst);
}

/// SIGINT and SIGTERM ask the time loop to stop at the next window's start, after a
/// checkpoint, instead of ending the process.
pub fn stop_on_signals() {
    let handler = on_stop as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only stores into an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

/// The signal that asked for a stop, if one did.
pub fn stop_requested() -> Option<i32> {
    let s = STOP.load(Ordering::SeqCst);
    (s != 0).then_some(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodic_checkpoints_come_at_multiples_of_the_interval() {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        let mut c = Checkpoints::new(&dir, 0.02, "[coupling]\n", false).unwrap();
        let dt = 0.005;
        let mut at = Vec::new();
        for step in 0..13u64 {
            let t = step as f64 * dt;
            if c.due(t, dt) {
                at.push(step);
                c.schedule_after(t);
            }
        }
        assert_eq!(at, [4, 8, 12]);
        let e = Checkpoints::new(&dir, 0.02, "[coupling]\n", true).unwrap_err();
        assert!(e.to_string().contains("no complete checkpoint"), "{e}");
    }
}
