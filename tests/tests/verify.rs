//! `fluid-solver run` on the verification case folders: a cavity at a Reynolds number
//! without published reference runs and is reported only; a coupled case is refused with
//! what to run instead.

use std::process::Command;

fn fluid_solver() -> Command {
    Command::new(fsi_tests::bin_dir().join("fluid-solver"))
}

#[test]
fn cavity_runs_at_a_reynolds_number_without_reference() {
    let dir_tmp = tempfile::tempdir().expect("a temporary folder");
    let dir = dir_tmp.path().to_path_buf();
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("case.toml"),
        "[fluid.cavity]\nreynolds = 50.0\ncells = 8\ndt = 0.05\nt_max = 0.5\nsteady_tol = 1e-6\n",
    )
    .unwrap();
    let out = fluid_solver().arg("run").arg(&dir).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    // the profiles at Ghia's points, without reference: reported, never failed
    assert!(stdout.contains("cavity_re50 u_at_y="), "{stdout}");
    assert!(stdout.contains("(reference None)"), "{stdout}");
    assert!(
        !stdout.contains("FAIL") && !stdout.contains("max_dev_u"),
        "{stdout}"
    );
    assert!(stdout.contains("0 fail"), "{stdout}");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_coupled_case_is_refused_with_what_to_run() {
    let case = fsi_tests::repo_root().join("cases/case19");
    let out = fluid_solver().arg("run").arg(&case).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("is a coupled case"), "{stderr}");
    assert!(stderr.contains("./fsi run"), "{stderr}");
}
