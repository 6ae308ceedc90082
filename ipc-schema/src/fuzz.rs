//! Test support: bad-input variants of a case file for the property tests of every
//! section reader (`<crate>/tests/fuzz_case.rs`). [`mutate`] turns a valid case text into a
//! broken one — values of another type or out of range (NaN, ±inf, huge, negative, empty,
//! arrays, tables), deleted, doubled or renamed lines and keys, renamed sections, garbage
//! lines, truncation — reproducibly from a seed, so that a failing case is replayed from
//! the seed proptest prints.

/// A value that a case file may hold in the wrong place.
const VALUES: [&str; 22] = [
    "-1",
    "0",
    "1",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "+inf",
    "99999999999999999999",
    "\"x\"",
    "\"\"",
    "true",
    "[]",
    "[1, 2]",
    "[[1]]",
    "{}",
    "{ type = \"x\" }",
    "2.5e9",
    "\"\\u0000\"",
];

struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// `text` with one to three random edits chosen by `seed`.
pub fn mutate(text: &str, seed: u64) -> String {
    let mut r = SplitMix(seed);
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for _ in 0..1 + r.below(3) {
        if lines.is_empty() {
            lines.push("x = 1".into());
        }
        let i = r.below(lines.len());
        match r.below(8) {
            // a value of another type or out of range
            0..=2 => {
                if let Some(eq) = lines[i].find('=') {
                    let v = VALUES[r.below(VALUES.len())];
                    lines[i] = format!("{}= {v}", &lines[i][..eq]);
                }
            }
            3 => {
                lines.remove(i);
            }
            4 => {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            // a misspelt key or section
            5 => {
                if let Some(eq) = lines[i].find('=') {
                    let key_end = lines[i][..eq].trim_end().len();
                    lines[i].insert(key_end, 'x');
                } else if lines[i].starts_with('[') {
                    lines[i] = lines[i].replacen('[', "[x", 1);
                }
            }
            6 => {
                let garbage = [
                    "[",
                    "]]",
                    "= 1",
                    "a = ",
                    "\"unterminated",
                    "[a.b.]",
                    "x = 1 2",
                ];
                lines.insert(i, garbage[r.below(garbage.len())].to_string());
            }
            _ => {
                let l = &mut lines[i];
                let mut cut = r.below(l.len() + 1);
                while !l.is_char_boundary(cut) {
                    cut -= 1;
                }
                l.truncate(cut);
            }
        }
    }
    lines.join("\n") + "\n"
}

#[cfg(test)]
mod tests {
    #[test]
    fn mutations_are_reproducible_and_change_the_text() {
        let text = "[a]\nx = 1.0\ny = \"s\"\n[b]\nz = [1, 2]\n";
        assert_eq!(super::mutate(text, 7), super::mutate(text, 7));
        let changed = (0..50).filter(|&s| super::mutate(text, s) != text).count();
        assert!(changed > 40, "{changed}");
    }
}
