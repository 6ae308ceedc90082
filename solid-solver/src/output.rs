//! Histories and fields of a run: `points.csv` (probe displacement and velocity every step),
//! `energy.csv` (kinetic, strain, external work, total every step), and VTK
//! (`solid_<k>.vtu` per output time plus `solid.pvd`) with displacement, velocity and Cauchy
//! stress at the nodes of the biquadratic cells, for ParaView.
//!
//! Every row is flushed when written, so a run that stops keeps all its history.

use crate::solver::{Solid, State};
use ipc_schema::checkpoint::{self, HistoryFile, HistoryLengths};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writers of one run folder.
pub struct Output {
    dir: PathBuf,
    points: HistoryFile,
    energy: HistoryFile,
    vtk: Vec<(f64, String)>,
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

impl Output {
    /// Creates `dir` and the CSV files with their headers.
    pub fn create(dir: &Path, solid: &Solid) -> std::io::Result<Output> {
        std::fs::create_dir_all(dir)?;
        let mut header = String::from("time");
        for p in solid.probes() {
            for c in ["ux", "uy", "vx", "vy"] {
                header.push_str(&format!(",{}_{c}", p.name));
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
            vtk: Vec::new(),
        })
    }

    /// Reopens the files of `dir` cut back to a checkpoint's `saved` state.
    pub fn resume(dir: &Path, saved: OutputState) -> std::io::Result<Output> {
        Ok(Output {
            dir: dir.to_path_buf(),
            points: checkpoint::resume_in(dir, "points.csv", &saved.files)?,
            energy: checkpoint::resume_in(dir, "energy.csv", &saved.files)?,
            vtk: saved.vtk,
        })
    }

    /// The state a restart checkpoint keeps (the files flushed).
    pub fn save_state(&mut self) -> std::io::Result<OutputState> {
        Ok(OutputState {
            files: checkpoint::lengths([&mut self.points, &mut self.energy])?,
            vtk: self.vtk.clone(),
        })
    }

    /// Appends one row to each history.
    pub fn history(&mut self, solid: &mut Solid, state: &State) -> std::io::Result<()> {
        let mut row = format!("{:.9e}", state.time);
        for v in solid.probe_values(state) {
            for c in v {
                row.push_str(&format!(",{c:.9e}"));
            }
        }
        writeln!(self.points, "{row}")?;
        self.points.flush()?;
        let e = solid.energies(state);
        writeln!(
            self.energy,
            "{:.9e},{},{:.12e},{:.12e},{:.12e},{:.12e}",
            state.time,
            state.step,
            e.kinetic,
            e.strain,
            e.external_work,
            e.total()
        )?;
        self.energy.flush()
    }

    /// Writes `solid_<k>.vtu` of `state` and rewrites `solid.pvd`.
    pub fn vtk(&mut self, solid: &Solid, state: &State) -> std::io::Result<()> {
        let name = format!("solid_{:05}.vtu", self.vtk.len());
        write_vtu(&self.dir.join(&name), solid, state)?;
        self.vtk.push((state.time, name));
        let mut pvd = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
        );
        for (t, f) in &self.vtk {
            pvd.push_str(&format!(
                "<DataSet timestep=\"{t:.9e}\" group=\"\" part=\"0\" file=\"{f}\"/>\n"
            ));
        }
        pvd.push_str("</Collection>\n</VTKFile>\n");
        std::fs::write(self.dir.join("solid.pvd"), pvd)
    }

    /// The run folder written into.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

/// VTK_BIQUADRATIC_QUAD node order (corners, mid-sides, centre) in the tensor order a = 3j+i.
const VTK_ORDER: [usize; 9] = [0, 2, 8, 6, 1, 5, 7, 3, 4];

fn write_vtu(path: &Path, solid: &Solid, state: &State) -> std::io::Result<()> {
    let mesh = solid.mesh();
    let stress = solid.nodal_stress(&state.u);
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\">\n");
    s.push_str(&format!(
        "<UnstructuredGrid>\n<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n",
        mesh.n_nodes(),
        mesh.elements.len()
    ));
    s.push_str(
        "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
    );
    for p in &mesh.nodes {
        s.push_str(&format!("{:.9e} {:.9e} 0\n", p[0], p[1]));
    }
    s.push_str("</DataArray>\n</Points>\n<Cells>\n");
    s.push_str("<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for e in &mesh.elements {
        let ids: Vec<String> = VTK_ORDER.iter().map(|&k| e[k].to_string()).collect();
        s.push_str(&ids.join(" "));
        s.push('\n');
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for k in 1..=mesh.elements.len() {
        s.push_str(&format!("{}\n", 9 * k));
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for _ in &mesh.elements {
        s.push_str("28\n");
    }
    s.push_str("</DataArray>\n</Cells>\n<PointData Vectors=\"displacement\">\n");
    for (name, v) in [("displacement", &state.u), ("velocity", &state.v)] {
        s.push_str(&format!(
            "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"3\" format=\"ascii\">\n"
        ));
        for n in 0..mesh.n_nodes() {
            s.push_str(&format!("{:.9e} {:.9e} 0\n", v[2 * n], v[2 * n + 1]));
        }
        s.push_str("</DataArray>\n");
    }
    for (k, name) in ["sigma_xx", "sigma_yy", "sigma_xy"].iter().enumerate() {
        s.push_str(&format!(
            "<DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">\n"
        ));
        for st in &stress {
            s.push_str(&format!("{:.9e}\n", st[k]));
        }
        s.push_str("</DataArray>\n");
    }
    s.push_str("</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    std::fs::write(path, s)
}
