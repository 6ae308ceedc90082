//! The one VTK writer of every participant: a 2D unstructured grid (points in the z = 0
//! plane) with point and cell data as a `.vtu` file (XML, ASCII), and a time [`Series`] of
//! them, `<name>_<k>.vtu` with the collection `<name>.pvd` rewritten after each file, so
//! that a stopped run keeps a series ParaView reads.
//!
//! ```
//! use ipc_schema::vtk::{CellType, Data, Grid};
//! // one unit square as a quadrilateral, with a scalar at its points
//! let points = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
//! let grid = Grid::uniform(&points, &[0, 1, 2, 3], 4, CellType::Quad);
//! let text = grid.vtu(&[Data::Scalar("h", &[0.0, 1.0, 2.0, 3.0])], &[]);
//! assert!(text.contains("NumberOfCells=\"1\""));
//! ```

use std::path::{Path, PathBuf};

/// VTK cell types the participants write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellType {
    /// A polygon of any number of points (VTK_POLYGON), the finite-volume cells.
    Polygon = 7,
    /// A four-node quadrilateral (VTK_QUAD).
    Quad = 9,
    /// A nine-node quadrilateral (VTK_BIQUADRATIC_QUAD: corners, mid-sides, centre).
    BiquadraticQuad = 28,
}

/// A field on the points or the cells.
#[derive(Debug, Clone, Copy)]
pub enum Data<'a> {
    /// One value each.
    Scalar(&'a str, &'a [f64]),
    /// A 2D vector each (written with z = 0).
    Vector(&'a str, &'a [[f64; 2]]),
}

impl Data<'_> {
    fn name(&self) -> &str {
        match self {
            Data::Scalar(n, _) | Data::Vector(n, _) => n,
        }
    }
}

/// The points and cells of a 2D unstructured grid.
#[derive(Debug, Clone)]
pub struct Grid<'a> {
    points: &'a [[f64; 2]],
    connectivity: &'a [usize],
    offsets: Vec<usize>,
    types: Vec<u8>,
}

impl<'a> Grid<'a> {
    /// Cells of possibly different sizes: cell k's points are
    /// `connectivity[offsets[k - 1]..offsets[k]]` (`offsets` the end of each cell).
    pub fn new(
        points: &'a [[f64; 2]],
        connectivity: &'a [usize],
        offsets: Vec<usize>,
        cell_type: CellType,
    ) -> Grid<'a> {
        let types = vec![cell_type as u8; offsets.len()];
        Grid {
            points,
            connectivity,
            offsets,
            types,
        }
    }

    /// Cells of `nodes` points each, one after the other in `connectivity`.
    pub fn uniform(
        points: &'a [[f64; 2]],
        connectivity: &'a [usize],
        nodes: usize,
        cell_type: CellType,
    ) -> Grid<'a> {
        let offsets = (1..=connectivity.len() / nodes.max(1))
            .map(|k| k * nodes)
            .collect();
        Grid::new(points, connectivity, offsets, cell_type)
    }

    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.offsets.len()
    }

    /// The `.vtu` text of the grid with its point and cell data (the first scalar and the
    /// first vector of each are ParaView's active ones).
    pub fn vtu(&self, point_data: &[Data], cell_data: &[Data]) -> String {
        let mut s = String::with_capacity(
            64 * (self.points.len() + self.n_cells()) * (1 + point_data.len() + cell_data.len()),
        );
        s.push_str(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" \
             byte_order=\"LittleEndian\">\n<UnstructuredGrid>\n",
        );
        s.push_str(&format!(
            "<Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">\n<Points>\n",
            self.points.len(),
            self.n_cells()
        ));
        array(&mut s, &Data::Vector("Points", self.points));
        s.push_str("</Points>\n<Cells>\n");
        let ints = |s: &mut String, name: &str, ty: &str, v: &mut dyn Iterator<Item = usize>| {
            s.push_str(&format!(
                "<DataArray type=\"{ty}\" Name=\"{name}\" format=\"ascii\">\n"
            ));
            for i in v {
                s.push_str(&format!("{i} "));
            }
            s.push_str("\n</DataArray>\n");
        };
        ints(
            &mut s,
            "connectivity",
            "Int64",
            &mut self.connectivity.iter().copied(),
        );
        ints(
            &mut s,
            "offsets",
            "Int64",
            &mut self.offsets.iter().copied(),
        );
        ints(
            &mut s,
            "types",
            "UInt8",
            &mut self.types.iter().map(|&t| t as usize),
        );
        s.push_str("</Cells>\n");
        for (tag, data) in [("PointData", point_data), ("CellData", cell_data)] {
            if data.is_empty() {
                continue;
            }
            let first = |vector: bool| {
                data.iter()
                    .find(|d| matches!(d, Data::Vector(..)) == vector)
                    .map(|d| d.name().to_string())
            };
            s.push_str(&format!("<{tag}"));
            if let Some(n) = first(false) {
                s.push_str(&format!(" Scalars=\"{n}\""));
            }
            if let Some(n) = first(true) {
                s.push_str(&format!(" Vectors=\"{n}\""));
            }
            s.push_str(">\n");
            for d in data {
                array(&mut s, d);
            }
            s.push_str(&format!("</{tag}>\n"));
        }
        s.push_str("</Piece>\n</UnstructuredGrid>\n</VTKFile>\n");
        s
    }
}

