//! Checkpoints of a coupled run on disk, from which `fsi run CASE --resume RUN` goes on.
//!
//! A checkpoint is taken at the start of a time window (after the previous one's advance):
//!
//! ```text
//! <run>/checkpoints/<step>/fluid.bin     the fluid's complete state (its own encoding)
//! <run>/checkpoints/<step>/solid.bin     the solid's
//! <run>/checkpoints/<step>/coupler.json  the coupler's (window, predictor, acceleration)
//! <run>/checkpoints/latest.json          the manifest: the last complete checkpoint
//! ```
//!
//! Every file is written to a temporary name and renamed ([`write_atomic`]), and the
//! manifest last, once all three are complete: a run killed while writing keeps the
//! checkpoint before. The older checkpoint folder is removed after the manifest moved on.
//!
//! A participant's file ([`encode_state`]) starts with who wrote it: the schema version,
//! the participant's name and a fingerprint of its executable ([`build_id`]); a resume by
//! another build is refused with a message that says which ([`decode_state`]). The
//! manifest holds the fingerprint of the case ([`case_fingerprint`]), in which only the
//! run's length (`coupling.end_time`) and `coupling.checkpoint_interval` may change.
//!
//! [`HistoryFile`] is the CSV-history writer of a resumable run: a checkpoint records each
//! file's length ([`HistoryFile::written`]) and a resume cuts the file back to it
//! ([`HistoryFile::resume`]), so that the finished files read as one run.

use crate::messages::SCHEMA_VERSION;
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

/// Why a checkpoint could not be written, found or used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// A file or folder operation failed.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// The operation, as a verb for the message: `create`, `write`, `rename`, `read`.
        action: &'static str,
        /// The file or folder operated on.
        path: PathBuf,
        /// The I/O error of the operation.
        source: std::io::Error,
    },
    /// A checkpoint file does not decode (wrong header, bad bincode or JSON), or a state
    /// does not encode into one.
    #[error("{}: not a checkpoint of this code ({what})", path.display())]
    Format {
        /// The file that does not decode.
        path: PathBuf,
        /// What is wrong: the part that failed (`header`) or the codec's message.
        what: String,
    },
    /// A checkpoint file decodes but was written by another schema version, participant,
    /// build, window or case than this run's.
    #[error("{}: written by {what} {found}, this run has {expected}", path.display())]
    Mismatch {
        /// The file whose identity does not match.
        path: PathBuf,
        /// What differs (`schema version`, `participant`, `time window`, ...).
        what: &'static str,
        /// The value recorded in the file.
        found: String,
        /// The value of this run.
        expected: String,
    },
    /// The checkpoints folder has no manifest `latest.json`: nothing to resume from.
    #[error("{}: no complete checkpoint (its manifest latest.json is missing)", dir.display())]
    Missing {
        /// The checkpoints folder searched.
        dir: PathBuf,
    },
}

fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> CheckpointError {
    let path = path.to_path_buf();
    move |source| CheckpointError::Io {
        action,
        path,
        source,
    }
}

