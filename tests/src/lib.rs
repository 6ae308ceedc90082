//! Helpers for the process-spawning integration tests in `tests/tests/`.

use std::path::PathBuf;

/// The folder holding the workspace's executables for the profile the tests were built with
/// (`target/debug` or `target/release`). `.ci/run` builds them with `cargo build --workspace
/// --bins` before `cargo test`, because a test crate cannot make cargo build a sibling
/// package's binaries.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test-binary>
    exe.parent()
        .and_then(|p| p.parent())
        .expect("target/<profile>")
        .to_path_buf()
}

/// The repository root.
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}
