//! Property test of the fluid's readers (`[fluid]`, `[waves]`, `[probes]` of a coupled case,
//! and the standalone tank's): bad-input variants of real case files
//! (`ipc_schema::fuzz::mutate`) are read or refused with an error naming the file, never a
//! panic.

use proptest::prelude::*;
use std::path::Path;

fn cases() -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    ["cases/case19", "cases/test/ice-smoke", "cases/case01-paper"]
        .iter()
        .map(|c| std::fs::read_to_string(root.join(c).join("case.toml")).unwrap())
        .collect()
}

/// A scratch case file, removed when the returned path is dropped.
fn file() -> tempfile::TempPath {
    tempfile::Builder::new()
        .prefix("fsi-fuzz-fluid-")
        .suffix(".toml")
        .tempfile()
        .unwrap()
        .into_temp_path()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn mutated_fluid_sections_are_read_or_refused(seed in any::<u64>(), which in 0usize..3) {
        let text = ipc_schema::fuzz::mutate(&cases()[which], seed);
        let path = file();
        std::fs::write(&path, &text).unwrap();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if let Err(e) = fluid_solver::coupling::participant::read_case(&path) {
            let msg = e.to_string();
            prop_assert!(msg.contains(&name), "{msg}");
        }
        if let Err(e) = fluid_solver::config::read(&path) {
            let msg = e.to_string();
            prop_assert!(msg.contains(&name), "{msg}");
        }
    }
}
