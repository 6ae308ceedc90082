//! Verification and benchmark reports.
//!
//! `./fsi verify <area>` writes `results/verify/<area>.json`, a JSON list of entries
//! ([`Entry`]):
//!
//! ```json
//! {"case": "cavity_re100", "quantity": "max_dev_u", "value": 0.0061, "reference": 0.0,
//!  "unit": "-", "tolerance": {"absolute": 0.02}, "pass": true}
//! ```
//!
//! * `tolerance` is `{"absolute": a}` (pass when |value − reference| ≤ a) or
//!   `{"relative": r}` (pass when |value − reference| ≤ r |reference|), or `null`.
//! * `pass` is `true` or `false` for a checked entry (one with a tolerance), and `null` for
//!   an entry that is **reported only**: no tolerance, because no reference is published
//!   (`reference` null) or because the reference is shown for comparison only. Reported
//!   entries never count as failures, with one exception: a value that is missing (`null`:
//!   NaN or infinite) where a reference exists is a failure (`pass: false`), checked or not.
//!   A checked entry whose reference is missing fails too (nothing to check against).
//! * An upper bound ("below 1e-10") is written as reference 0 with an absolute tolerance.
//!
//! The verdict is computed here once ([`verdict`]); [`VerifyReport::finish`] collects the
//! failures of a report and [`Verdict`] prints them as a table; the owning executables exit
//! non-zero when there is any ([`Verdict::into_result`]). The file is rewritten after every
//! [`VerifyReport::push`], so a run that fails half-way keeps every entry computed before
//! the failure. `./fsi bench <area>` writes `results/bench/<area>.json`, a free-form JSON
//! object ([`write_json`]).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// How far a value may lie from its reference.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(rename_all = "lowercase")]
pub enum Tolerance {
    /// |value − reference| ≤ a (in the entry's unit).
    Absolute(f64),
    /// |value − reference| ≤ r |reference|.
    Relative(f64),
}

impl Tolerance {
    /// Whether `value` lies within this tolerance of `reference` (false for non-finite input).
    pub fn admits(&self, value: f64, reference: f64) -> bool {
        let d = (value - reference).abs();
        value.is_finite()
            && reference.is_finite()
            && match *self {
                Tolerance::Absolute(a) => d <= a,
                Tolerance::Relative(r) => d <= r * reference.abs(),
            }
    }
}

impl fmt::Display for Tolerance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Tolerance::Absolute(a) => write!(f, "±{a:e}"),
            // 6 significant digits: 1e-6 reads 0.0001 %, not 0.00009999999999999999 %
            Tolerance::Relative(r) => {
                let percent: f64 = format!("{:.5e}", 100.0 * r).parse().unwrap_or(f64::NAN);
                write!(f, "±{percent}%")
            }
        }
    }
}

/// The verdict of one entry (see the module documentation): `Some(pass)` for a checked
/// entry or a missing value where a reference exists, `None` for one reported only.
pub fn verdict(
    value: Option<f64>,
    reference: Option<f64>,
    tolerance: Option<Tolerance>,
) -> Option<bool> {
    match (value, reference, tolerance) {
        (Some(v), Some(r), Some(t)) => Some(t.admits(v, r)),
        (_, _, Some(_)) => Some(false),
        (None, Some(_), None) => Some(false),
        (_, _, None) => None,
    }
}

/// One verified quantity. `value` or `reference` is `null` in JSON when not a finite number
/// (a reference that is not published is `None`, never an invented number).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Entry {
    /// Name of the verification case the quantity was measured in (`cavity_re100`).
    pub case: String,
    /// Name of the quantity (`max_dev_u`).
    pub quantity: String,
    /// The computed value, in `unit`; `None` when it is not a finite number.
    pub value: Option<f64>,
    /// The reference value, in `unit` (0 for an upper bound, see the module documentation);
    /// `None` when none is published or it is not finite.
    pub reference: Option<f64>,
    /// Unit of `value` and `reference` (`-` for a dimensionless quantity).
    pub unit: String,
    /// `None`: reported only.
    pub tolerance: Option<Tolerance>,
    /// `Some(false)`: failed; `None`: reported only (see the module documentation).
    pub pass: Option<bool>,
}

