//! What every coupled fluid shares (the tank's [`super::participant::FluidParticipant`] and
//! the Turek–Hron channel's [`super::channel::ChannelParticipant`]): the interface solver,
//! the window's checkpoint and restore, the input check, the commit, the run folder's
//! history files and VTK series, and the restart checkpoint. A participant adds its own
//! histories, boundary conditions and window size around it.

use crate::coupling::interface::FluidInterface;
use crate::io::vtk::{self, Series};
use ipc_schema::checkpoint::{self, HistoryFile, HistoryLengths};
use ipc_schema::participant::Window;
use ipc_schema::{BoxError, InterfaceGeometry};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What a restart checkpoint holds of a coupled fluid: the start-of-window state, the
/// pressure hierarchy's aggregates (so that the solves go on bitwise as before), the VTK
/// series and the history files' lengths.
#[derive(Serialize, Deserialize)]
struct SavedState {
    state: crate::solver::State,
    amg_aggregates: Option<Vec<Vec<u32>>>,
    vtk: Vec<(f64, String)>,
    next_vtk: f64,
    files: HistoryLengths,
}

/// The shared part of a coupled fluid participant.
pub(crate) struct Core {
    /// The solver with its moving interface.
    pub(crate) fp: FluidInterface,
    /// The interface geometry of the handshake (validated).
    pub(crate) geometry: InterfaceGeometry,
    /// The run folder.
    pub(crate) out: PathBuf,
    /// The history files, in the order of `names`; open after [`Core::create_files`] or a
    /// resume.
    pub(crate) files: Vec<HistoryFile>,
    names: &'static [&'static str],
    checkpoint: crate::solver::State,
    vtk: Option<Series>,
    vtk_interval: f64,
    next_vtk: f64,
    solved: bool,
}

impl Core {
    /// The core of a participant writing the histories `names` and, every `vtk_interval` s
    /// (0: never), `fluid_<k>.vtu` into `out` (created). Fails if `out` cannot be created or
    /// the interface geometry is invalid.
    pub(crate) fn new(
        fp: FluidInterface,
        out: &Path,
        names: &'static [&'static str],
        vtk_interval: f64,
    ) -> Result<Core, BoxError> {
        std::fs::create_dir_all(out)?;
        let geometry = fp.interface();
        geometry.validate()?;
        Ok(Core {
            checkpoint: fp.save_state(),
            fp,
            geometry,
            out: out.to_path_buf(),
            files: Vec::new(),
            names,
            vtk: (vtk_interval > 0.0).then(|| Series::new(out, "fluid")),
            vtk_interval,
            next_vtk: 0.0,
            solved: false,
        })
    }

    /// Creates the history files with their `headers` (in the order of the names).
    pub(crate) fn create_files<'a>(
        &mut self,
        headers: impl IntoIterator<Item = &'a str>,
    ) -> std::io::Result<()> {
        self.files = self
            .names
            .iter()
            .zip(headers)
            .map(|(name, header)| HistoryFile::create(&self.out.join(name), header))
            .collect::<std::io::Result<_>>()?;
        Ok(())
    }

    /// Fails unless the history files are open.
    pub(crate) fn check_files(&self) -> std::io::Result<()> {
        if self.files.len() != self.names.len() {
            return Err(std::io::Error::other(
                "the history files are not open (no initialize or resume)",
            ));
        }
        Ok(())
    }

    /// The restart checkpoint's bytes at the window start, with the outputs' positions.
    pub(crate) fn save_state(&mut self) -> Result<Vec<u8>, BoxError> {
        checkpoint::encode(&SavedState {
            state: self.fp.save_state(),
            amg_aggregates: self.fp.solver.amg_aggregates(),
            vtk: self
                .vtk
                .as_ref()
                .map(|v| v.files().to_vec())
                .unwrap_or_default(),
            next_vtk: self.next_vtk,
            files: checkpoint::lengths(&mut self.files)?,
        })
    }

    /// Restores a restart checkpoint of `window` (fields, mesh, AMG aggregates) and reopens
    /// the outputs at its positions. Fails on a checkpoint of another window or of fields of
    /// other sizes than this mesh's.
    pub(crate) fn load_state(&mut self, window: &Window, bytes: &[u8]) -> Result<(), BoxError> {
        let mut saved: SavedState =
            checkpoint::decode(bytes, |s: &SavedState| s.state.time, window)?;
        if !crate::io::restart::fits(&saved.state, &self.fp.solver) {
            return Err("the checkpoint's fields have other sizes than this mesh".into());
        }
        self.fp.restore_state(&saved.state);
        if let Some(aggregates) = saved.amg_aggregates.take() {
            self.fp.solver.use_amg_aggregates(aggregates);
        }
        self.checkpoint = saved.state;
        if self.vtk.is_some() {
            self.vtk = Some(Series::resume(&self.out, "fluid", saved.vtk));
        }
        self.next_vtk = saved.next_vtk;
        self.files = self
            .names
            .iter()
            .map(|name| checkpoint::resume_in(&self.out, name, &saved.files))
            .collect::<std::io::Result<_>>()?;
        self.solved = false;
        Ok(())
    }

    /// Keeps the start of the window being iterated.
    pub(crate) fn write_checkpoint(&mut self) {
        self.checkpoint = self.fp.save_state();
    }

    /// Back to the window's start before its next coupling iteration.
    pub(crate) fn restore_checkpoint(&mut self) {
        // the checkpoint of the window being iterated is where every solve starts from:
        // nothing to do until that solve (and no advance before it)
        if !self.fp.starts_from(&self.checkpoint) {
            self.fp.restore_state(&self.checkpoint);
        }
        self.solved = false;
    }

    /// Sets the interface motion of the coupler's input, `[d | v]` at every point.
    pub(crate) fn set_motion(&mut self, input: &[f64]) -> Result<(), BoxError> {
        let n = 2 * self.fp.n_points();
        if input.len() != 2 * n {
            return Err(format!(
                "fluid input: expected {} values ([d | v] at {} points), got {}",
                2 * n,
                n / 2,
                input.len()
            )
            .into());
        }
        self.fp.set_interface_motion(&input[..n], &input[n..])?;
        Ok(())
    }

    /// The window is solved: it may be advanced.
    pub(crate) fn solved(&mut self) {
        self.solved = true;
    }

    /// Commits the solved window. Fails if it was not solved.
    pub(crate) fn advance(&mut self) -> Result<(), BoxError> {
        if !self.solved {
            return Err("advance without a solved time window".into());
        }
        self.solved = false;
        self.fp.advance();
        Ok(())
    }

    /// Writes `fluid_<k>.vtu` when one is due at the solver's time; returns its k.
    pub(crate) fn write_vtk_if_due(&mut self) -> std::io::Result<Option<usize>> {
        let s = &self.fp.solver;
        let t = s.state.time;
        let Some(v) = &mut self.vtk else {
            return Ok(None);
        };
        if t < self.next_vtk * (1.0 - 1e-9) {
            return Ok(None);
        }
        v.write(t, &vtk::vtu(s))?;
        while self.next_vtk <= t * (1.0 + 1e-9) {
            self.next_vtk += self.vtk_interval;
        }
        Ok(Some(v.len() - 1))
    }

    /// The last VTK file, at the end of the run.
    pub(crate) fn finalize(&mut self) -> std::io::Result<()> {
        if let Some(v) = &mut self.vtk {
            let s = &self.fp.solver;
            v.write(s.state.time, &vtk::vtu(s))?;
        }
        Ok(())
    }
}
