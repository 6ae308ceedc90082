//! Verification and benchmark reports.
//!
//! `./fsi verify <area>` writes `results/verify/<area>.json`, a JSON list of
//! `{"case", "quantity", "value", "reference", "unit"}` entries ([`Entry`]). The file is
//! rewritten after every [`VerifyReport::push`], so a run that fails half-way keeps every
//! entry computed before the failure. `./fsi bench <area>` writes
//! `results/bench/<area>.json`, a free-form JSON object ([`write_json`]).

use serde::Serialize;
use std::path::{Path, PathBuf};

/// One verified quantity. `value` or `reference` is `null` in JSON when not a finite number
/// (a reference that is not published is `None`, never an invented number).
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct Entry {
    pub case: String,
    pub quantity: String,
    pub value: Option<f64>,
    pub reference: Option<f64>,
    pub unit: String,
}

impl Entry {
    pub fn new(
        case: impl Into<String>,
        quantity: impl Into<String>,
        value: f64,
        reference: Option<f64>,
        unit: impl Into<String>,
    ) -> Self {
        Entry {
            case: case.into(),
            quantity: quantity.into(),
            value: value.is_finite().then_some(value),
            reference: reference.filter(|r| r.is_finite()),
            unit: unit.into(),
        }
    }
}

/// An append-only list of entries mirrored to a JSON file.
#[derive(Debug)]
pub struct VerifyReport {
    path: PathBuf,
    entries: Vec<Entry>,
}

impl VerifyReport {
    /// Starts `path` as an empty list (creating its folder).
    pub fn create(path: impl Into<PathBuf>) -> std::io::Result<Self> {
        let report = VerifyReport {
            path: path.into(),
            entries: Vec::new(),
        };
        report.flush()?;
        Ok(report)
    }

    /// Continues `path`: keeps the entries of the cases `rerun` says no to (none if the
    /// file is absent), so that re-running some cases of an area replaces their entries
    /// and leaves the others' in place. A file that is not a list of entries is an error.
    pub fn update(path: impl Into<PathBuf>, rerun: impl Fn(&str) -> bool) -> std::io::Result<Self> {
        let path = path.into();
        let entries = match std::fs::read_to_string(&path) {
            Ok(text) => {
                let all: Vec<Entry> = serde_json::from_str(&text).map_err(|e| {
                    std::io::Error::other(format!(
                        "{} is not a list of verification entries: {e}",
                        path.display()
                    ))
                })?;
                all.into_iter().filter(|e| !rerun(&e.case)).collect()
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(e),
        };
        let report = VerifyReport { path, entries };
        report.flush()?;
        Ok(report)
    }

    /// Adds one entry and rewrites the file.
    pub fn push(&mut self, entry: Entry) -> std::io::Result<()> {
        tracing::info!(
            case = %entry.case, quantity = %entry.quantity,
            value = ?entry.value, reference = ?entry.reference, unit = %entry.unit,
            "verify"
        );
        self.entries.push(entry);
        self.flush()
    }

    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn flush(&self) -> std::io::Result<()> {
        write_json(&self.path, &self.entries)
    }
}

/// Writes `value` as pretty JSON to `path`, creating the folder; written to a temporary file
/// first and renamed, so a reader never sees half a file.
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let text = serde_json::to_string_pretty(value).map_err(std::io::Error::other)?;
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text + "\n")?;
    std::fs::rename(&tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_are_written_as_they_come() {
        let dir = std::env::temp_dir().join(format!("fsi-report-{}", std::process::id()));
        let path = dir.join("verify/solid.json");
        let mut r = VerifyReport::create(&path).unwrap();
        r.push(Entry::new(
            "cantilever",
            "tip_deflection",
            1.5e-3,
            Some(1.49e-3),
            "m",
        ))
        .unwrap();
        r.push(Entry::new("csm3", "freq", f64::NAN, None, "Hz"))
            .unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(v[0]["case"], "cantilever");
        assert_eq!(v[0]["reference"], 1.49e-3);
        assert!(v[1]["value"].is_null() && v[1]["reference"].is_null());
        // re-running csm3 keeps cantilever's entry and replaces csm3's
        let mut r = VerifyReport::update(&path, |c| c == "csm3").unwrap();
        assert_eq!(r.entries().len(), 1);
        r.push(Entry::new("csm3", "freq", 0.55, None, "Hz"))
            .unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(v[0]["case"], "cantilever");
        assert_eq!(v[1]["value"], 0.55);
        assert_eq!(v.as_array().unwrap().len(), 2);
        std::fs::write(&path, "{}").unwrap();
        let e = VerifyReport::update(&path, |_| true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("is not a list of verification entries"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
