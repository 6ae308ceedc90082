//! Histories and fields of a run of any solid model ([`Recorded`]: the continuum solid, the
//! beam): `points.csv` (probe displacement and velocity every step),
//! `energy.csv` (kinetic, strain, external work, total every step), and VTK
//! (`solid_<k>.vtu` per output time plus `solid.pvd`) with displacement, velocity and Cauchy
//! stress at the nodes of the biquadratic cells, for ParaView.
//!
//! Every row is flushed when written, so a run that stops keeps all its history.

use crate::solver::{Energies, Solid, State};
use ipc_schema::checkpoint::{self, HistoryFile, HistoryLengths};
use ipc_schema::vtk::{CellType, Data, Grid, Series};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writers of one run folder.
pub struct Output {
    dir: PathBuf,
    points: HistoryFile,
    energy: HistoryFile,
    vtk: Series,
}

/// What a restart checkpoint keeps of an [`Output`]: the history files' lengths and the
/// VTK files written.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct OutputState {
    /// Length in bytes of `points.csv` and `energy.csv`, by file name.
    pub files: HistoryLengths,
    /// Time (s) and file name of each `solid_<k>.vtu` written (the entries of `solid.pvd`).
    pub vtk: Vec<(f64, String)>,
}

/// A structural model whose run folder [`Output`] writes: the continuum [`Solid`] and the
/// [`crate::beam::Beam`] (a new solid implements this to get the same files).
pub trait Recorded {
    /// The model's state (time, step, fields).
    type State;
    /// Names of the probes, the column prefixes of `points.csv`.
    fn probe_names(&self) -> Vec<String>;
    /// `[ux, uy, vx, vy]` at each probe.
    fn probe_values(&self, state: &Self::State) -> Vec<[f64; 4]>;
    /// Kinetic and strain energy and external work.
    fn energies(&mut self, state: &Self::State) -> Energies;
    /// Time (s) and committed steps of `state`.
    fn time_and_step(state: &Self::State) -> (f64, usize);
    /// The `.vtu` text of `state` ([`ipc_schema::vtk::Grid::vtu`]).
    fn vtu(&self, state: &Self::State) -> String;
}

impl Output {
    /// Creates `dir` and the CSV files with their headers.
    pub fn create<M: Recorded>(dir: &Path, model: &M) -> std::io::Result<Output> {
        std::fs::create_dir_all(dir)?;
        let mut header = String::from("time");
        for name in model.probe_names() {
            for c in ["ux", "uy", "vx", "vy"] {
                header.push_str(&format!(",{name}_{c}"));
            }
        }
        let points = HistoryFile::create(&dir.join("points.csv"), &header)?;
        let energy = HistoryFile::create(
            &dir.join("energy.csv"),
            "time,step,kinetic,strain,external_work,total",
        )?;
        Ok(Output {
            dir: dir.to_path_buf(),
            points,
            energy,
            vtk: Series::new(dir, "solid"),
        })
    }

    /// Reopens the files of `dir` cut back to a checkpoint's `saved` state.
    pub fn resume(dir: &Path, saved: OutputState) -> std::io::Result<Output> {
        Ok(Output {
            dir: dir.to_path_buf(),
            points: checkpoint::resume_in(dir, "points.csv", &saved.files)?,
            energy: checkpoint::resume_in(dir, "energy.csv", &saved.files)?,
            vtk: Series::resume(dir, "solid", saved.vtk),
        })
    }

    /// The state a restart checkpoint keeps (the files flushed).
    pub fn save_state(&mut self) -> std::io::Result<OutputState> {
        Ok(OutputState {
            files: checkpoint::lengths([&mut self.points, &mut self.energy])?,
            vtk: self.vtk.files().to_vec(),
        })
    }

    /// Appends one row to each history.
    pub fn history<M: Recorded>(&mut self, model: &mut M, state: &M::State) -> std::io::Result<()> {
        let (time, step) = M::time_and_step(state);
        let mut row = format!("{time:.9e}");
        for v in model.probe_values(state) {
            for c in v {
                row.push_str(&format!(",{c:.9e}"));
            }
        }
        writeln!(self.points, "{row}")?;
        self.points.flush()?;
        let e = model.energies(state);
        writeln!(
            self.energy,
            "{time:.9e},{step},{:.12e},{:.12e},{:.12e},{:.12e}",
            e.kinetic,
            e.strain,
            e.external_work,
            e.total()
        )?;
        self.energy.flush()
    }

    /// Writes `solid_<k>.vtu` of `state` and rewrites `solid.pvd`.
    pub fn vtk<M: Recorded>(&mut self, model: &M, state: &M::State) -> std::io::Result<()> {
        let (time, _) = M::time_and_step(state);
        self.vtk.write(time, &model.vtu(state))
    }

    /// The run folder written into.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl Recorded for Solid {
    type State = State;
    fn probe_names(&self) -> Vec<String> {
        self.probes().iter().map(|p| p.name.clone()).collect()
    }
    fn probe_values(&self, state: &State) -> Vec<[f64; 4]> {
        Solid::probe_values(self, state)
    }
    fn energies(&mut self, state: &State) -> Energies {
        Solid::energies(self, state)
    }
    fn time_and_step(state: &State) -> (f64, usize) {
        (state.time, state.step)
    }
    fn vtu(&self, state: &State) -> String {
        vtu(self, state)
    }
}

/// VTK_BIQUADRATIC_QUAD node order (corners, mid-sides, centre) in the tensor order a = 3j+i.
const VTK_ORDER: [usize; 9] = [0, 2, 8, 6, 1, 5, 7, 3, 4];

fn vtu(solid: &Solid, state: &State) -> String {
    let mesh = solid.mesh();
    let stress = solid.nodal_stress(&state.u);
    let connectivity: Vec<usize> = mesh
        .elements
        .iter()
        .flat_map(|e| VTK_ORDER.map(|k| e[k]))
        .collect();
    let pairs = |v: &[f64]| -> Vec<[f64; 2]> { v.chunks(2).map(|c| [c[0], c[1]]).collect() };
    let (u, v) = (pairs(&state.u), pairs(&state.v));
    let sigma: Vec<Vec<f64>> = (0..3)
        .map(|k| stress.iter().map(|s| s[k]).collect())
        .collect();
    Grid::uniform(&mesh.nodes, &connectivity, 9, CellType::BiquadraticQuad).vtu(
        &[
            Data::Vector("displacement", &u),
            Data::Vector("velocity", &v),
            Data::Scalar("sigma_xx", &sigma[0]),
            Data::Scalar("sigma_yy", &sigma[1]),
            Data::Scalar("sigma_xy", &sigma[2]),
        ],
        &[],
    )
}
