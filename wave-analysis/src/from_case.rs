//! What the analysis of a run takes from its case (`case.toml`) instead of repeating it.
//!
//! A run's `analysis.toml` beside a `case.toml` (the case folder, or the copy `fsi run`
//! keeps in every run folder) names only what is the analysis's own: the window
//! (`transient_periods`, `ends_reflect`), where E_incident comes from, the gauges of eq. 23-24
//! and of the separation. The rest is the case's, read from the sections that own it:
//!
//! | `[analysis]` | from the case |
//! | --- | --- |
//! | `period`, `height`, `ramp_time` | `[waves]` |
//! | `depth` | `fluid.tank.depth` |
//! | `source_x` | `waves.generation_zone[1]`, the end of the generation zone |
//! | `absorber_x` | `waves.absorption_zone[0]`, the start of the absorption zone |
//! | `gauges` | `probes.gauges` (name and x) |
//! | `ice.x`, `ice.length`, `ice.thickness`, `ice.density` | `[fluid.tank.ice]` (`x0`, ...) |
//! | `ice.youngs_modulus`, `ice.poisson` | `solid.youngs_modulus`, `solid.poisson_ratio` |
//! | `ice_points` | `[[solid.probe]]`: name, `position[0]` − `fluid.tank.ice.x0` |
//!
//! A quantity given in both must agree (to 1e-12 relative): otherwise the analysis stops
//! with an error naming both places, so that a case changed in one place only is never
//! analysed with the old value.

use toml::{Table, Value};

/// One quantity of `[analysis]` that the case gives.
#[derive(Debug, Clone, PartialEq)]
pub struct Derived {
    /// Its place in `[analysis]`, e.g. `["ice", "x"]`.
    pub path: Vec<String>,
    /// Where in the case it comes from, e.g. `fluid.tank.ice.x0`.
    pub source: String,
    /// The value the case gives (for an ice point, `position[0]` − `x0` rounded to 1e-12 m).
    pub value: Value,
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Float(x) => Some(*x),
        Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn table<'a>(t: &'a Table, path: &[&str]) -> Option<&'a Table> {
    path.iter()
        .try_fold(t, |t, k| t.get(*k).and_then(Value::as_table))
}

/// The quantities of `[analysis]` that `case` gives (see the module doc), in a fixed order.
pub fn derived(case: &Table) -> Vec<Derived> {
    let mut out = Vec::new();
    let mut push = |path: &[&str], source: String, value: Value| {
        out.push(Derived {
            path: path.iter().map(|s| s.to_string()).collect(),
            source,
            value,
        })
    };
    if let Some(w) = table(case, &["waves"]) {
        for k in ["period", "height", "ramp_time"] {
            if let Some(v) = w.get(k) {
                push(&[k], format!("waves.{k}"), v.clone());
            }
        }
        let zone_edge = |k: &str, i: usize| {
            w.get(k)
                .and_then(Value::as_array)
                .and_then(|a| a.get(i))
                .cloned()
        };
        if let Some(v) = zone_edge("generation_zone", 1) {
            push(&["source_x"], "waves.generation_zone[1]".into(), v);
        }
        if let Some(v) = zone_edge("absorption_zone", 0) {
            push(&["absorber_x"], "waves.absorption_zone[0]".into(), v);
        }
    }
    if let Some(v) = table(case, &["fluid", "tank"]).and_then(|t| t.get("depth")) {
        push(&["depth"], "fluid.tank.depth".into(), v.clone());
    }
    let gauges = table(case, &["probes"])
        .and_then(|p| p.get("gauges"))
        .and_then(Value::as_array);
    for (i, g) in gauges.into_iter().flatten().enumerate() {
        let (Some(name), Some(x)) = (g.get("name").and_then(Value::as_str), g.get("x")) else {
            continue;
        };
        push(
            &["gauges", name],
            format!("probes.gauges[{i}].x"),
            x.clone(),
        );
    }
    let Some(ice) = table(case, &["fluid", "tank", "ice"]) else {
        return out;
    };
    for (k, from) in [
        ("x", "x0"),
        ("length", "length"),
        ("thickness", "thickness"),
        ("density", "density"),
    ] {
        if let Some(v) = ice.get(from) {
            push(&["ice", k], format!("fluid.tank.ice.{from}"), v.clone());
        }
    }
    let solid = table(case, &["solid"]);
    for (k, from) in [
        ("youngs_modulus", "youngs_modulus"),
        ("poisson", "poisson_ratio"),
    ] {
        if let Some(v) = solid.and_then(|s| s.get(from)) {
            push(&["ice", k], format!("solid.{from}"), v.clone());
        }
    }
    let x0 = ice.get("x0").and_then(number);
    let probes = solid.and_then(|s| s.get("probe")).and_then(Value::as_array);
    for (i, p) in probes.into_iter().flatten().enumerate() {
        let name = p.get("name").and_then(Value::as_str);
        let x = p
            .get("position")
            .and_then(Value::as_array)
            .and_then(|a| a.first())
            .and_then(number);
        if let (Some(name), Some(x), Some(x0)) = (name, x, x0) {
            push(
                &["ice_points", name],
                format!("solid.probe[{i}].position[0] - fluid.tank.ice.x0"),
                // rounded to 1e-12 m: 5.1 - 5.0 prints as 0.1, not 0.10000000000000009
                Value::Float(((x - x0) * 1e12).round() / 1e12),
            );
        }
    }
    out
}

