//! Bad case files: each file in `tests/bad_cases/` is rejected with a
//! message naming the key, given in its first line as `# expect: <text>`.

use cfddem::case::Case;
use cfddem::simulation::Simulation;
use std::path::Path;

#[test]
fn bad_cases_are_rejected_with_the_key() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_cases");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let path = e.unwrap().path();
        if path.extension().and_then(|s| s.to_str()) != Some("toml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let expect = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{}: no '# expect:' line", path.display()));
        let err = match Case::from_toml(&text, &dir) {
            Err(e) => e.to_string(),
            Ok(c) => match Simulation::new(c) {
                Err(e) => e.to_string(),
                Ok(_) => panic!("{} was accepted", path.display()),
            },
        };
        assert!(
            err.contains(expect.trim()),
            "{}: error {err:?} does not mention {expect:?}",
            path.display()
        );
        n += 1;
    }
    assert!(n >= 8, "only {n} bad cases");
}

/// Random byte-level mutations of a valid case never panic the parser.
#[test]
fn mutated_cases_never_panic() {
    let good = include_str!("../cases/pour.toml");
    let mut rng = cfddem::rng::Rng::new(7);
    let bytes = good.as_bytes();
    for _ in 0..3000 {
        let mut b = bytes.to_vec();
        for _ in 0..1 + (rng.next_u64() % 4) as usize {
            let i = (rng.next_u64() as usize) % b.len();
            match rng.next_u64() % 3 {
                0 => {
                    let alphabet = b" =[]{}.,-0123456789eE\"\nabcxyz";
                    b[i] = alphabet[(rng.next_u64() as usize) % alphabet.len()]
                }
                1 => {
                    b.remove(i);
                }
                _ => {
                    let alphabet = b"0.9-e1[\"=";
                    b.insert(i, alphabet[(rng.next_u64() as usize) % alphabet.len()])
                }
            }
        }
        let text = String::from_utf8_lossy(&b);
        if let Ok(c) = Case::from_toml(&text, Path::new(".")) {
            // A case that parses must also build or fail cleanly.
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| Simulation::new(c).map(|_| ())));
            assert!(r.is_ok(), "Simulation::new panicked on:\n{text}");
        }
    }
}
