//! Case files: one TOML file per case folder, `cases/<name>/case.toml`.
//!
//! Every crate owns, validates and documents its own section (`[solid]` belongs to
//! `solid-solver`, `[fluid]`, `[waves]` and `[probes]` to `fluid-solver`, `[coupling]` to
//! `coupler`, ...). A participant reads only its sections with [`section`]; unknown keys
//! *inside* a section are refused by `#[serde(deny_unknown_fields)]` on the section's struct,
//! and unknown top-level sections are refused by [`check_sections`], called by whoever reads
//! the whole case (the supervisor).
//!
//! Errors carry the file name and the line and column that `toml` reports, so a user sees
//! `cases/case19/case.toml: TOML parse error at line 12, column 1 ... unknown field `thicknes``.

use serde::de::{DeserializeOwned, DeserializeSeed, IgnoredAny, MapAccess, Visitor};
use std::fmt;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// A case file could not be read or one of its values is not allowed.
#[derive(Debug, thiserror::Error)]
pub enum CaseError {
    /// The file could not be read at all.
    #[error("cannot read case file {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// TOML syntax error, unknown or missing field, or wrong type; `message` is `toml`'s
    /// own text, which names the line, the column and the field.
    #[error("{}: {message}", path.display())]
    Syntax { path: PathBuf, message: String },
    /// A value parsed but is outside what is allowed.
    #[error("{}", invalid_text(path, field, value, allowed))]
    Invalid {
        path: Option<PathBuf>,
        field: String,
        value: String,
        allowed: String,
    },
}

fn invalid_text(path: &Option<PathBuf>, field: &str, value: &str, allowed: &str) -> String {
    let at = path
        .as_ref()
        .map(|p| format!("{}: ", p.display()))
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
pub fn require(
    ok: bool,
    field: &str,
    value: impl fmt::Display,
    allowed: &str,
) -> Result<(), CaseError> {
    if ok {
        Ok(())
    } else {
        Err(CaseError::invalid(field, value, allowed))
    }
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

/// Refuses top-level keys of `text` that are not in `allowed`.
pub fn check_sections(text: &str, allowed: &[&str], path: &Path) -> Result<(), CaseError> {
    let syntax = |message: String| CaseError::Syntax {
        path: path.to_path_buf(),
        message,
    };
    let table: toml::Table = toml::from_str(text).map_err(|e| syntax(e.to_string()))?;
    for key in table.keys() {
        if !allowed.contains(&key.as_str()) {
            return Err(syntax(format!(
                "unknown section [{key}]; allowed sections are {}",
                allowed
                    .iter()
                    .map(|s| format!("[{s}]"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    Ok(())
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
}