impl Entry {
    /// An entry without tolerance: reported only (or shown beside its reference), unless its
    /// value is missing where a reference exists. Give it a tolerance with
    /// [`Entry::within`].
    pub fn new(
        case: impl Into<String>,
        quantity: impl Into<String>,
        value: f64,
        reference: Option<f64>,
        unit: impl Into<String>,
    ) -> Self {
        let value = value.is_finite().then_some(value);
        let reference = reference.filter(|r| r.is_finite());
        Entry {
            case: case.into(),
            quantity: quantity.into(),
            value,
            reference,
            unit: unit.into(),
            tolerance: None,
            pass: verdict(value, reference, None),
        }
    }

    /// A reported-only entry: no reference, no tolerance.
    pub fn reported(
        case: impl Into<String>,
        quantity: impl Into<String>,
        value: f64,
        unit: impl Into<String>,
    ) -> Self {
        Entry::new(case, quantity, value, None, unit)
    }

    /// A checked entry: `value` against `reference` within `tolerance`.
    pub fn checked(
        case: impl Into<String>,
        quantity: impl Into<String>,
        value: f64,
        reference: f64,
        unit: impl Into<String>,
        tolerance: Tolerance,
    ) -> Self {
        Entry::new(case, quantity, value, Some(reference), unit).within(tolerance)
    }

    /// The entry checked against its reference within `tolerance` (a failure if the value or
    /// the reference is missing).
    pub fn within(mut self, tolerance: Tolerance) -> Self {
        self.tolerance = Some(tolerance);
        self.pass = verdict(self.value, self.reference, self.tolerance);
        self
    }

    /// Whether this entry is a failure.
    pub fn failed(&self) -> bool {
        self.pass == Some(false)
    }
}

/// The verdict of a finished report: counts and the failing entries.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// Where the entries are.
    pub path: PathBuf,
    /// Number of entries judged.
    pub entries: usize,
    /// Checked entries that passed.
    pub passed: usize,
    /// Entries reported only (`pass: null`).
    pub reported: usize,
    /// The failing entries, in the report's order.
    pub failures: Vec<Entry>,
}

impl Verdict {
    /// The verdict of `entries` written to `path`.
    pub fn of(path: &Path, entries: &[Entry]) -> Self {
        Verdict {
            path: path.to_path_buf(),
            entries: entries.len(),
            passed: entries.iter().filter(|e| e.pass == Some(true)).count(),
            reported: entries.iter().filter(|e| e.pass.is_none()).count(),
            failures: entries.iter().filter(|e| e.failed()).cloned().collect(),
        }
    }

    /// Reads a verification file and judges its entries afresh (the file's own `pass` is not
    /// trusted).
    pub fn of_file(path: &Path) -> std::io::Result<Self> {
        Ok(Verdict::of(path, &read_entries(path)?))
    }

    /// Whether any entry failed.
    pub fn failed(&self) -> bool {
        !self.failures.is_empty()
    }

    /// The failing entries as a table: case, quantity, value, reference, tolerance, unit.
    pub fn table(&self) -> String {
        let show = |x: Option<f64>| x.map_or("null".to_string(), |v| format!("{v:.6e}"));
        let rows: Vec<[String; 6]> = self
            .failures
            .iter()
            .map(|e| {
                [
                    e.case.clone(),
                    e.quantity.clone(),
                    show(e.value),
                    show(e.reference),
                    e.tolerance.map_or("none".into(), |t| t.to_string()),
                    e.unit.clone(),
                ]
            })
            .collect();
        let head = [
            "case",
            "quantity",
            "value",
            "reference",
            "tolerance",
            "unit",
        ]
        .map(String::from);
        let mut width = head.clone().map(|h| h.chars().count());
        for r in &rows {
            for (w, c) in width.iter_mut().zip(r) {
                *w = (*w).max(c.chars().count());
            }
        }
        let line = |r: &[String; 6]| {
            let cells: Vec<String> = r
                .iter()
                .zip(&width)
                .map(|(c, w)| format!("{c:<w$}"))
                .collect();
            cells.join("  ").trim_end().to_string() + "\n"
        };
        let mut s = line(&head);
        for r in &rows {
            s.push_str(&line(r));
        }
        s
    }

