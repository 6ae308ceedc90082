//! What the fluid and the solid of one case must agree on, checked once where both are
//! known: by `fsi run` on the case file before any process starts (the sections belong to
//! other crates, so they are read here as plain TOML values; each participant validates its
//! own section in full), and by the coupler on the two interface geometries of the
//! handshake ([`crate::mapping::check_interfaces_meet`]).
//!
//! The ice sheet of the fluid (`fluid.tank.ice`: `x0`, `length`, `thickness`, `density`) is
//! the hole the fluid's mesh leaves for the solid at its equilibrium draft; the solid
//! (`[solid]` or `[beam]`: `origin`, `length`, `thickness`, `density`) must be that body:
//!
//! | fluid | solid |
//! | --- | --- |
//! | `ice.density` | `density` |
//! | `ice.length` | `length` |
//! | `ice.thickness` | `thickness` |
//! | `ice.x0` | `origin[0]` |
//! | `tank.depth − ice.density ice.thickness / 1000` (the draft) | `origin[1]` |
//!
//! Lengths agree within [`LENGTH_TOLERANCE`], the density within [`DENSITY_TOLERANCE`]
//! (relative). A case without `fluid.tank.ice` or without a solid section is not checked
//! (the dummy participants, the fluid's own verification cases).

use ipc_schema::case::CaseError;
use std::path::Path;

/// Largest difference of two lengths that must agree, m (the 5 decimals a case file gives
/// the draft with, `origin = [2.0, 0.89095]`, are exact to it).
pub const LENGTH_TOLERANCE: f64 = 1e-6;
/// Largest relative difference of the two densities.
pub const DENSITY_TOLERANCE: f64 = 1e-9;
/// Water density of the fluid's equilibrium draft (fluid-solver's `RHO_WATER`), kg/m³.
pub const RHO_WATER: f64 = 1000.0;

fn number(v: Option<&toml::Value>) -> Option<f64> {
    match v? {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// Checks the case text (`path` for messages; the case as the user gave it).
pub fn check(text: &str, path: &Path) -> Result<(), CaseError> {
    let Ok(doc) = toml::from_str::<toml::Table>(text) else {
        return Ok(()); // syntax errors are the section readers' to report, with their line
    };
    let fluid = doc.get("fluid").and_then(|f| f.get("tank"));
    let Some(ice) = fluid.and_then(|t| t.get("ice")) else {
        return Ok(());
    };
    let depth = number(fluid.and_then(|t| t.get("depth")));
    let (name, solid) = match (doc.get("solid"), doc.get("beam")) {
        (Some(s), _) => ("solid", s),
        (None, Some(b)) => ("beam", b),
        (None, None) => return Ok(()),
    };
    let ice_of = |k: &str| number(ice.get(k));
    let solid_of = |k: &str| number(solid.get(k));
    let origin: Vec<Option<f64>> = match solid.get("origin") {
        Some(toml::Value::Array(a)) => a.iter().map(|v| number(Some(v))).collect(),
        _ => vec![Some(0.0), Some(0.0)], // the solid's default origin
    };
    let at = |i: usize| origin.get(i).copied().flatten();
    let draft_y = match (depth, ice_of("density"), ice_of("thickness")) {
        (Some(h), Some(r), Some(t)) => Some(h - r * t / RHO_WATER),
        _ => None,
    };
    // (fluid key, its value, solid field, its value, tolerance, relative)
    type Pair<'a> = (&'a str, Option<f64>, String, Option<f64>, f64, bool);
    let pairs: [Pair; 5] = [
        (
            "density",
            ice_of("density"),
            format!("{name}.density"),
            solid_of("density"),
            DENSITY_TOLERANCE,
            true,
        ),
        (
            "length",
            ice_of("length"),
            format!("{name}.length"),
            solid_of("length"),
            LENGTH_TOLERANCE,
            false,
        ),
        (
            "thickness",
            ice_of("thickness"),
            format!("{name}.thickness"),
            solid_of("thickness"),
            LENGTH_TOLERANCE,
            false,
        ),
        (
            "x0",
            ice_of("x0"),
            format!("{name}.origin[0]"),
            at(0),
            LENGTH_TOLERANCE,
            false,
        ),
        (
            "depth - density thickness / 1000 (the ice's bottom at its equilibrium draft)",
            draft_y,
            format!("{name}.origin[1]"),
            at(1),
            LENGTH_TOLERANCE,
            false,
        ),
    ];
    for (ice_key, fluid_value, solid_field, solid_value, tol, relative) in pairs {
        // a value missing or of the wrong type is the owning reader's to report
        let (Some(f), Some(s)) = (fluid_value, solid_value) else {
            continue;
        };
        let scale = if relative { f.abs().max(s.abs()) } else { 1.0 };
        if (f - s).abs() <= tol * scale {
            continue;
        }
        let fluid_field = if ice_key.starts_with("depth") {
            format!("fluid.tank.{ice_key}")
        } else {
            format!("fluid.tank.ice.{ice_key}")
        };
        return Err(CaseError::invalid(
            solid_field,
            s,
            format!(
                "must agree with {fluid_field} = {f} (the fluid's ice sheet that the solid \
                 is coupled to), within {}{tol}",
                if relative { "a relative " } else { "" }
            ),
        )
        .in_file(path));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const CASE: &str = "[fluid.tank]\nlength = 6.0\ndepth = 0.9\n[fluid.tank.ice]\nx0 = 2.0\n\
                        length = 1.0\nthickness = 0.01\ndensity = 905.0\n\
                        [solid]\nlength = 1.0\nthickness = 0.01\norigin = [2.0, 0.89095]\n\
                        density = 905.0\n";

    /// Class "quantities both participants must agree on": density, length, thickness and
    /// position of the ice in the fluid and of the solid.
    #[test]
    fn the_solid_must_be_the_fluids_ice() {
        let p = Path::new("cases/x/case.toml");
        check(CASE, p).unwrap();
        check(&CASE.replace("[solid]", "[beam]"), p).unwrap();
        let e = check(
            &CASE.replace(
                "origin = [2.0, 0.89095]\ndensity = 905.0",
                "origin = [2.0, 0.89095]\ndensity = 917.0",
            ),
            p,
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "cases/x/case.toml: invalid value solid.density = 917: must agree with \
             fluid.tank.ice.density = 905 (the fluid's ice sheet that the solid is coupled \
             to), within a relative 0.000000001"
        );
        let e = check(&CASE.replace("[2.0, 0.89095]", "[2.04, 0.89095]"), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("solid.origin[0] = 2.04: must agree with fluid.tank.ice.x0 = 2"),
            "{e}"
        );
        let e = check(&CASE.replace("[2.0, 0.89095]", "[2.0, 0.9]"), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("solid.origin[1] = 0.9: must agree with fluid.tank.depth"),
            "{e}"
        );
        let e = check(
            &CASE.replace("[solid]\nlength = 1.0", "[beam]\nlength = 1.2"),
            p,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("beam.length = 1.2: must agree with fluid.tank.ice.length = 1"),
            "{e}"
        );
        // nothing to compare without an ice sheet or a solid
        check("[fluid.tank]\ndepth = 1.0\n[solid]\ndensity = 1.0\n", p).unwrap();
        check("[dummy]\nlength = 1.0\n", p).unwrap();
    }
}
