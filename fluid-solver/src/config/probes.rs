//! `[probes]` of the case file: the wave gauges and point probes of a tank run.

use serde::Deserialize;

/// A wave gauge: elevation from α integrated over the column at `x`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Gauge {
    /// Name (CSV column).
    pub name: String,
    /// Position along the tank (m).
    pub x: f64,
}

/// A point probe: U, the total pressure p and α of the cell that holds (x, y).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Point {
    /// Name (CSV columns `<name>_ux`, `<name>_uy`, `<name>_p`, `<name>_alpha`).
    pub name: String,
    /// Position along the tank (m).
    pub x: f64,
    /// Height above the tank bottom (m).
    pub y: f64,
}

/// `[probes]` of the case file.
///
/// ```toml
/// [probes]
/// gauges = [{ name = "gauge1", x = 3.0 }, { name = "gauge2", x = 8.0 }]
/// points = [{ name = "p1", x = 3.0, y = 0.85 }]   # U (m/s), total p (Pa) and α
/// ```
#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct ProbesConfig {
    /// Wave gauges; default none.
    #[serde(default)]
    pub gauges: Vec<Gauge>,
    /// Point probes of U and p; default none.
    #[serde(default)]
    pub points: Vec<Point>,
}

impl ProbesConfig {
    /// Every gauge and point inside a tank of `length` × `height` (m).
    pub fn validate(&self, length: f64, height: f64) -> Result<(), ipc_schema::case::CaseError> {
        use ipc_schema::case::{require, require_unique};
        require_unique(self.gauges.iter().map(|g| g.name.as_str()), |k| {
            format!("probes.gauges[{k}].name")
        })?;
        require_unique(self.points.iter().map(|p| p.name.as_str()), |k| {
            format!("probes.points[{k}].name")
        })?;
        let names = (self.gauges.iter().enumerate())
            .map(|(k, g)| (format!("probes.gauges[{k}].name"), &g.name))
            .chain(
                (self.points.iter().enumerate())
                    .map(|(k, p)| (format!("probes.points[{k}].name"), &p.name)),
            );
        for (field, name) in names {
            require(
                !name.is_empty() && !name.contains([',', '"', '\n', '\r']),
                &field,
                format!("\"{name}\""),
                "must be a non-empty CSV column name without commas, quotes or line breaks",
            )?;
        }
        let inside = format!("must lie inside the tank (0, {length})");
        for (k, g) in self.gauges.iter().enumerate() {
            let f = format!("probes.gauges[{k}].x");
            require(
                g.x.is_finite() && g.x > 0.0 && g.x < length,
                &f,
                g.x,
                &inside,
            )?;
        }
        for (k, p) in self.points.iter().enumerate() {
            let f = format!("probes.points[{k}].x");
            require(
                p.x.is_finite() && p.x > 0.0 && p.x < length,
                &f,
                p.x,
                &inside,
            )?;
            let f = format!("probes.points[{k}].y");
            let h = format!("must lie inside the tank (0, {height}) above the bottom");
            require(p.y.is_finite() && p.y > 0.0 && p.y < height, &f, p.y, &h)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Class "duplicate names": two gauges (or points) of one name would give a CSV with two
    /// columns of that name.
    #[test]
    fn duplicate_probe_names_are_refused() {
        let text = "[probes]\ngauges = [{ name = \"g1\", x = 3.0 }, { name = \"g1\", x = 4.0 }]\n";
        let p: ProbesConfig =
            ipc_schema::case::required_section(text, "probes", std::path::Path::new("c.toml"))
                .unwrap();
        let e = p.validate(12.0, 1.5).unwrap_err().to_string();
        assert_eq!(
            e,
            "invalid value probes.gauges[1].name = \"g1\": must be unique: probes.gauges[0].name \
             has the same name (names are CSV column names)"
        );
        let p = ProbesConfig {
            gauges: vec![],
            points: vec![
                Point {
                    name: "p".into(),
                    x: 1.0,
                    y: 0.5,
                },
                Point {
                    name: "q".into(),
                    x: 1.0,
                    y: 0.5,
                },
                Point {
                    name: "p".into(),
                    x: 2.0,
                    y: 0.5,
                },
            ],
        };
        let e = p.validate(12.0, 1.5).unwrap_err().to_string();
        assert!(
            e.contains("probes.points[2].name = \"p\": must be unique"),
            "{e}"
        );
        let p = ProbesConfig {
            gauges: vec![Gauge {
                name: "a,b".into(),
                x: 1.0,
            }],
            points: vec![],
        };
        let e = p.validate(12.0, 1.5).unwrap_err().to_string();
        assert!(e.contains("probes.gauges[0].name = \"a,b\""), "{e}");
    }
}