    /// One line: the file and its counts of entries, passes, failures and reported ones.
    pub fn summary(&self) -> String {
        format!(
            "{}: {} entries: {} pass, {} fail, {} reported only",
            self.path.display(),
            self.entries,
            self.passed,
            self.failures.len(),
            self.reported
        )
    }

    /// `Ok(())` when no entry failed, otherwise an error saying how many did and where.
    pub fn into_result(self) -> Result<(), String> {
        if self.failed() {
            Err(format!(
                "{} of {} entries failed (table above; all entries in {})",
                self.failures.len(),
                self.entries,
                self.path.display()
            ))
        } else {
            Ok(())
        }
    }
}

impl fmt::Display for Verdict {
    /// A summary line, then the table of failures (if any).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{}", self.summary())?;
        if self.failed() {
            write!(f, "failed entries:\n{}", self.table())?;
        }
        Ok(())
    }
}

/// One line per entry: case, quantity, value, reference, unit, tolerance and verdict
/// (`pass`, `FAIL`, or `reported`), for the standard output of a verification.
pub fn listing(entries: &[Entry]) -> String {
    let show = |x: Option<f64>| x.map_or("null".to_string(), |v| format!("{v:.6e}"));
    entries
        .iter()
        .map(|e| {
            format!(
                "{:<16} {:<26} {:>14} {:>14} {:<4} {:>10} {}\n",
                e.case,
                e.quantity,
                show(e.value),
                e.reference.map_or("-".into(), |v| format!("{v:.6e}")),
                e.unit,
                e.tolerance.map_or("-".into(), |t| t.to_string()),
                match e.pass {
                    Some(true) => "pass",
                    Some(false) => "FAIL",
                    None => "reported",
                }
            )
        })
        .collect()
}

