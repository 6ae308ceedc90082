//! Case files: one TOML file per case folder, `cases/<name>/case.toml`.
//!
//! Every crate owns, validates and documents its own section (`[solid]` belongs to
//! `solid-solver`, `[fluid]`, `[waves]` and `[probes]` to `fluid-solver`, `[coupling]` to
//! `coupler`, ...). A participant reads only its sections with [`section`]; unknown keys
//! *inside* a section (sub-tables included) are refused by `#[serde(deny_unknown_fields)]` on
//! the section's struct, and unknown top-level sections by every read through [`section`] /
//! [`required_section`], against the one list [`SECTIONS`] (so a misspelt `[wave]` for
//! `[waves]` is an error in every executable, not a run of still water).
//!
//! Messages name the file the user edited: a participant started by `fsi run` reads the run's
//! copy of the case (`results/<case>/<run-id>/case/`), and the supervisor passes the copy's
//! and the original's folders in [`ENV_CASE_COPY`] and [`ENV_CASE_SOURCE`]; every path shown
//! by a [`CaseError`] below the copy is shown below the original instead.
//!
//! Errors carry the file name and the line and column that `toml` reports, so a user sees
//! `cases/case19/case.toml: TOML parse error at line 12, column 1 ... unknown field `thicknes``.

use serde::de::{DeserializeOwned, DeserializeSeed, IgnoredAny, MapAccess, Visitor};
use std::fmt;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// Every top-level section a case file may have, with the executable (crate) that owns,
/// reads and documents it. A section not listed here is refused by every reader.
pub const SECTIONS: &[(&str, &str)] = &[
    ("coupling", "coupler"),
    ("fluid", "fluid-solver"),
    ("waves", "fluid-solver"),
    ("probes", "fluid-solver"),
    ("solid", "solid-solver"),
    ("beam", "beam-solver (solid-solver crate)"),
    ("dummy", "the dummy participants of fsi-tests"),
];

/// Set by `fsi run` for its children: the folder of the case as the user gave it.
pub const ENV_CASE_SOURCE: &str = "FSI_CASE_SOURCE";
/// Set by `fsi run` for its children: the run's copy of that folder, which they read.
pub const ENV_CASE_COPY: &str = "FSI_CASE_COPY";

/// `path` as the user knows it: below [`ENV_CASE_SOURCE`] when it lies below
/// [`ENV_CASE_COPY`] (both set by `fsi run`), else unchanged.
pub fn shown_path(path: &Path) -> PathBuf {
    let (Some(copy), Some(source)) = (
        std::env::var_os(ENV_CASE_COPY),
        std::env::var_os(ENV_CASE_SOURCE),
    ) else {
        return path.to_path_buf();
    };
    map_copy(path, Path::new(&copy), Path::new(&source))
}

fn map_copy(path: &Path, copy: &Path, source: &Path) -> PathBuf {
    match path.strip_prefix(copy) {
        Ok(rest) if !copy.as_os_str().is_empty() => source.join(rest),
        _ => path.to_path_buf(),
    }
}

/// A case file could not be read or one of its values is not allowed.
#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    /// The file could not be read at all.
    #[error("cannot read case file {}: {source}", shown_path(path).display())]
    Read {
        /// The case file as opened (shown as the original below [`ENV_CASE_SOURCE`]).
        path: PathBuf,
        /// The I/O error of the read.
        source: std::io::Error,
    },
    /// TOML syntax error, unknown or missing field, or wrong type; `message` is `toml`'s
    /// own text, which names the line, the column and the field.
    #[error("{}: {message}", shown_path(path).display())]
    Syntax {
        /// The case file as opened (shown as the original below [`ENV_CASE_SOURCE`]).
        path: PathBuf,
        /// `toml`'s error text, or this crate's for a missing or unknown section.
        message: String,
    },
    /// A value parsed but is outside what is allowed.
    #[error("{}", invalid_text(path, field, value, allowed))]
    Invalid {
        /// The case file, once attached by [`CaseError::in_file`]; `None` before.
        path: Option<PathBuf>,
        /// Dotted key of the refused value (`solid.thickness`).
        field: String,
        /// The refused value as written in messages.
        value: String,
        /// What would be accepted (`must be > 0`).
        allowed: String,
    },
}

fn invalid_text(path: &Option<PathBuf>, field: &str, value: &str, allowed: &str) -> String {
    let at = path
        .as_ref()
        .map(|p| format!("{}: ", shown_path(p).display()))
        .unwrap_or_default();
    format!("{at}invalid value {field} = {value}: {allowed}")
}