/// FNV-1a hash of some bytes.
pub fn fingerprint(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The keys of `[coupling]` that do not change what a run computes: how long it runs, how
/// often it writes checkpoints and how long it waits. A resume may change them freely.
pub const RESUMABLE_CHANGES: [&str; 4] = [
    "end_time",
    "checkpoint_interval",
    "timeout",
    "startup_timeout",
];

/// The keys of `[coupling]` that choose the coupling numerics (window size, tolerance,
/// acceleration, predictor). A resume may change them, with a warning: the run then no
/// longer repeats the one it resumes, bitwise or otherwise (the acceleration starts afresh
/// if it changed). The physics (every other section) and the mapping may not change.
pub const NUMERICS_CHANGES: [&str; 8] = [
    "dt",
    "time_window",
    "tolerance",
    "absolute_floor",
    "max_iterations",
    "non_converged_fatal",
    "acceleration",
    "predictor",
];

fn fingerprint_without(text: &str, keys: &[&str]) -> u64 {
    match text.parse::<toml::Table>() {
        Ok(mut t) => {
            if let Some(toml::Value::Table(c)) = t.get_mut("coupling") {
                for k in keys {
                    c.remove(*k);
                }
            }
            // tables are sorted maps: the serialization is canonical
            fingerprint(toml::to_string(&t).unwrap_or_default().as_bytes())
        }
        Err(_) => fingerprint(text.as_bytes()),
    }
}

/// Fingerprint of the case a checkpoint belongs to: of the parsed TOML without the
/// coupling keys a resume may change ([`RESUMABLE_CHANGES`], [`NUMERICS_CHANGES`]), so
/// that comments and layout do not count either. Text that is not TOML is hashed as it is.
pub fn case_fingerprint(text: &str) -> u64 {
    let keys: Vec<&str> = RESUMABLE_CHANGES
        .iter()
        .chain(&NUMERICS_CHANGES)
        .copied()
        .collect();
    fingerprint_without(text, &keys)
}

/// Fingerprint of a case with its coupling numerics ([`RESUMABLE_CHANGES`] left out): equal
/// for a resume that repeats the run it resumes.
pub fn numerics_fingerprint(text: &str) -> u64 {
    fingerprint_without(text, &RESUMABLE_CHANGES)
}

/// The [`NUMERICS_CHANGES`] keys whose values differ between two case texts.
pub fn numerics_changed(before: &str, now: &str) -> Vec<String> {
    let coupling = |t: &str| {
        t.parse::<toml::Table>()
            .ok()
            .and_then(|t| t.get("coupling").cloned())
            .and_then(|c| c.as_table().cloned())
            .unwrap_or_default()
    };
    let (a, b) = (coupling(before), coupling(now));
    NUMERICS_CHANGES
        .iter()
        .filter(|k| a.get(**k) != b.get(**k))
        .map(|k| k.to_string())
        .collect()
}

/// Fingerprint of the running executable's file (computed once): what "the same build"
/// means for a resume.
pub fn build_id() -> u64 {
    static ID: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *ID.get_or_init(|| {
        std::env::current_exe()
            .and_then(std::fs::read)
            .map(|b| fingerprint(&b))
            .unwrap_or(0)
    })
}

/// Writes `bytes` to `path` through `<path>.tmp`, synced, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CheckpointError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io("create", dir))?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let mut f = File::create(&tmp).map_err(io("create", &tmp))?;
    f.write_all(bytes).map_err(io("write", &tmp))?;
    f.sync_all().map_err(io("write", &tmp))?;
    std::fs::rename(&tmp, path).map_err(io("rename", path))
}

/// The folder of the checkpoint at the start of window `step` under `root`.
pub fn step_dir(root: &Path, step: u64) -> PathBuf {
    root.join(format!("{step:010}"))
}

/// A participant's file in a checkpoint folder (`fluid.bin`, `solid.bin`).
pub fn state_file(dir: &Path, role: crate::Role) -> PathBuf {
    dir.join(format!("{}.bin", role.as_str()))
}

const MAGIC: &[u8; 8] = b"FSISTATE";

#[derive(Serialize, Deserialize)]
struct StateHead {
    schema: u32,
    name: String,
    build: u64,
    step: u64,
}

/// A participant's state file: the magic bytes, who wrote it, then `state` (opaque).
pub fn encode_state(name: &str, step: u64, state: &[u8]) -> Vec<u8> {
    let head = StateHead {
        schema: SCHEMA_VERSION,
        name: name.to_string(),
        build: build_id(),
        step,
    };
    let mut out = MAGIC.to_vec();
    out.extend(
        bincode::serde::encode_to_vec(&head, bincode::config::standard())
            .expect("a string and numbers encode"),
    );
    out.extend_from_slice(state);
    out
}

