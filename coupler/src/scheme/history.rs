//! The convergence history: `coupling_steps.csv` (a row per window, and the progress
//! line) and `coupling_iterations.csv` (a row per coupling iteration), written while the
//! fluid solves.

use super::CouplerError;
use super::timing::{Legs, WallTimes};
use crate::config::CouplingConfig;
use ipc_schema::checkpoint::{self, HistoryFile, HistoryLengths};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The two CSV files of the convergence history. Rows are kept and written while the
/// fluid solves (after its next solve command went out), not between a reply and the next
/// request.
pub(super) struct History {
    pub(super) steps: HistoryFile,
    pub(super) iterations: HistoryFile,
    pub(super) dir: PathBuf,
    pub(super) rows: Vec<IterationRow>,
    pub(super) window: Option<WindowRow>,
    /// For the progress line: end time, windows (`None`: adaptive), start of the loop.
    pub(super) end_time: f64,
    pub(super) windows: Option<u64>,
    pub(super) loop_start: Instant,
    /// Window and time at which this process's loop began (after a resume: the checkpoint's),
    /// for the estimate of the time left.
    pub(super) start: (u64, f64),
}

impl Drop for History {
    /// A run that stops early keeps the rows of its last iterations.
    fn drop(&mut self) {
        let _ = self.write_kept();
    }
}

/// One row of `coupling_iterations.csv`.
pub(super) struct IterationRow {
    pub(super) step: u64,
    pub(super) k: u32,
    pub(super) time: f64,
    pub(super) check: crate::convergence::ConvergenceCheck,
    pub(super) info: Option<crate::acceleration::AccelerationInfo>,
    pub(super) wall: WallTimes,
    pub(super) legs: Legs,
}

/// One row of `coupling_steps.csv` and the progress line.
pub(super) struct WindowRow {
    pub(super) step: u64,
    pub(super) time: f64,
    pub(super) dt: f64,
    pub(super) iterations: u32,
    pub(super) converged: bool,
    pub(super) relative: f64,
    pub(super) wall: WallTimes,
}

impl History {
    /// Creates the files, or (`resume`: their lengths at the checkpoint) cuts them back.
    pub(super) fn create(
        dir: &Path,
        config: &CouplingConfig,
        resume: Option<&HistoryLengths>,
    ) -> Result<History, CouplerError> {
        let io = |path: PathBuf| move |source| CouplerError::Io { path, source };
        std::fs::create_dir_all(dir).map_err(io(dir.to_path_buf()))?;
        let open = |name: &str, header: &str| -> Result<_, CouplerError> {
            let path = dir.join(name);
            match resume {
                None => HistoryFile::create(&path, header),
                Some(lengths) => checkpoint::resume_in(dir, name, lengths),
            }
            .map_err(io(path))
        };
        Ok(History {
            steps: open(
                "coupling_steps.csv",
                "step,time,dt,iterations,converged,relative_residual,wall_fluid_s,wall_solid_s,wall_numerics_s,wall_transport_s,wall_other_s,wall_total_s",
            )?,
            iterations: open(
                "coupling_iterations.csv",
                "step,iteration,time,residual_norm,reference_norm,relative_residual,converged,relaxation,qn_columns,qn_filtered,wall_fluid_s,wall_solid_s,wall_numerics_s,wall_transport_s,\
                 leg_f_send_us,leg_f_prev_wake_us,leg_f_prev_us,leg_f_wake_us,leg_f_in_us,leg_f_out_us,leg_f_back_us,\
                 leg_s_send_us,leg_s_wake_us,leg_s_in_us,leg_s_out_us,leg_s_back_us",
            )?,
            dir: dir.to_path_buf(),
            rows: Vec::new(),
            window: None,
            end_time: config.end_time,
            windows: config.min_dt().is_none().then(|| config.windows()),
            loop_start: Instant::now(),
            start: (0, 0.0),
        })
    }

    /// Writes the rows kept so far; after a window's row, flushes both files and prints the
    /// progress line.
    pub(super) fn write_kept(&mut self) -> Result<(), CouplerError> {
        for r in self.rows.drain(..) {
            let (it, legs, check, info) = (&r.wall, &r.legs, &r.check, r.info);
            writeln!(
                self.iterations,
                "{},{},{},{:e},{:e},{:e},{},{},{},{},{:e},{:e},{:e},{:e},\
                 {:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1}",
                r.step,
                r.k,
                r.time,
                check.residual_norm,
                check.reference_norm,
                check.relative,
                u8::from(check.converged),
                opt(info.and_then(|i| i.relaxation)),
                opt(info.and_then(|i| i.columns)),
                opt(info.and_then(|i| i.filtered)),
                it.fluid,
                it.solid,
                it.numerics,
                it.transport,
                legs.send[0],
                legs.f_prev_wake,
                legs.f_prev,
                legs.wake[0],
                legs.input[0],
                legs.output[0],
                legs.back[0],
                legs.send[1],
                legs.wake[1],
                legs.input[1],
                legs.output[1],
                legs.back[1],
            )
            .map_err(|e| CouplerError::Io {
                path: self.dir.clone(),
                source: e,
            })?;
        }
        let Some(w) = self.window.take() else {
            return Ok(());
        };
        let end = w.time + w.dt;
        let sw = &w.wall;
        writeln!(
            self.steps,
            "{},{end},{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            w.step,
            w.dt,
            w.iterations,
            u8::from(w.converged),
            w.relative,
            sw.fluid,
            sw.solid,
            sw.numerics,
            sw.transport,
            sw.other,
            sw.total()
        )
        .map_err(|e| self.err(e))?;
        self.steps.flush().map_err(|e| self.err(e))?;
        self.iterations.flush().map_err(|e| self.err(e))?;
        // A progress line on stdout for the supervisor (`fsi run`) to show.
        let elapsed = self.loop_start.elapsed().as_secs_f64();
        let (s0, t0) = self.start;
        let done = match self.windows {
            Some(n) => (w.step + 1 - s0) as f64 / (n - s0).max(1) as f64,
            None => (end - t0) / (self.end_time - t0),
        };
        println!(
            "progress time={end:.6} end={:.6} dt={} step={} windows={} iterations={} converged={} elapsed={elapsed:.1} remaining={:.1}",
            self.end_time,
            match self.windows {
                Some(_) => w.dt.to_string(),
                None => format!("{:.4e}", w.dt),
            },
            w.step + 1,
            self.windows.map_or("?".into(), |n| n.to_string()),
            w.iterations,
            u8::from(w.converged),
            elapsed / done - elapsed
        );
        let _ = std::io::stdout().flush();
        Ok(())
    }

    /// Writes the rows kept and returns the lengths of both files.
    pub(super) fn lengths(&mut self) -> Result<HistoryLengths, CouplerError> {
        self.write_kept()?;
        checkpoint::lengths([&mut self.steps, &mut self.iterations]).map_err(|e| self.err(e))
    }

    pub(super) fn err(&self, source: std::io::Error) -> CouplerError {
        CouplerError::Io {
            path: self.dir.clone(),
            source,
        }
    }
}

pub(super) fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}
