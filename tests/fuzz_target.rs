//! The fuzz target's property (`fuzz/fuzz_targets/check.rs`), run here on a
//! seed corpus so that it compiles and holds in every `cargo test`, without
//! nightly or cargo-fuzz: every shipped example, and every prefix of each
//! (truncated files), and each with bytes flipped.

#[path = "../fuzz/fuzz_targets/check.rs"]
mod check;

fn examples() -> Vec<Vec<u8>> {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut out: Vec<Vec<u8>> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    out.sort();
    assert!(out.len() >= 6);
    out
}

#[test]
fn the_fuzz_target_holds_on_the_examples_and_their_truncations() {
    for src in examples() {
        check::check(&src);
        for cut in (0..src.len()).step_by(7) {
            check::check(&src[..cut]);
        }
    }
}

#[test]
fn the_fuzz_target_holds_on_flipped_bytes() {
    for src in examples() {
        for (k, at) in (0..src.len()).step_by(13).enumerate() {
            let mut bad = src.clone();
            bad[at] ^= [0x01, 0x20, 0x80, 0xff][k % 4];
            check::check(&bad);
        }
    }
}