fn array(s: &mut String, d: &Data) {
    let comps = match d {
        Data::Scalar(..) => 1,
        Data::Vector(..) => 3,
    };
    s.push_str(&format!(
        "<DataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"{comps}\" format=\"ascii\">\n",
        d.name()
    ));
    match d {
        Data::Scalar(_, v) => {
            for x in *v {
                s.push_str(&format!("{x:.9e} "));
            }
        }
        Data::Vector(_, v) => {
            for [x, y] in *v {
                s.push_str(&format!("{x:.9e} {y:.9e} 0 "));
            }
        }
    }
    s.push_str("\n</DataArray>\n");
}

/// A time series of `.vtu` files, `<name>_<k>.vtu` (k from 00000) in one folder, and their
/// collection `<name>.pvd`.
#[derive(Debug, Clone)]
pub struct Series {
    dir: PathBuf,
    name: String,
    files: Vec<(f64, String)>,
}

impl Series {
    /// An empty series in `dir`.
    pub fn new(dir: &Path, name: &str) -> Series {
        Series::resume(dir, name, Vec::new())
    }

    /// A series that goes on after `files` ([`Series::files`] of the run before a restart).
    pub fn resume(dir: &Path, name: &str, files: Vec<(f64, String)>) -> Series {
        Series {
            dir: dir.to_path_buf(),
            name: name.to_string(),
            files,
        }
    }

    /// Time and file name of every file written.
    pub fn files(&self) -> &[(f64, String)] {
        &self.files
    }

    /// Number of files written.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// No file written yet.
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }

    /// Writes `vtu` (a [`Grid::vtu`] text) as the next file, at time `t`, and rewrites the
    /// collection.
    pub fn write(&mut self, t: f64, vtu: &str) -> std::io::Result<()> {
        let file = format!("{}_{:05}.vtu", self.name, self.files.len());
        std::fs::write(self.dir.join(&file), vtu)?;
        self.files.push((t, file));
        let mut pvd = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
        );
        for (t, f) in &self.files {
            pvd.push_str(&format!(
                "<DataSet timestep=\"{t:.9e}\" group=\"\" part=\"0\" file=\"{f}\"/>\n"
            ));
        }
        pvd.push_str("</Collection>\n</VTKFile>\n");
        std::fs::write(self.dir.join(format!("{}.pvd", self.name)), pvd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two cells of different sizes: the arrays ParaView reads, in order, with the
    /// counts and the active fields.
    #[test]
    fn a_grid_is_written_with_its_cells_and_fields() {
        let points = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [2.0, 0.5]];
        let conn = [0, 1, 2, 3, 1, 4, 2];
        let grid = Grid::new(&points, &conn, vec![4, 7], CellType::Polygon);
        let text = grid.vtu(
            &[Data::Vector("d", &[[1.0, 2.0]; 5])],
            &[
                Data::Scalar("a", &[0.5, 1.5]),
                Data::Vector("U", &[[3.0, 4.0]; 2]),
            ],
        );
        assert!(text.contains("NumberOfPoints=\"5\" NumberOfCells=\"2\""));
        assert!(text.contains("Name=\"connectivity\" format=\"ascii\">\n0 1 2 3 1 4 2 \n"));
        assert!(text.contains("Name=\"offsets\" format=\"ascii\">\n4 7 \n"));
        assert!(text.contains("Name=\"types\" format=\"ascii\">\n7 7 \n"));
        assert!(text.contains("<PointData Vectors=\"d\">"));
        assert!(text.contains("<CellData Scalars=\"a\" Vectors=\"U\">"));
        assert!(text.contains("3.000000000e0 4.000000000e0 0 "));
        assert!(text.ends_with("</Piece>\n</UnstructuredGrid>\n</VTKFile>\n"));
    }

    #[test]
    fn a_series_rewrites_its_collection_after_each_file() {
        let dir = tempfile::tempdir().unwrap();
        let mut s = Series::new(dir.path(), "fluid");
        let points = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        let text = Grid::uniform(&points, &[0, 1, 2], 3, CellType::Polygon).vtu(&[], &[]);
        s.write(0.0, &text).unwrap();
        s.write(0.5, &text).unwrap();
        let pvd = std::fs::read_to_string(dir.path().join("fluid.pvd")).unwrap();
        assert!(pvd.contains(
            "timestep=\"5.000000000e-1\" group=\"\" part=\"0\" file=\"fluid_00001.vtu\""
        ));
        assert!(dir.path().join("fluid_00000.vtu").is_file());
        // a resumed series numbers on
        let mut r = Series::resume(dir.path(), "fluid", s.files().to_vec());
        r.write(1.0, &text).unwrap();
        assert_eq!(r.len(), 3);
        assert!(dir.path().join("fluid_00002.vtu").is_file());
    }
}