impl CaseError {
    /// A value error, to be returned by a section's `validate()`; `field` is the dotted key
    /// (`solid.thickness`), `allowed` says what would be accepted (`must be > 0`).
    pub fn invalid(
        field: impl Into<String>,
        value: impl fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        CaseError::Invalid {
            path: None,
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// Attaches the case file's path to a value error (no-op for the other kinds).
    pub fn in_file(mut self, file: &Path) -> Self {
        if let CaseError::Invalid { path, .. } = &mut self {
            *path = Some(file.to_path_buf());
        }
        self
    }
}

/// Shorthand for `validate()` functions: `Err` unless `ok`.
///
/// A refused value that is a non-finite number (`inf`, `-inf`, `nan`: TOML has all three)
/// is told that it must be finite first: `must be >= coupling.dt` becomes `must be a finite
/// number >= coupling.dt`, since inf *is* ≥ dt and the plain message would be wrong.
pub fn require(
    ok: bool,
    field: &str,
    value: impl fmt::Display,
    allowed: &str,
) -> Result<(), CaseError> {
    if ok {
        return Ok(());
    }
    let value = value.to_string();
    let non_finite = value.trim().parse::<f64>().is_ok_and(|v| !v.is_finite());
    if non_finite {
        return Err(CaseError::invalid(field, value, finite_text(allowed)));
    }
    Err(CaseError::invalid(field, value, allowed))
}

/// `allowed` with "a finite number" in front (see [`require`]).
fn finite_text(allowed: &str) -> String {
    const FINITE: &str = "must be a finite number";
    if allowed.starts_with(FINITE) {
        return allowed.to_string();
    }
    match allowed.strip_prefix("must be ") {
        Some(rest)
            if rest.starts_with(['>', '<', '=', '!'])
                || rest.starts_with("in ")
                || rest.starts_with("in(")
                || rest.starts_with("between ") =>
        {
            format!("{FINITE} {rest}")
        }
        Some(rest) => format!("{FINITE} ({rest})"),
        None => format!("{FINITE}; {allowed}"),
    }
}

/// Memory a mesh may plan to use, bytes, and where the figure comes from: `MemAvailable`
/// of `/proc/meminfo`, else [`FALLBACK_MEMORY`].
pub fn memory_available() -> (f64, &'static str) {
    let kib = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find_map(|l| l.strip_prefix("MemAvailable:"))
            .and_then(|v| v.split_whitespace().next()?.parse::<f64>().ok())
    });
    match kib {
        Some(k) if k > 0.0 => (k * 1024.0, "MemAvailable of /proc/meminfo"),
        _ => (
            FALLBACK_MEMORY,
            "the fixed cap where /proc/meminfo is unreadable",
        ),
    }
}

/// [`memory_available`] where `/proc/meminfo` cannot be read: 8 GiB.
pub const FALLBACK_MEMORY: f64 = 8.0 * 1024.0 * 1024.0 * 1024.0;

/// Refuses a mesh of `cells` cells (computed in f64, so that no count overflows) at about
/// `bytes_per_cell` bytes each when it needs more than the memory available, naming the
/// `field` and `value` that set its size, the estimate and the limit; checked before any
/// allocation.
pub fn require_memory(
    field: &str,
    value: impl fmt::Display,
    what: &str,
    cells: f64,
    bytes_per_cell: f64,
) -> Result<(), CaseError> {
    let (limit, source) = memory_available();
    let bytes = cells * bytes_per_cell;
    if cells.is_finite() && bytes <= limit {
        return Ok(());
    }
    Err(CaseError::invalid(
        field,
        value,
        format!(
            "{what} would have about {cells:.3e} cells, about {:.3e} GB at {bytes_per_cell}              bytes per cell, more than the {:.1} GB of memory available ({source}); use a              coarser mesh",
            bytes / 1e9,
            limit / 1e9
        ),
    ))
}

/// Refuses the first name that occurs twice in `names` (CSV column prefixes), naming the
/// field of the second one (`field(k)` for entry k).
pub fn require_unique<'a>(
    names: impl IntoIterator<Item = &'a str>,
    field: impl Fn(usize) -> String,
) -> Result<(), CaseError> {
    let mut seen: std::collections::HashMap<&str, usize> = std::collections::HashMap::new();
    for (k, n) in names.into_iter().enumerate() {
        if let Some(first) = seen.insert(n, k) {
            return Err(CaseError::invalid(
                field(k),
                format!("\"{n}\""),
                format!(
                    "must be unique: {} has the same name (names are CSV column names)",
                    field(first)
                ),
            ));
        }
    }
    Ok(())
}

