//! The workspace's executables exist and answer `--version`; the first thing every process
//! test relies on.

use std::process::Command;

#[test]
fn every_participant_answers_version() {
    for name in [
        "fluid-solver",
        "solid-solver",
        "beam-solver",
        "coupler",
        "wave-analysis",
        "fsi",
    ] {
        let exe = fsi_tests::bin_dir().join(name);
        let out = Command::new(&exe)
            .arg("--version")
            .output()
            .unwrap_or_else(|e| {
                panic!(
                    "cannot run {}: {e} (run `cargo build --workspace --bins`)",
                    exe.display()
                )
            });
        assert!(out.status.success(), "{name} --version failed");
        assert!(
            String::from_utf8_lossy(&out.stdout).contains(name),
            "{name}"
        );
    }
}
