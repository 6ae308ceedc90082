//! No dependency cycle between the files of a crate (issue 23): for each library crate, the
//! graph "file A uses an item of file B" (a `crate::`, `super::` or `self::` path outside
//! comments and test modules, a file's own children and parents left out) has no cycle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Module path (`solver::pressure`; "" for lib.rs) of every `.rs` file under `src`.
fn modules(src: &Path) -> BTreeMap<String, PathBuf> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let rel = p.strip_prefix(src).unwrap().with_extension("");
                let mut parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if matches!(
                    parts.last().map(String::as_str),
                    Some("mod" | "lib" | "main")
                ) {
                    parts.pop();
                }
                if parts.first().is_some_and(|p| p == "bin") {
                    continue; // executables are crates of their own
                }
                out.insert(parts.join("::"), p);
            }
        }
    }
    out
}

/// The module files that `file` (module `m`) uses.
fn uses(m: &str, file: &Path, mods: &BTreeMap<String, PathBuf>) -> BTreeSet<String> {
    let text = std::fs::read_to_string(file).unwrap();
    // the code before the test module (`#[cfg(test)]` over `mod tests` or `pub(crate) mod tests`)
    let code = text
        .match_indices("\n#[cfg(test)]\n")
        .find(|(i, s)| {
            let next = text[i + s.len()..].lines().next().unwrap_or("");
            next.trim_start_matches("pub(crate) ")
                .starts_with("mod tests")
        })
        .map_or(text.as_str(), |(i, _)| &text[..i]);
    let mut out = BTreeSet::new();
    for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
        for (i, _) in line
            .match_indices("crate::")
            .chain(line.match_indices("super::"))
        {
            if i > 0 && line[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let path: String = line[i..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            let mut parts: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
            let mut base: Vec<&str> = if m.is_empty() {
                vec![]
            } else {
                m.split("::").collect()
            };
            if parts.first() == Some(&"crate") {
                base.clear();
                parts.remove(0);
            } else {
                while parts.first() == Some(&"super") {
                    base.pop();
                    parts.remove(0);
                }
            }
            let full: Vec<&str> = base.into_iter().chain(parts).collect();
            let target = (1..=full.len())
                .rev()
                .map(|k| full[..k].join("::"))
                .find(|t| mods.contains_key(t));
            if let Some(t) = target
                && t != m
                && !t.starts_with(&format!("{m}::"))
                && !m.starts_with(&format!("{t}::"))
                && !(m.is_empty() || t.is_empty())
            {
                out.insert(t);
            }
        }
    }
    out
}

/// A cycle of the graph, if any (depth-first search).
fn cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        v: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(v.to_string(), 1);
        path.push(v.to_string());
        for w in g.get(v).into_iter().flatten() {
            match state.get(w.as_str()) {
                Some(1) => {
                    let start = path.iter().position(|p| p == w).unwrap();
                    return Some(path[start..].to_vec());
                }
                None => {
                    if let Some(c) = visit(w, g, state, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(v.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for v in graph.keys() {
        if !state.contains_key(v.as_str())
            && let Some(c) = visit(v, graph, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn no_crate_has_a_dependency_cycle_between_its_files() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    for krate in [
        "fluid-solver",
        "solid-solver",
        "coupler",
        "ipc-schema",
        "wave-analysis",
    ] {
        let mods = modules(&root.join(krate).join("src"));
        assert!(mods.len() > 3, "{krate}: no sources found");
        let graph: BTreeMap<String, BTreeSet<String>> = mods
            .iter()
            .map(|(m, p)| (m.clone(), uses(m, p, &mods)))
            .collect();
        if let Some(c) = cycle(&graph) {
            panic!(
                "{krate}: the files {} use each other in a cycle",
                c.join(" -> ")
            );
        }
    }
}