/// Reads the file at `path`.
pub fn read(path: &Path) -> Result<String, CaseError> {
    std::fs::read_to_string(path).map_err(|source| CaseError::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Deserializes the top-level table `name` of the TOML document `text` into `T`, ignoring
/// every other section. Returns `Ok(None)` when the section is absent. `path` is used in
/// messages only.
///
/// The document is deserialized in one pass (not re-parsed from a `toml::Value`), so that
/// errors inside the section keep their line and column.
pub fn section<T: DeserializeOwned>(
    text: &str,
    name: &str,
    path: &Path,
) -> Result<Option<T>, CaseError> {
    let syntax = |e: toml::de::Error| CaseError::Syntax {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    check_top_level(text, path)?;
    let de = toml::Deserializer::parse(text).map_err(syntax)?;
    SectionSeed::<T> {
        name,
        _t: PhantomData,
    }
    .deserialize(de)
    .map_err(syntax)
}

/// Like [`section`], but a missing section is an error naming it.
pub fn required_section<T: DeserializeOwned>(
    text: &str,
    name: &str,
    path: &Path,
) -> Result<T, CaseError> {
    section(text, name, path)?.ok_or_else(|| CaseError::Syntax {
        path: path.to_path_buf(),
        message: format!("missing section [{name}]"),
    })
}

/// Refuses a top-level key of `text` that is not a section of [`SECTIONS`] (the first one,
/// with its line, the sections allowed and their owners); every [`section`] read does this.
pub fn check_top_level(text: &str, path: &Path) -> Result<(), CaseError> {
    let names: Vec<&str> = SECTIONS.iter().map(|s| s.0).collect();
    check_sections(text, &names, path)
}

/// Refuses top-level keys of `text` that are not in `allowed`; the message names the file,
/// the section, its line and the allowed names (with their owners when they are in
/// [`SECTIONS`]).
pub fn check_sections(text: &str, allowed: &[&str], path: &Path) -> Result<(), CaseError> {
    let syntax = |message: String| CaseError::Syntax {
        path: path.to_path_buf(),
        message,
    };
    let table = toml::de::DeTable::parse(text).map_err(|e| syntax(e.to_string()))?;
    let mut unknown: Vec<(usize, String)> = table
        .get_ref()
        .keys()
        .filter(|k| !allowed.contains(&k.get_ref().as_ref()))
        .map(|k| (k.span().start, k.get_ref().to_string()))
        .collect();
    unknown.sort();
    let Some((at, key)) = unknown.into_iter().next() else {
        return Ok(());
    };
    let line = text[..at.min(text.len())].matches('\n').count() + 1;
    let list = allowed
        .iter()
        .map(|s| match SECTIONS.iter().find(|(n, _)| n == s) {
            Some((_, owner)) => format!("[{s}] ({owner})"),
            None => format!("[{s}]"),
        })
        .collect::<Vec<_>>()
        .join(", ");
    let hint = allowed
        .iter()
        .filter(|a| edit_distance(a, &key) <= 2)
        .min_by_key(|a| edit_distance(a, &key))
        .map(|a| format!(" (did you mean [{a}]?)"))
        .unwrap_or_default();
    Err(syntax(format!(
        "line {line}: unknown section [{key}]{hint}; allowed sections are {list}"
    )))
}

/// Levenshtein distance (for the "did you mean" of a misspelt section).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

struct SectionSeed<'a, T> {
    name: &'a str,
    _t: PhantomData<T>,
}

impl<'de, T: DeserializeOwned> DeserializeSeed<'de> for SectionSeed<'_, T> {
    type Value = Option<T>;
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Option<T>, D::Error> {
        d.deserialize_map(self)
    }
}

impl<'de, T: DeserializeOwned> Visitor<'de> for SectionSeed<'_, T> {
    type Value = Option<T>;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a case file with an optional [{}] table", self.name)
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Option<T>, A::Error> {
        let mut found = None;
        while let Some(key) = map.next_key::<String>()? {
            if key == self.name {
                found = Some(map.next_value::<T>()?);
            } else {
                map.next_value::<IgnoredAny>()?;
            }
        }
        Ok(found)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Demo {
        thickness: f64,
        #[serde(default)]
        cells: u32,
    }

    fn p() -> &'static Path {
        Path::new("cases/x/case.toml")
    }

    #[test]
    fn reads_only_its_section() {
        let text = "[fluid]\nanything = 'goes'\n[solid]\nthickness = 0.01\n";
        let d: Demo = required_section(text, "solid", p()).unwrap();
        assert_eq!(d.thickness, 0.01);
        assert_eq!(d.cells, 0);
        assert!(section::<Demo>(text, "coupling", p()).unwrap().is_none());
    }

    #[test]
    fn unknown_field_names_field_file_and_line() {
        let text = "[fluid]\na = 1\n[solid]\nthickness = 0.01\nthicknes = 2\n";
        let msg = section::<Demo>(text, "solid", p()).unwrap_err().to_string();
        assert!(msg.contains("cases/x/case.toml"), "{msg}");
        assert!(msg.contains("thicknes"), "{msg}");
        assert!(msg.contains("line 5"), "{msg}");
    }

    #[test]
    fn missing_field_and_section_are_named() {
        let msg = section::<Demo>("[solid]\ncells = 3\n", "solid", p())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("thickness"), "{msg}");
        let msg = required_section::<Demo>("", "solid", p())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("missing section [solid]"), "{msg}");
    }

    #[test]
    fn invalid_value_message() {
        let e = require(false, "solid.thickness", -1.0, "must be > 0")
            .unwrap_err()
            .in_file(p());
        assert_eq!(
            e.to_string(),
            "cases/x/case.toml: invalid value solid.thickness = -1: must be > 0"
        );
    }

    #[test]
    fn unknown_sections_refused() {
        let msg = check_sections("[solid]\n[sold]\n", &["solid", "fluid"], p())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("unknown section [sold]"), "{msg}");
        check_sections("[solid]\n", &["solid"], p()).unwrap();
    }

    /// Class "unknown sections": every section read refuses a top-level name outside
    /// SECTIONS, with the file, the line, the name, a suggestion and the allowed names.
    #[test]
    fn every_section_read_refuses_unknown_top_level_sections() {
        let text = "[solid]\nthickness = 0.01\n\n[wave]\nheight = 0.1\n";
        for e in [
            section::<Demo>(text, "solid", p()).unwrap_err(),
            required_section::<Demo>(text, "solid", p()).unwrap_err(),
            section::<IgnoredAny>(text, "fluid", p()).unwrap_err(),
        ] {
            let msg = e.to_string();
            assert_eq!(
                msg,
                "cases/x/case.toml: line 4: unknown section [wave] (did you mean [waves]?); \
                 allowed sections are [coupling] (coupler), [fluid] (fluid-solver), [waves] \
                 (fluid-solver), [probes] (fluid-solver), [solid] (solid-solver), [beam] \
                 (beam-solver (solid-solver crate)), [dummy] (the dummy participants of \
                 fsi-tests)"
            );
        }
        // a dotted key or inline table at the top level is a section too
        let msg = section::<Demo>("waves.height = 1\nsolidd = { a = 1 }\n", "solid", p())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("line 2: unknown section [solidd]"), "{msg}");
        // unknown sub-tables are refused by the section's own struct
        let msg = section::<Demo>("[solid]\nthickness = 1.0\n[solid.extra]\n", "solid", p())
            .unwrap_err()
            .to_string();
        assert!(msg.contains("unknown field `extra`"), "{msg}");
    }

    /// Class "non-finite numbers": inf and nan are told to be finite, whatever the bound.
    #[test]
    fn non_finite_values_are_told_to_be_finite() {
        let e = require(
            false,
            "coupling.end_time",
            f64::INFINITY,
            "must be >= coupling.dt = 0.01 (s)",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "invalid value coupling.end_time = inf: must be a finite number >= coupling.dt = 0.01 (s)"
        );
        let e = require(false, "x", f64::NAN, "must be a time > 0 (s)")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "invalid value x = NaN: must be a finite number (a time > 0 (s))"
        );
        let e = require(false, "x", f64::NEG_INFINITY, "the sheet must lie inside")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "invalid value x = -inf: must be a finite number; the sheet must lie inside"
        );
        let e = require(false, "x", 5.0, "must be >= 7")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "invalid value x = 5: must be >= 7");
    }

    #[test]
    fn duplicate_names_are_refused() {
        let e = require_unique(["a", "b", "a"], |k| format!("probes.gauges[{k}].name"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "invalid value probes.gauges[2].name = \"a\": must be unique: probes.gauges[0].name \
             has the same name (names are CSV column names)"
        );
        require_unique(["a", "b"], |k| k.to_string()).unwrap();
    }

    #[test]
    fn huge_meshes_are_refused_with_the_estimate() {
        let e = require_memory("fluid.tank.dx", 1e-6, "the tank", 6e12, 2000.0)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(
                "invalid value fluid.tank.dx = 0.000001: the tank would have about 6.000e12 cells"
            ),
            "{e}"
        );
        require_memory("x", 1, "a mesh", 1000.0, 2000.0).unwrap();
        assert!(require_memory("x", 1, "a mesh", f64::INFINITY, 1.0).is_err());
    }

    #[test]
    fn paths_of_the_run_copy_are_shown_as_the_original() {
        let copy = Path::new("results/case01/r1/case");
        let source = Path::new("cases/case01");
        assert_eq!(
            map_copy(&copy.join("case.toml"), copy, source),
            PathBuf::from("cases/case01/case.toml")
        );
        assert_eq!(
            map_copy(Path::new("other/case.toml"), copy, source),
            PathBuf::from("other/case.toml")
        );
    }
}