/// Reads `path` written by [`encode_state`] of the same schema, participant, build (unless
/// `any_build`: then another build is only warned about) and window; returns the
/// participant's own bytes.
pub fn decode_state(
    path: &Path,
    name: &str,
    step: u64,
    any_build: bool,
) -> Result<Vec<u8>, CheckpointError> {
    let bytes = std::fs::read(path).map_err(io("read", path))?;
    let format = |what: &str| CheckpointError::Format {
        path: path.to_path_buf(),
        what: what.into(),
    };
    let body = bytes.strip_prefix(MAGIC).ok_or_else(|| format("header"))?;
    let (head, used): (StateHead, usize) =
        bincode::serde::decode_from_slice(body, bincode::config::standard().with_limit::<4096>())
            .map_err(|e| format(&e.to_string()))?;
    let mismatch = |what, found: String, expected: String| CheckpointError::Mismatch {
        path: path.to_path_buf(),
        what,
        found,
        expected,
    };
    if head.schema != SCHEMA_VERSION {
        return Err(mismatch(
            "schema version",
            head.schema.to_string(),
            SCHEMA_VERSION.to_string(),
        ));
    }
    if head.name != name {
        return Err(mismatch("participant", head.name, name.to_string()));
    }
    if head.build != build_id() && any_build {
        tracing::warn!(
            "{}: written by another build of {name} ({:016x}, this one {:016x}); going on as asked (--any-build)",
            path.display(),
            head.build,
            build_id()
        );
    } else if head.build != build_id() {
        return Err(mismatch(
            "another build of the participant: executable fingerprint",
            format!("{:016x}", head.build),
            format!(
                "{:016x} (rebuilt since the checkpoint; `fsi run --resume RUN --any-build` \
                 takes the state anyway)",
                build_id()
            ),
        ));
    }
    if head.step != step {
        return Err(mismatch(
            "time window",
            head.step.to_string(),
            step.to_string(),
        ));
    }
    Ok(body[used..].to_vec())
}

/// A participant's own state as bytes for [`crate::Participant::save_state`] (bincode 2).
pub fn encode<T: Serialize>(state: &T) -> Result<Vec<u8>, crate::BoxError> {
    Ok(bincode::serde::encode_to_vec(
        state,
        bincode::config::standard(),
    )?)
}

/// The state of [`encode`] back, for [`crate::Participant::load_state`] at the start of
/// `window`, whose time `time` (s) must be the window's: a participant's own time is a sum
/// of window sizes and may differ from the coupler's in the last bits only. A corrupted
/// length cannot ask for more than 4 GiB.
pub fn decode<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
    time: impl Fn(&T) -> f64,
    window: &crate::Window,
) -> Result<T, crate::BoxError> {
    let (state, _): (T, usize) = bincode::serde::decode_from_slice(
        bytes,
        bincode::config::standard().with_limit::<{ 1 << 32 }>(),
    )?;
    let t = time(&state);
    if (t - window.time).abs() > 1e-9 * window.dt {
        return Err(format!(
            "the checkpoint is at t = {t} s, the coupler's window at {} s",
            window.time
        )
        .into());
    }
    Ok(state)
}

/// `latest.json`: the last complete checkpoint of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Window at whose start the checkpoint was taken (the next to solve).
    pub step: u64,
    /// Simulated time then, s.
    pub time: f64,
    /// [`SCHEMA_VERSION`] of the run that wrote it; another version is refused on read.
    pub schema: u32,
    /// [`case_fingerprint`] of the case that wrote it.
    pub case: u64,
    /// [`numerics_fingerprint`] of it.
    #[serde(default)]
    pub numerics: u64,
    /// The folder, relative to the checkpoints folder.
    pub dir: String,
}

impl Manifest {
    /// File name of the manifest in the checkpoints folder.
    pub const FILE: &'static str = "latest.json";

