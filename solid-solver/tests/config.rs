//! `[solid]` input errors: each names the field, the value and what is allowed; none panics.

use ipc_schema::case::section;
use solid_solver::SolidConfig;
use std::path::Path;

const BASE: &str = r#"
[fluid]
anything = 1
[solid]
length = 1.0
thickness = 0.01
cells = [10, 2]
density = 905.0
youngs_modulus = 1.6e9
poisson_ratio = 0.4
"#;

fn error_of(extra: &str, replace: Option<(&str, &str)>) -> String {
    let mut text = BASE.to_string();
    if let Some((a, b)) = replace {
        text = text.replace(a, b);
    }
    text.push_str(extra);
    let path = Path::new("cases/x/case.toml");
    match section::<SolidConfig>(&text, "solid", path) {
        Err(e) => e.to_string(),
        Ok(None) => "no section".into(),
        Ok(Some(cfg)) => match cfg.validate() {
            Err(e) => e.in_file(path).to_string(),
            Ok(()) => "valid".into(),
        },
    }
}

#[test]
fn base_case_is_valid() {
    assert_eq!(error_of("", None), "valid");
}

#[test]
fn value_errors_name_field_value_and_range() {
    let cases = [
        (
            ("thickness = 0.01", "thickness = -0.01"),
            "cases/x/case.toml: invalid value solid.thickness = -0.01: must be a finite number > 0",
        ),
        (
            ("density = 905.0", "density = 0.0"),
            "cases/x/case.toml: invalid value solid.density = 0: must be a finite number > 0",
        ),
        (
            ("youngs_modulus = 1.6e9", "youngs_modulus = -5.0"),
            "cases/x/case.toml: invalid value solid.youngs_modulus = -5: must be a finite number > 0",
        ),
        (
            ("poisson_ratio = 0.4", "poisson_ratio = 0.5"),
            "cases/x/case.toml: invalid value solid.poisson_ratio = 0.5: must lie in (-1, 0.5)",
        ),
        (
            ("poisson_ratio = 0.4", "poisson_ratio = -1.0"),
            "cases/x/case.toml: invalid value solid.poisson_ratio = -1: must lie in (-1, 0.5)",
        ),
        (
            ("cells = [10, 2]", "cells = [10, 0]"),
            "cases/x/case.toml: invalid value solid.cells[1] = 0: must be at least 1 (and at most 100000)",
        ),
    ];
    for ((a, b), want) in cases {
        assert_eq!(error_of("", Some((a, b))), want);
    }
    // beyond the fixed cap (if the machine's memory holds it: else the memory estimate,
    // see a_mesh_beyond_the_memory_is_refused)
    let msg = error_of("", Some(("cells = [10, 2]", "cells = [1000, 300]")));
    assert!(
        msg.contains("at most 250000 cells in all") || msg.contains("of memory available"),
        "{msg}"
    );
}

#[test]
fn constrained_point_outside_the_body() {
    let msg = error_of(
        "[[solid.fixed]]\npoint = [1.5, 0.0]\ncomponents = \"x\"\n",
        None,
    );
    assert_eq!(
        msg,
        "cases/x/case.toml: invalid value solid.fixed[0].point = [1.5, 0]: lies outside the body \
         x in [0, 1], y in [0, 0.01]"
    );
    let msg = error_of("[[solid.fixed]]\npatch = \"middle\"\n", None);
    assert_eq!(
        msg,
        "cases/x/case.toml: invalid value solid.fixed[0].patch = \"middle\": must be one of \
         \"bottom\", \"right\", \"top\", \"left\""
    );
    // an unknown choice is refused as the file is read: the line, the value, the choices
    let msg = error_of("[[solid.fixed]]\ncomponents = \"z\"\n", None);
    assert!(
        msg.contains("components = \"z\"")
            && msg.contains("unknown variant `z`, expected one of `x`, `y`, `xy`"),
        "{msg}"
    );
}

#[test]
fn unknown_and_missing_fields_and_bad_expressions() {
    let msg = error_of("thicknes = 3\n", None);
    assert!(
        msg.contains("cases/x/case.toml") && msg.contains("thicknes"),
        "{msg}"
    );
    assert!(msg.contains("line 11"), "{msg}");
    let msg = error_of("", Some(("density = 905.0\n", "")));
    assert!(msg.contains("missing field `density`"), "{msg}");
    let msg = error_of(
        "[[solid.traction]]\npatch = \"top\"\ny = \"-9.81*rho\"\n",
        None,
    );
    assert!(
        msg.starts_with(
            "cases/x/case.toml: invalid value solid.traction[0].y = \"-9.81*rho\": unknown name \
             'rho' at character 7"
        ),
        "{msg}"
    );
    let msg = error_of("integrator = \"euler\"\n", None);
    assert!(msg.contains("unknown variant `euler`"), "{msg}");
}

#[test]
fn cut_circle_must_cross_the_left_end() {
    let msg = error_of(
        "cut_circle = { centre = [0.0, 0.005], radius = 0.001 }\n",
        None,
    );
    assert_eq!(
        msg,
        "cases/x/case.toml: invalid value solid.cut_circle = { centre = [0, 0.005], radius = \
         0.001 }: the disc must span the whole thickness of the rectangle"
    );
    let msg = error_of(
        "cut_circle = { centre = [0.0, 0.005], radius = 0.1 }\n[[solid.probe]]\nname = \"p\"\n\
         position = [0.05, 0.005]\n",
        None,
    );
    assert!(
        msg.contains("solid.probe[0].position = [0.05, 0.005]: lies outside the body"),
        "{msg}"
    );
}

#[test]
fn missing_case_file_is_an_error_not_a_panic() {
    let e = solid_solver::run::read_case(Path::new("/nonexistent/case")).unwrap_err();
    assert!(
        e.to_string()
            .contains("cannot read case file /nonexistent/case/case.toml"),
        "{e}"
    );
}

/// Class "duplicate names": two probes of one name (two column groups of one name in
/// points.csv) are refused with the field and the name.
#[test]
fn duplicate_probe_names_are_refused() {
    let probe = "[[solid.probe]]\nname = \"A\"\nposition = [0.1, 0.005]\n";
    let msg = error_of(&format!("{probe}{probe}"), None);
    assert_eq!(
        msg,
        "cases/x/case.toml: invalid value solid.probe[1].name = \"A\": must be unique: \
         solid.probe[0].name has the same name (names are CSV column names)"
    );
}

/// Class "huge meshes": a mesh beyond the machine's memory is refused with the estimate.
#[test]
fn a_mesh_beyond_the_memory_is_refused() {
    let msg = error_of("", Some(("cells = [10, 2]", "cells = [100000, 100000]")));
    assert!(
        msg.starts_with(
            "cases/x/case.toml: invalid value solid.cells = [100000, 100000]: the solid's mesh \
             would have about 1.000e10 cells"
        ),
        "{msg}"
    );
}

/// Class "unknown sections": the solid's reader refuses a misspelt top-level section too.
#[test]
fn unknown_sections_are_refused_by_the_solid_reader() {
    let msg = error_of("[sollid]\nx = 1\n", None);
    assert!(
        msg.contains("unknown section [sollid] (did you mean [solid]?)"),
        "{msg}"
    );
}

/// Class "non-finite numbers": inf is told to be finite.
#[test]
fn inf_is_told_to_be_finite() {
    let msg = error_of("", Some(("density = 905.0", "density = inf")));
    assert!(
        msg.contains("solid.density = inf: must be a finite number > 0"),
        "{msg}"
    );
}
