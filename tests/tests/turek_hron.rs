//! The Turek–Hron benchmark as a user runs it: `fsi verify turek-hron --quick` starts FSI1
//! (fluid channel, flag solid, coupler: three processes) on the coarsest mesh with windows of
//! 0.02 s for 10 s, then CFD1 on the same mesh, and writes `verify/turek-hron.json`.

use std::process::Command;

#[test]
fn quick_turek_hron_fsi1_meets_the_benchmark_as_three_processes() {
    let results_tmp = tempfile::tempdir().expect("a temporary folder");
    let results = results_tmp.path().to_path_buf();
    let out = Command::new(fsi_tests::bin_dir().join("fsi"))
        .current_dir(fsi_tests::repo_root())
        .arg("--results")
        .arg(&results)
        .args(["verify", "turek-hron", "--quick"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let json = std::fs::read_to_string(results.join("verify/turek-hron.json")).unwrap();
    let entries: Vec<serde_json::Value> = serde_json::from_str(&json).unwrap();
    let find = |case: &str, q: &str| {
        entries
            .iter()
            .find(|e| e["case"] == case && e["quantity"] == q)
            .unwrap_or_else(|| panic!("no {case} {q} in {json}"))
    };
    // the benchmark's FSI1 values, each within issue 22's 2 %
    for q in ["drag", "lift", "ux_A", "uy_A"] {
        let e = find("fsi1", q);
        assert_eq!(e["pass"], true, "{e}");
        assert_eq!(e["tolerance"]["relative"], 0.02, "{e}");
    }
    for q in ["drag", "lift"] {
        assert_eq!(find("cfd1", q)["pass"], true);
    }
    // every window converged (the coupler is fatal on a non-converged one) within the limit
    let iterations = find("fsi1", "max_coupling_iterations")["value"]
        .as_f64()
        .unwrap();
    assert!(iterations < 50.0, "{iterations}");
    assert_eq!(find("fsi1", "windows")["value"], 500.0);
}