    /// Reads `root/latest.json`.
    pub fn read(root: &Path) -> Result<Manifest, CheckpointError> {
        let path = root.join(Self::FILE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(CheckpointError::Missing {
                    dir: root.to_path_buf(),
                });
            }
            Err(e) => return Err(io("read", &path)(e)),
        };
        let m: Manifest = serde_json::from_str(&text).map_err(|e| CheckpointError::Format {
            path: path.clone(),
            what: e.to_string(),
        })?;
        if m.schema != SCHEMA_VERSION {
            return Err(CheckpointError::Mismatch {
                path,
                what: "schema version",
                found: m.schema.to_string(),
                expected: SCHEMA_VERSION.to_string(),
            });
        }
        Ok(m)
    }

    /// Checks that the checkpoint belongs to the case of `case_text`.
    pub fn check_case(&self, root: &Path, case_text: &str) -> Result<(), CheckpointError> {
        let ours = case_fingerprint(case_text);
        if self.case != ours {
            return Err(CheckpointError::Mismatch {
                path: root.join(Self::FILE),
                what: "another case (a resume may change the [coupling] numerics and \
                       end_time, never the physics or the mapping): case fingerprint",
                found: format!("{:016x}", self.case),
                expected: format!("{ours:016x}"),
            });
        }
        Ok(())
    }

    /// The checkpoint's folder.
    pub fn folder(&self, root: &Path) -> PathBuf {
        root.join(&self.dir)
    }

    /// Makes `self` the last complete checkpoint (atomically), then removes the other
    /// checkpoint folders under `root`.
    pub fn publish(&self, root: &Path) -> Result<(), CheckpointError> {
        let text = serde_json::to_string_pretty(self).expect("numbers and strings");
        write_atomic(&root.join(Self::FILE), text.as_bytes())?;
        if let Ok(entries) = std::fs::read_dir(root) {
            for e in entries.flatten() {
                let name = e.file_name();
                let name = name.to_string_lossy();
                let is_step = !name.is_empty() && name.bytes().all(|b| b.is_ascii_digit());
                if is_step && name != self.dir && e.path().is_dir() {
                    // best effort: a folder left behind is only disk space
                    if let Err(err) = std::fs::remove_dir_all(e.path()) {
                        tracing::warn!("cannot remove the old checkpoint {name}: {err}");
                    }
                }
            }
        }
        Ok(())
    }
}

/// One CSV history of a resumable run: a buffered file whose length a checkpoint records.
#[derive(Debug)]
pub struct HistoryFile {
    path: PathBuf,
    w: BufWriter<File>,
}

impl HistoryFile {
    /// Creates (truncates) `path` and writes the header line.
    pub fn create(path: &Path, header: &str) -> std::io::Result<HistoryFile> {
        let mut w = BufWriter::new(File::create(path)?);
        writeln!(w, "{header}")?;
        w.flush()?;
        Ok(HistoryFile {
            path: path.to_path_buf(),
            w,
        })
    }

    /// Opens `path` written up to a checkpoint, cut back to the `len` bytes it had then.
    pub fn resume(path: &Path, len: u64) -> std::io::Result<HistoryFile> {
        let mut f = std::fs::OpenOptions::new().write(true).open(path)?;
        let have = f.metadata()?.len();
        if have < len {
            return Err(std::io::Error::other(format!(
                "{} has {have} bytes, shorter than the {len} of the checkpoint",
                path.display()
            )));
        }
        f.set_len(len)?;
        f.seek(std::io::SeekFrom::Start(len))?;
        Ok(HistoryFile {
            path: path.to_path_buf(),
            w: BufWriter::new(f),
        })
    }

    /// Flushes and returns the length of the file, bytes.
    pub fn written(&mut self) -> std::io::Result<u64> {
        self.w.flush()?;
        self.w.get_mut().stream_position()
    }

    /// The file's path, as given to [`HistoryFile::create`] or [`HistoryFile::resume`].
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Write for HistoryFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.w.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.w.flush()
    }
}

/// The lengths of some history files, by file name, for a participant's checkpoint.
pub type HistoryLengths = Vec<(String, u64)>;

/// Records the lengths of `files` (flushing them).
pub fn lengths<'a>(
    files: impl IntoIterator<Item = &'a mut HistoryFile>,
) -> std::io::Result<HistoryLengths> {
    files
        .into_iter()
        .map(|f| {
            let name = f
                .path()
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            Ok((name, f.written()?))
        })
        .collect()
}

/// The recorded length of the file `name` in `lengths`.
pub fn length_of(lengths: &HistoryLengths, name: &str) -> std::io::Result<u64> {
    lengths
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, l)| *l)
        .ok_or_else(|| std::io::Error::other(format!("the checkpoint has no length of {name}")))
}

