//! Property test of the `[coupling]` reader: bad-input variants of real case files
//! (`ipc_schema::fuzz::mutate`) are read or refused with an error naming the file, never
//! a panic.

use proptest::prelude::*;
use std::path::Path;

fn cases() -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    ["cases/case19", "cases/test/ice-smoke", "cases/case01-paper"]
        .iter()
        .map(|c| std::fs::read_to_string(root.join(c).join("case.toml")).unwrap())
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn mutated_coupling_sections_are_read_or_refused(seed in any::<u64>(), which in 0usize..3) {
        let text = ipc_schema::fuzz::mutate(&cases()[which], seed);
        let path = Path::new("mutated/case.toml");
        if let Err(e) = coupler::config::CouplingConfig::parse(&text, path) {
            let msg = e.to_string();
            prop_assert!(msg.contains("mutated/case.toml"), "{msg}");
        }
    }
}

/// The mutations do break the files: most variants are refused (the property above is not
/// vacuous).
#[test]
fn most_mutations_are_refused() {
    let case = &cases()[1];
    let refused = (0..400u64)
        .filter(|&s| {
            let text = ipc_schema::fuzz::mutate(case, s);
            coupler::config::CouplingConfig::parse(&text, Path::new("m/case.toml")).is_err()
        })
        .count();
    assert!(refused > 100, "only {refused} of 400 refused");
}
