//! Random layouts of bodies and joints (MULTIBODY.md) through parse and a
//! short run: every file gives a result or a clean one-line error —
//! sides that do not meet, redundant joints, a missing `at` — never a panic.

use lamina::run::{run, Progress, RunOptions};
use lamina::scenario::Scenario;
use proptest::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Stops a run after 20 steps.
struct Steps;

impl Progress for Steps {
    fn update(&mut self, _t: f64, steps: usize) -> bool {
        steps < 20
    }
}

/// A joint of the layout: its kind, sides and point, each from a small set
/// (some of which cannot work: that is the point).
#[derive(Clone, Debug)]
struct J {
    kind: usize,
    a: usize,
    b: usize,
    at: usize,
}

const KINDS: [&str; 5] = ["spherical", "revolute", "fixed", "hinge", "clamp"];
const SIDES: [&str; 6] = [
    "{ body = \"b0\" }",
    "{ body = \"b1\" }",
    "{ plate = \"plate\", edge = \"x0\" }",
    "{ plate = \"plate\", edge = \"y1\" }",
    "{ plate = \"plate\", point = [0.2, 0.1] }",
    "{ body = \"nobody\" }",
];
const POINTS: [&str; 4] = ["", "at = [0.0, 0.0, 0.0]\n", "at = [0.2, 0.1, 0.0]\n", "at = [0.5, 0.5, 0.5]\n"];

fn file(bodies: usize, joints: &[J], integrator: &str) -> String {
    let mut s = String::from(
        "[plate]\nsize = [0.2, 0.1]\nthickness = 0.002\nelements = [2, 1]\n\n[material]\nyoungs_modulus = 1.0e6\npoisson_ratio = 0.3\ndensity = 1000.0\n\n\
         [[load]]\nkind = \"gravity\"\nacceleration = [0.0, 0.0, -9.81]\n\n",
    );
    let centres = ["[0.0, 0.0, 0.0]", "[0.2, 0.1, 0.0]"];
    for (k, c) in centres.iter().enumerate().take(bodies) {
        s += &format!("[[body]]\nname = \"b{k}\"\nmass = 0.1\ninertia = [1.0e-4, 1.2e-4, 1.5e-4]\nposition = {c}\n\n");
    }
    for (k, j) in joints.iter().enumerate() {
        s += &format!("[[joint]]\nname = \"j{k}\"\nkind = \"{}\"\na = {}\n", KINDS[j.kind], SIDES[j.a]);
        if j.b < SIDES.len() {
            s += &format!("b = {}\n", SIDES[j.b]);
        }
        s += POINTS[j.at];
        if KINDS[j.kind] == "revolute" {
            s += "axis = [0.0, 1.0, 0.0]\n";
        }
        s += "\n";
    }
    s += &format!("[analysis]\nkind = \"dynamic\"\nintegrator = \"{integrator}\"\nt_end = 0.01\ndt = 1.0e-4\n");
    s
}

fn joint() -> impl Strategy<Value = J> {
    // Side a never names the missing body (one case of it is enough, on b).
    (0..KINDS.len(), 0..SIDES.len() - 1, 0..SIDES.len() + 1, 0..POINTS.len()).prop_map(|(kind, a, b, at)| J {
        kind,
        a,
        b,
        at,
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn random_joint_layouts_run_or_fail_cleanly(
        bodies in prop_oneof![1 => Just(0usize), 2 => Just(1usize), 3 => Just(2usize)],
        joints in prop::collection::vec(joint(), 0..4),
        implicit in any::<bool>(),
    ) {
        static N: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!("lamina-mbprop-{}-{}", std::process::id(), N.fetch_add(1, Ordering::SeqCst)));
        let src = file(bodies, &joints, if implicit { "generalized-alpha" } else { "verlet" });
        let src = format!("{src}\n[output]\ndir = \"{}\"\n", dir.display());
        match Scenario::parse(&src, "layout.toml") {
            Err(e) => {
                let m = e.to_string();
                prop_assert!(m.starts_with("layout.toml") && !m.contains('\n') && !e.message.trim().is_empty(), "{m}");
            }
            Ok(s) => {
                if let Err(e) = run(&s, &RunOptions::default(), &mut Steps) {
                    let m = e.to_string();
                    prop_assert!(!m.trim().is_empty() && !m.contains('\n'), "{m}");
                }
                // Whatever happened, the summary says so.
                prop_assert!(dir.join("summary.json").exists());
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
