//! Parsing never panics: random truncations and byte edits of the bundled
//! specs either parse or give located errors.

use std::path::Path;

/// A small deterministic generator (xorshift64*), so failures reproduce.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// The bundled specs (the tethered satellites fuzz the rigid-body parser).
fn bundled() -> Vec<(String, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out: Vec<(String, String)> = ["models"]
        .iter()
        .flat_map(|d| std::fs::read_dir(root.join(d)).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| {
            (
                p.display().to_string(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    out.sort();
    assert!(out.len() >= 3);
    out
}

fn check(text: &str) {
    match tros_spec::parse(text, "fuzz.toml") {
        Ok(s) => assert!(s.n_dof > 0),
        Err(e) => {
            assert!(!e.errors.is_empty(), "an Err without errors for {text:?}");
            for err in &e.errors {
                assert!(err.offset + err.len <= text.len(), "{err}");
                assert!(err.line >= 1 && err.column >= 1);
            }
        }
    }
}

#[test]
fn bundled_specs_parse() {
    for (path, text) in bundled() {
        if let Err(e) = tros_spec::parse(&text, &path) {
            panic!("{e}");
        }
    }
}

#[test]
fn truncations_never_panic() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for (_, text) in bundled() {
        // Every line boundary, and random char boundaries.
        for (i, _) in text.match_indices('\n') {
            check(&text[..i]);
        }
        for _ in 0..300 {
            let mut cut = rng.below(text.len() + 1);
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            check(&text[..cut]);
        }
    }
}

#[test]
fn byte_edits_never_panic() {
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let alphabet = b"[]{}=,.\"'#-+0123456789e \nabcxyz_";
    for (_, text) in bundled() {
        for _ in 0..400 {
            let mut bytes = text.clone().into_bytes();
            for _ in 0..1 + rng.below(4) {
                let at = rng.below(bytes.len());
                match rng.below(3) {
                    0 => bytes[at] = alphabet[rng.below(alphabet.len())],
                    1 => {
                        bytes.remove(at);
                    }
                    _ => bytes.insert(at, alphabet[rng.below(alphabet.len())]),
                }
            }
            // Edits may split a multi-byte character; only valid UTF-8 is a spec.
            if let Ok(t) = String::from_utf8(bytes) {
                check(&t);
            }
        }
    }
}

#[test]
fn line_removals_never_panic() {
    for (_, text) in bundled() {
        let lines: Vec<&str> = text.lines().collect();
        for skip in 0..lines.len() {
            let t: Vec<&str> = lines
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != skip)
                .map(|(_, l)| *l)
                .collect();
            check(&t.join("\n"));
        }
    }
}