/// The entries of a verification file, their verdicts recomputed.
pub fn read_entries(path: &Path) -> std::io::Result<Vec<Entry>> {
    let text = std::fs::read_to_string(path)?;
    let mut all: Vec<Entry> = serde_json::from_str(&text).map_err(|e| {
        std::io::Error::other(format!(
            "{} is not a list of verification entries: {e}",
            path.display()
        ))
    })?;
    for e in &mut all {
        e.pass = verdict(e.value, e.reference, e.tolerance);
    }
    Ok(all)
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
        let entries = match read_entries(&path) {
            Ok(all) => all.into_iter().filter(|e| !rerun(&e.case)).collect(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(e),
        };
        let report = VerifyReport { path, entries };
        report.flush()?;
        Ok(report)
    }

    /// Adds one entry and rewrites the file.
    pub fn push(&mut self, entry: Entry) -> std::io::Result<()> {
        let verdict = match entry.pass {
            Some(true) => "pass",
            Some(false) => "FAIL",
            None => "reported",
        };
        let tolerance = entry.tolerance.map(|t| t.to_string());
        if entry.failed() {
            tracing::warn!(
                case = %entry.case, quantity = %entry.quantity,
                value = ?entry.value, reference = ?entry.reference, unit = %entry.unit,
                tolerance = ?tolerance, verdict, "verify"
            );
        } else {
            tracing::info!(
                case = %entry.case, quantity = %entry.quantity,
                value = ?entry.value, reference = ?entry.reference, unit = %entry.unit,
                tolerance = ?tolerance, verdict, "verify"
            );
        }
        self.entries.push(entry);
        self.flush()
    }

    /// The entries so far, in the order pushed (kept ones of [`VerifyReport::update`] first).
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// The JSON file the report is mirrored to.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The verdict of the entries so far: print it (`{}`) and exit non-zero when
    /// [`Verdict::failed`] ([`Verdict::into_result`]).
    pub fn finish(&self) -> Verdict {
        Verdict::of(&self.path, &self.entries)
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
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        let path = dir.join("verify/solid.json");
        let mut r = VerifyReport::create(&path).unwrap();
        r.push(Entry::checked(
            "cantilever",
            "tip_deflection",
            1.5e-3,
            1.49e-3,
            "m",
            Tolerance::Relative(0.01),
        ))
        .unwrap();
        r.push(Entry::new("csm3", "freq", f64::NAN, None, "Hz"))
            .unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(v[0]["case"], "cantilever");
        assert_eq!(v[0]["reference"], 1.49e-3);
        assert_eq!(v[0]["tolerance"]["relative"], 0.01);
        assert_eq!(v[0]["pass"], true);
        assert!(v[1]["value"].is_null() && v[1]["reference"].is_null());
        assert!(v[1]["tolerance"].is_null() && v[1]["pass"].is_null());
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

    #[test]
    fn tolerances_are_absolute_or_relative() {
        let rel = Tolerance::Relative(0.02);
        assert!(rel.admits(1.019, 1.0) && rel.admits(-1.019, -1.0));
        assert!(!rel.admits(1.021, 1.0) && !rel.admits(0.979, 1.0));
        let abs = Tolerance::Absolute(1e-3);
        assert!(abs.admits(0.0009, 0.0) && abs.admits(-0.0009, 0.0));
        assert!(!abs.admits(0.0011, 0.0));
        assert!(!abs.admits(f64::NAN, 0.0) && !abs.admits(0.0, f64::INFINITY));
        let json = |t: Tolerance| serde_json::to_string(&t).unwrap();
        assert_eq!(json(rel), r#"{"relative":0.02}"#);
        assert_eq!(json(abs), r#"{"absolute":0.001}"#);
        assert_eq!(rel.to_string(), "±2%");
        assert_eq!(Tolerance::Relative(1e-6).to_string(), "±0.0001%");
        assert_eq!(abs.to_string(), "±1e-3");
    }

    #[test]
    fn verdict_fails_outside_tolerance_and_on_nan_never_on_reported() {
        let tol = Tolerance::Relative(5e-3);
        assert_eq!(
            Entry::checked("c", "q", 1.004, 1.0, "1", tol).pass,
            Some(true)
        );
        // outside the tolerance
        let e = Entry::checked("c", "q", 1.006, 1.0, "1", tol);
        assert_eq!(e.pass, Some(false));
        assert!(e.failed());
        // NaN where a reference exists: a failure, checked or not
        assert_eq!(
            Entry::checked("c", "q", f64::NAN, 1.0, "1", tol).pass,
            Some(false)
        );
        assert_eq!(
            Entry::new("c", "q", f64::NAN, Some(1.0), "1").pass,
            Some(false)
        );
        // a tolerance without a reference cannot pass
        let e = Entry::new("c", "q", 1.0, Some(f64::NAN), "1").within(tol);
        assert_eq!(e.pass, Some(false));
        // reported only: no verdict, whatever the value
        assert_eq!(Entry::reported("c", "q", 3.0, "1").pass, None);
        assert_eq!(Entry::reported("c", "q", f64::NAN, "1").pass, None);
        assert_eq!(Entry::new("c", "q", 3.0, Some(1.0), "1").pass, None);
    }

    #[test]
    fn finish_collects_the_failures_and_fails_the_run() {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        let path = dir.join("fluid.json");
        let mut r = VerifyReport::create(&path).unwrap();
        let abs = Tolerance::Absolute(0.02);
        r.push(Entry::checked("cavity", "max_dev_u", 0.01, 0.0, "-", abs))
            .unwrap();
        r.push(Entry::reported("cavity", "steps", 1234.0, "1"))
            .unwrap();
        let v = r.finish();
        assert_eq!((v.entries, v.passed, v.reported), (2, 1, 1));
        assert!(!v.failed());
        assert!(v.clone().into_result().is_ok());
        r.push(Entry::checked("cavity", "max_dev_v", 0.03, 0.0, "-", abs))
            .unwrap();
        r.push(Entry::checked("dam", "front", f64::NAN, 1.5, "-", abs))
            .unwrap();
        let v = r.finish();
        assert_eq!(v.failures.len(), 2);
        let text = v.to_string();
        assert!(
            text.contains("4 entries: 1 pass, 2 fail, 1 reported only"),
            "{text}"
        );
        assert!(
            text.contains("max_dev_v") && text.contains("±2e-2"),
            "{text}"
        );
        assert!(text.contains("front") && text.contains("null"), "{text}");
        assert!(!text.contains("steps"), "{text}");
        let e = v.into_result().unwrap_err();
        assert!(e.starts_with("2 of 4 entries failed"), "{e}");
        // the file says the same when read back (its verdicts recomputed)
        let again = Verdict::of_file(&path).unwrap();
        assert_eq!(again.failures.len(), 2);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
