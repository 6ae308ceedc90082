//! Property test of the solid's readers (`[solid]`, `[beam]`): bad-input variants of real
//! case files (`ipc_schema::fuzz::mutate`) are read or refused with an error naming the
//! file, never a panic.

use proptest::prelude::*;
use std::path::Path;

fn cases() -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    ["cases/case19", "cases/case19-beam", "cases/case01-paper"]
        .iter()
        .map(|c| std::fs::read_to_string(root.join(c).join("case.toml")).unwrap())
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn mutated_solid_sections_are_read_or_refused(seed in any::<u64>(), which in 0usize..3) {
        let text = ipc_schema::fuzz::mutate(&cases()[which], seed);
        let scratch = tempfile::Builder::new().prefix("fsi-fuzz-solid-").tempdir().unwrap();
        let dir = scratch.path();
        std::fs::write(dir.join("case.toml"), &text).unwrap();
        for r in [
            solid_solver::run::read_case(dir).map(|_| ()),
            solid_solver::beam::config::read_case(dir).map(|_| ()),
        ] {
            if let Err(e) = r {
                let msg = e.to_string();
                prop_assert!(msg.contains("case.toml"), "{msg}");
            }
        }
    }
}