/// Puts `d` into `analysis` (the `[analysis]` table) unless it is there; there, it must
/// agree. The error names both places and both values.
pub fn merge(analysis: &mut Table, d: &Derived) -> Result<(), String> {
    let (last, parents) = d.path.split_last().expect("a path has a key");
    let mut t = analysis;
    for k in parents {
        let entry = t
            .entry(k.clone())
            .or_insert_with(|| Value::Table(Table::new()));
        t = match entry.as_table_mut() {
            Some(t) => t,
            None => return Err(format!("analysis.{k} must be a table")),
        };
    }
    match t.get(last) {
        None => {
            t.insert(last.clone(), d.value.clone());
            Ok(())
        }
        Some(given) => {
            let same = match (number(given), number(&d.value)) {
                (Some(a), Some(b)) => (a - b).abs() <= 1e-12 * a.abs().max(b.abs()),
                _ => given == &d.value,
            };
            if same {
                Ok(())
            } else {
                Err(format!(
                    "analysis.{} = {given} in analysis.toml, but the case gives {} = {}: give it \
                     once, in case.toml (the analysis reads it from there)",
                    d.path.join("."),
                    d.source,
                    d.value
                ))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CASE: &str = r#"
[fluid.tank]
depth = 0.3
[fluid.tank.ice]
x0 = 1.5
length = 1.0
thickness = 0.01
density = 910.0
[waves]
period = 0.7
height = 0.017
ramp_time = 1.4
generation_zone = [0.0, 1.0]
absorption_zone = [3.0, 4.0]
[probes]
gauges = [{ name = "front", x = 1.2 }, { name = "rear", x = 2.8 }]
[solid]
youngs_modulus = 0.87e9
poisson_ratio = 0.3
[[solid.probe]]
name = "A"
position = [1.6, 0.2959]
"#;

    /// The number at the dotted path `p` of `t`.
    fn at(t: &Table, p: &str) -> Option<f64> {
        let (last, parents) = p
            .split('.')
            .collect::<Vec<_>>()
            .split_last()
            .map(|(l, r)| (*l, r.to_vec()))?;
        let t = parents
            .iter()
            .try_fold(t, |t, k| t.get(*k).and_then(Value::as_table))?;
        t.get(last).and_then(number)
    }

    #[test]
    fn the_case_fills_what_the_analysis_leaves_out() {
        let case: Table = CASE.parse().unwrap();
        let mut a: Table = "transient_periods = 3\n".parse().unwrap();
        for d in derived(&case) {
            merge(&mut a, &d).unwrap();
        }
        let get = |p: &str| at(&a, p);
        for (p, want) in [
            ("period", 0.7),
            ("height", 0.017),
            ("ramp_time", 1.4),
            ("depth", 0.3),
            ("source_x", 1.0),
            ("absorber_x", 3.0),
            ("gauges.front", 1.2),
            ("gauges.rear", 2.8),
            ("ice.x", 1.5),
            ("ice.length", 1.0),
            ("ice.thickness", 0.01),
            ("ice.density", 910.0),
            ("ice.youngs_modulus", 0.87e9),
            ("ice.poisson", 0.3),
            ("transient_periods", 3.0),
        ] {
            assert_eq!(get(p), Some(want), "{p}");
        }
        let a_point = get("ice_points.A").unwrap();
        assert!((a_point - 0.1).abs() < 1e-12, "{a_point}");
    }

    #[test]
    fn a_quantity_given_twice_must_agree() {
        let case: Table = CASE.parse().unwrap();
        let mut same: Table = "period = 0.7\nice = { x = 1.5 }\n".parse().unwrap();
        for d in derived(&case) {
            merge(&mut same, &d).unwrap();
        }
        let mut other: Table = "ice = { x = 2.0 }\n".parse().unwrap();
        let e = derived(&case)
            .iter()
            .try_for_each(|d| merge(&mut other, d))
            .unwrap_err();
        assert!(
            e.contains("analysis.ice.x = 2.0")
                && e.contains("fluid.tank.ice.x0 = 1.5")
                && e.contains("once, in case.toml"),
            "{e}"
        );
    }

    #[test]
    fn a_case_without_ice_gives_no_ice() {
        let case: Table = "[fluid.tank]\ndepth = 0.3\n".parse().unwrap();
        let d = derived(&case);
        assert_eq!(d.len(), 1);
        assert_eq!(d[0].source, "fluid.tank.depth");
    }
}