/// [`HistoryFile::resume`] of `dir/name` at its length in `lengths`.
pub fn resume_in(dir: &Path, name: &str, lengths: &HistoryLengths) -> std::io::Result<HistoryFile> {
    HistoryFile::resume(&dir.join(name), length_of(lengths, name)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scratch folder removed when the test ends, passed or failed.
    fn tmp(name: &str) -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix(&format!("fsi-ckpt-{name}-"))
            .tempdir()
            .unwrap()
    }

    #[test]
    fn case_fingerprint_ignores_layout_and_the_runs_length_only() {
        let a = "[coupling]\ndt = 0.01\nend_time = 1.0\n[solid]\nlength = 1.0\n";
        let b = "# comment\n[solid]\nlength = 1.0\n[coupling]\nend_time = 5.0\ndt = 0.01\ncheckpoint_interval = 0.5\n";
        assert_eq!(case_fingerprint(a), case_fingerprint(b));
        // the coupling numerics may change, the physics not
        let c = a.replace("dt = 0.01", "dt = 0.02");
        assert_eq!(case_fingerprint(a), case_fingerprint(&c));
        assert_ne!(numerics_fingerprint(a), numerics_fingerprint(&c));
        assert_eq!(numerics_fingerprint(a), numerics_fingerprint(b));
        assert_eq!(numerics_changed(a, &c), ["dt"]);
        let d = a.replace("length = 1.0", "length = 2.0");
        assert_ne!(case_fingerprint(a), case_fingerprint(&d));
    }

    #[test]
    fn state_files_refuse_another_participant_window_or_file() {
        let tmp_dir = tmp("state");
        let d = tmp_dir.path();
        let p = d.join("fluid.bin");
        write_atomic(&p, &encode_state("fluid-solver", 7, b"abc")).unwrap();
        assert_eq!(decode_state(&p, "fluid-solver", 7, false).unwrap(), b"abc");
        let e = decode_state(&p, "other", 7, false).unwrap_err().to_string();
        assert!(
            e.contains("participant fluid-solver, this run has other"),
            "{e}"
        );
        let e = decode_state(&p, "fluid-solver", 8, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("time window 7, this run has 8"), "{e}");
        std::fs::write(&p, b"junk").unwrap();
        let e = decode_state(&p, "fluid-solver", 7, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a checkpoint"), "{e}");
        assert!(!d.join("fluid.bin.tmp").exists());
    }

    #[test]
    fn manifest_publish_keeps_only_its_folder_and_checks_the_case() {
        let tmp_dir = tmp("manifest");
        let root = tmp_dir.path();
        assert!(matches!(
            Manifest::read(root),
            Err(CheckpointError::Missing { .. })
        ));
        for s in [3, 9] {
            std::fs::create_dir_all(step_dir(root, s)).unwrap();
        }
        let case = "[coupling]\ndt = 0.1\nend_time = 1.0\n";
        let m = Manifest {
            step: 9,
            time: 0.9,
            schema: SCHEMA_VERSION,
            case: case_fingerprint(case),
            numerics: numerics_fingerprint(case),
            dir: step_dir(Path::new(""), 9).display().to_string(),
        };
        m.publish(root).unwrap();
        assert!(!step_dir(root, 3).exists() && step_dir(root, 9).exists());
        let back = Manifest::read(root).unwrap();
        assert_eq!(back, m);
        back.check_case(root, &case.replace("1.0", "3.0")).unwrap();
        let e = back
            .check_case(root, &format!("{case}[solid]\nlength = 1.0\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("another case"), "{e}");
    }

    #[test]
    fn history_files_resume_at_the_recorded_length() {
        let tmp_dir = tmp("history");
        let d = tmp_dir.path();
        let p = d.join("h.csv");
        let mut h = HistoryFile::create(&p, "time,x").unwrap();
        writeln!(h, "0,1").unwrap();
        let lens = lengths([&mut h]).unwrap();
        writeln!(h, "1,2").unwrap();
        drop(h);
        let mut h = resume_in(d, "h.csv", &lens).unwrap();
        writeln!(h, "1,3").unwrap();
        drop(h);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "time,x\n0,1\n1,3\n");
        assert!(resume_in(d, "other.csv", &lens).is_err());
    }
}
