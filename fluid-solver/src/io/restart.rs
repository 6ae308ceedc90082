//! Restart files: the complete solver state ([`State`]: fields, old-time fields, mesh
//! points) and a run's own records written to disk, so that a long run stopped part-way
//! goes on from its last checkpoint.
//!
//! A file is `FSIFLUID`, a format number, then bincode 2 (serde, standard configuration)
//! of the mesh sizes, a fingerprint of the case that wrote it, the state and the run's
//! extra records. It is written to `<path>.tmp` and renamed, so a run stopped while writing
//! keeps the checkpoint before.

use crate::solver::{Solver, State};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"FSIFLUID";
/// Format of the files this build writes and reads (2: [`State`] holds p_rgh one step
/// back; 3: and the flux correction's ψ; 4: and the last step's mesh flux; older files are
/// refused, not misread).
const FORMAT: u32 = 4;

/// Why a restart file could not be written or used.
#[derive(Debug, thiserror::Error)]
pub enum RestartError {
    /// A file operation failed.
    #[error("cannot {action} the restart file {}: {source}", path.display())]
    Io {
        /// What was being done: `"create"`, `"write"`, `"rename"` or `"open"`.
        action: &'static str,
        /// The restart file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Not a restart file of this format, or one that does not decode.
    #[error("{}: not a fluid-solver restart file of format {FORMAT} ({what})", path.display())]
    Format {
        /// The restart file.
        path: PathBuf,
        /// The part that is wrong (header, or the record that failed to decode).
        what: String,
    },
    /// The file is of another case or mesh.
    #[error("{}: written by another run: {what} = {found}, this run has {expected}", path.display())]
    Mismatch {
        /// The restart file.
        path: PathBuf,
        /// What differs: `"case fingerprint"`, `"cells"`, `"faces"` or `"points"`.
        what: &'static str,
        /// The value in the file.
        found: u64,
        /// The value of this run.
        expected: u64,
    },
}

/// FNV-1a hash of some bytes (of a case file's text, say): the fingerprint that ties a
/// restart file to the case that wrote it.
pub use ipc_schema::checkpoint::fingerprint;

#[derive(Serialize, serde::Deserialize)]
struct Head {
    fingerprint: u64,
    n_cells: u64,
    n_faces: u64,
    n_points: u64,
}

fn head(s: &Solver, fingerprint: u64) -> Head {
    Head {
        fingerprint,
        n_cells: s.mesh.n_cells as u64,
        n_faces: s.mesh.n_faces() as u64,
        n_points: s.mesh.points.len() as u64,
    }
}

/// Writes the solver's complete state and `extra` to `path`.
pub fn write<E: Serialize>(
    path: &Path,
    s: &Solver,
    fingerprint: u64,
    extra: &E,
) -> Result<(), RestartError> {
    // `<path>.tmp`, renamed to `path` once written and synced; an error names the file it
    // concerns (the temporary one until the rename)
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let at = |p: &Path, action, source| RestartError::Io {
        action,
        path: p.to_path_buf(),
        source,
    };
    let io = |action, source| at(&tmp, action, source);
    let mut f = std::io::BufWriter::new(std::fs::File::create(&tmp).map_err(|e| io("create", e))?);
    let cfg = bincode::config::standard();
    let encode = |e: bincode::error::EncodeError| io("write", std::io::Error::other(e));
    f.write_all(MAGIC).map_err(|e| io("write", e))?;
    f.write_all(&FORMAT.to_le_bytes())
        .map_err(|e| io("write", e))?;
    bincode::serde::encode_into_std_write(head(s, fingerprint), &mut f, cfg).map_err(encode)?;
    bincode::serde::encode_into_std_write(s.save_state(), &mut f, cfg).map_err(encode)?;
    bincode::serde::encode_into_std_write(extra, &mut f, cfg).map_err(encode)?;
    f.into_inner()
        .map_err(|e| io("write", e.into_error()))?
        .sync_all()
        .map_err(|e| io("write", e))?;
    std::fs::rename(&tmp, path).map_err(|e| at(path, "rename", e))
}

/// Reads `path` (written by [`write`](fn@write) for a solver of this mesh and the same
/// fingerprint): the state to [`Solver::restore_state`] and the extra records.
pub fn read<E: DeserializeOwned>(
    path: &Path,
    s: &Solver,
    fingerprint: u64,
) -> Result<(State, E), RestartError> {
    let mut f =
        std::io::BufReader::new(
            std::fs::File::open(path).map_err(|source| RestartError::Io {
                action: "open",
                path: path.to_path_buf(),
                source,
            })?,
        );
    let format = |what: String| RestartError::Format {
        path: path.to_path_buf(),
        what,
    };
    let mut magic = [0u8; 12];
    f.read_exact(&mut magic)
        .map_err(|e| format(format!("header: {e}")))?;
    let version = u32::from_le_bytes([magic[8], magic[9], magic[10], magic[11]]);
    if &magic[..8] != MAGIC || version != FORMAT {
        return Err(format(format!(
            "header {:?}, format {version}",
            String::from_utf8_lossy(&magic[..8])
        )));
    }
    let cfg = bincode::config::standard();
    let decode = |part: &str, e: bincode::error::DecodeError| format(format!("{part}: {e}"));
    let h: Head =
        bincode::serde::decode_from_std_read(&mut f, cfg).map_err(|e| decode("sizes", e))?;
    let want = head(s, fingerprint);
    for (what, found, expected) in [
        ("case fingerprint", h.fingerprint, want.fingerprint),
        ("cells", h.n_cells, want.n_cells),
        ("faces", h.n_faces, want.n_faces),
        ("points", h.n_points, want.n_points),
    ] {
        if found != expected {
            return Err(RestartError::Mismatch {
                path: path.to_path_buf(),
                what,
                found,
                expected,
            });
        }
    }
    let state: State =
        bincode::serde::decode_from_std_read(&mut f, cfg).map_err(|e| decode("state", e))?;
    if !fits(&state, s) {
        return Err(format("field sizes differ from the mesh's".into()));
    }
    let extra: E =
        bincode::serde::decode_from_std_read(&mut f, cfg).map_err(|e| decode("records", e))?;
    Ok((state, extra))
}

/// Whether the fields of `state` have the sizes of `s`'s mesh.
pub fn fits(state: &State, s: &Solver) -> bool {
    let n = s.mesh.n_cells;
    state.u.len() == n
        && state.p_rgh.len() == n
        && state.alpha.len() == n
        && state.phi.len() == s.mesh.n_faces()
        && state.points.len() == s.mesh.points.len()
        && (state.mesh_phi_prev.is_empty() || state.mesh_phi_prev.len() == s.mesh.n_faces())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::blockmesh;
    use crate::solver::{PatchKind, Settings};

    fn solver() -> Solver {
        let m = blockmesh::box_mesh(1.0, 1.0, 6, 5, true);
        let kinds = vec![PatchKind::Wall { velocity: [0.0; 2] }; m.patches.len()];
        Solver::new(m, kinds, Settings::default())
    }

    #[test]
    fn state_and_records_come_back_and_other_cases_are_refused() {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.bin");
        let mut s = solver();
        s.state.time = 1.25;
        s.state.step = 7;
        s.state.u[3] = [0.5, -0.25];
        s.state.alpha[2] = 0.3;
        s.state.dt_prev = 1e-3;
        s.state.p_rgh_prev = vec![2.5; s.mesh.n_cells];
        let extra = (vec![0.0, 0.5], String::from("rows"));
        write(&path, &s, 42, &extra).unwrap();
        let (st, ex): (State, (Vec<f64>, String)) = read(&path, &solver(), 42).unwrap();
        assert_eq!(st, s.save_state());
        assert_eq!(ex, extra);
        let e = read::<(Vec<f64>, String)>(&path, &solver(), 43)
            .unwrap_err()
            .to_string();
        assert!(e.contains("case fingerprint = 42, this run has 43"), "{e}");
        std::fs::write(&path, b"not a restart").unwrap();
        let e = read::<()>(&path, &solver(), 42).unwrap_err().to_string();
        assert!(e.contains("not a fluid-solver restart file"), "{e}");
    }

    /// A restart file that cannot be created names the temporary file it is written to
    /// first, `<path>.tmp`, and the written file is `path` with nothing left beside it.
    #[test]
    fn a_failed_write_names_the_temporary_file() {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        let s = solver();
        let missing = dir.join("no-such-folder").join("r.bin");
        let e = write(&missing, &s, 1, &()).unwrap_err().to_string();
        assert!(
            e.contains("cannot create") && e.contains("r.bin.tmp"),
            "{e}"
        );
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.bin");
        write(&path, &s, 1, &()).unwrap();
        assert!(path.is_file() && !dir.join("r.bin.tmp").exists());
    }
}
