//! Histories and fields of a beam run, laid out as the continuum solid's
//! ([`crate::output`]): `points.csv` (`time`, then `<probe>_ux, _uy, _vx, _vy` per probe, so
//! `wave-analysis` reads it unchanged), `energy.csv` (`time,step,kinetic,strain,
//! external_work,total`), and `solid_<k>.vtu` + `solid.pvd`: the sheet drawn as one quad per
//! node interval between its bottom and top points (placed by the section rotation), with
//! displacement, velocity, rotation and the section resultants (axial force, shear force,
//! bending moment, interpolated to the nodes) as point data. Rows are flushed as written.

use super::model::{Beam, NDOF, State};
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
    pub fn create(dir: &Path, beam: &Beam) -> std::io::Result<Output> {
        std::fs::create_dir_all(dir)?;
        let mut header = String::from("time");
        for p in beam.probes() {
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
    pub fn history(&mut self, beam: &mut Beam, state: &State) -> std::io::Result<()> {
        let mut row = format!("{:.9e}", state.time);
        for v in beam.probe_values(state) {
            for c in v {
                row.push_str(&format!(",{c:.9e}"));
            }
        }
        writeln!(self.points, "{row}")?;
        self.points.flush()?;
        let e = beam.energies(state);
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
    pub fn vtk(&mut self, beam: &Beam, state: &State) -> std::io::Result<()> {
        let name = format!("solid_{:05}.vtu", self.vtk.len());
        std::fs::write(self.dir.join(&name), vtu(beam, state))?;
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
}

fn vtu(beam: &Beam, state: &State) -> String {
    let nn = beam.n_nodes();
    let t = beam.config().thickness;
    // Points: bottom (η = −t/2) then top (η = +t/2) of each node.
    let mut pos = Vec::with_capacity(2 * nn);
    let mut disp = Vec::with_capacity(2 * nn);
    let mut vel = Vec::with_capacity(2 * nn);
    let mut rot = Vec::with_capacity(2 * nn);
    // Resultants at the nodes: element end and mid values (ξ = −1, 0, 1), averaged at shared
    // end nodes.
    let mut res = vec![[0.0f64; 3]; nn];
    let mut count = vec![0.0f64; nn];
    for e in 0..beam.config().elements {
        for (a, xi) in [-1.0, 0.0, 1.0].into_iter().enumerate() {
            let r = beam.resultants(&state.u, e, xi);
            let k = 2 * e + a;
            res[k][0] += r.axial;
            res[k][1] += r.shear;
            res[k][2] += r.moment;
            count[k] += 1.0;
        }
    }
    let mut fields = Vec::with_capacity(2 * nn);
    for i in 0..nn {
        for eta in [-0.5 * t, 0.5 * t] {
            let x = beam.node_reference(i);
            let d = &state.u[NDOF * i..NDOF * i + 3];
            let w = &state.v[NDOF * i..NDOF * i + 3];
            let (s, c) = d[2].sin_cos();
            pos.push([x[0], x[1] + eta]);
            disp.push([d[0] - eta * s, d[1] + eta * (c - 1.0)]);
            vel.push([w[0] - eta * w[2] * c, w[1] - eta * w[2] * s]);
            rot.push(d[2]);
            fields.push(res[i].map(|v| v / count[i]));
        }
    }
    let cells = nn - 1;
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\">\n");
    s.push_str(&format!(
        "<UnstructuredGrid>\n<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{cells}\">\n",
        pos.len()
    ));
    s.push_str(
        "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n",
    );
    for p in &pos {
        s.push_str(&format!("{:.9e} {:.9e} 0\n", p[0], p[1]));
    }
    s.push_str("</DataArray>\n</Points>\n<Cells>\n");
    s.push_str("<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n");
    for i in 0..cells {
        s.push_str(&format!(
            "{} {} {} {}\n",
            2 * i,
            2 * i + 2,
            2 * i + 3,
            2 * i + 1
        ));
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n");
    for k in 1..=cells {
        s.push_str(&format!("{}\n", 4 * k));
    }
    s.push_str("</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n");
    for _ in 0..cells {
        s.push_str("9\n");
    }
    s.push_str("</DataArray>\n</Cells>\n<PointData Vectors=\"displacement\">\n");
    for (name, v) in [("displacement", &disp), ("velocity", &vel)] {
        s.push_str(&format!(
            "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"3\" format=\"ascii\">\n"
        ));
        for x in v.iter() {
            s.push_str(&format!("{:.9e} {:.9e} 0\n", x[0], x[1]));
        }
        s.push_str("</DataArray>\n");
    }
    s.push_str("<DataArray type=\"Float64\" Name=\"rotation\" format=\"ascii\">\n");
    for r in &rot {
        s.push_str(&format!("{r:.9e}\n"));
    }
    s.push_str("</DataArray>\n");
    for (k, name) in ["axial_force", "shear_force", "bending_moment"]
        .iter()
        .enumerate()
    {
        s.push_str(&format!(
            "<DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">\n"
        ));
        for f in &fields {
            s.push_str(&format!("{:.9e}\n", f[k]));
        }
        s.push_str("</DataArray>\n");
    }
    s.push_str("</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
    s
}
