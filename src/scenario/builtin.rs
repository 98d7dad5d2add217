//! The scenario files shipped with the binary.

/// A built-in scenario shipped with the binary, by name (`s1`, `s2`, ...).
pub fn builtin(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}

/// The scenario files of `examples/`, compiled in.
pub const BUILTIN: &[(&str, &str)] = &[
    ("b1", include_str!("../../examples/b1.toml")),
    ("b2", include_str!("../../examples/b2.toml")),
    ("b3", include_str!("../../examples/b3.toml")),
    ("s1", include_str!("../../examples/s1.toml")),
    ("s1p", include_str!("../../examples/s1p.toml")),
    ("s2", include_str!("../../examples/s2.toml")),
    ("s3", include_str!("../../examples/s3.toml")),
    ("s4", include_str!("../../examples/s4.toml")),
    ("s5", include_str!("../../examples/s5.toml")),
    ("m1", include_str!("../../examples/m1.toml")),
    ("m2", include_str!("../../examples/m2.toml")),
    ("mb1", include_str!("../../examples/mb1.toml")),
    ("mb3", include_str!("../../examples/mb3.toml")),
    ("mb4", include_str!("../../examples/mb4.toml")),
    ("mb5", include_str!("../../examples/mb5.toml")),
    ("mb6", include_str!("../../examples/mb6.toml")),
    ("mb7", include_str!("../../examples/mb7.toml")),
];
