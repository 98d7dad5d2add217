//! Fuzz the scenario parser: `cargo +nightly fuzz run scenario` (README.md).

#![no_main]

use libfuzzer_sys::fuzz_target;

mod check;

fuzz_target!(|data: &[u8]| check::check(data));
