//! The property the fuzz target checks, shared with the plain test
//! `tests/fuzz_target.rs` of the main crate (which includes this file), so
//! that it compiles against the library's API in every `cargo test`.

use lamina::scenario::Scenario;

/// Arbitrary bytes, read as UTF-8 (invalid sequences replaced), through the
/// scenario parser: a scenario or a clean error — a non-empty, one-line
/// message naming the file — never a panic. A small accepted scenario is
/// also built into a model (mesh, formulation, supports, loads, bodies and
/// joints), which must not panic either.
pub fn check(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    match Scenario::parse(&text, "fuzz.toml") {
        Ok(s) => {
            let elements: usize = s.plates.iter().map(|p| p.elements.0 * p.elements.1).sum();
            if elements <= 64 {
                let model = s.build_model();
                // Something moves: the plate, or (a file of bodies alone) the bodies.
                let moving = if s.plate { model.n_free() } else { model.n_system() };
                assert!(moving > 0, "validation lets no all-fixed model through");
            }
        }
        Err(e) => {
            let m = e.to_string();
            assert!(m.starts_with("fuzz.toml"), "{m}");
            assert!(!e.message.trim().is_empty(), "an empty message: {m}");
            assert!(!m.contains('\n') && !m.contains('\r'), "more than one line: {m:?}");
        }
    }
}
