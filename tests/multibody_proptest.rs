//! Random layouts of bodies, joints, springs and body loads (MULTIBODY.md)
//! through parse and a short static, dynamic or modal run: every file gives
//! a result or a clean one-line error — sides that do not meet, redundant
//! joints, a missing `at`, a spring whose ends meet, a mechanism with no
//! equilibrium — never a panic.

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

/// A spring's ends (the last is a missing body); `b` past them: the ground.
const ENDS: [&str; 5] = [
    "{ body = \"b0\", point = [0.05, 0.0, 0.0] }",
    "{ body = \"b1\" }",
    "{ plate = \"plate\", point = [0.2, 0.0] }",
    "{ plate = \"plate\", point = [0.1, 0.05] }",
    "{ body = \"nobody\" }",
];

/// The analysis tables drawn from.
const ANALYSES: [&str; 4] = [
    "kind = \"dynamic\"\nintegrator = \"verlet\"\nt_end = 0.01\ndt = 1.0e-4",
    "kind = \"dynamic\"\nintegrator = \"generalized-alpha\"\nt_end = 0.01\ndt = 1.0e-4",
    "kind = \"static\"\nload_steps = 2",
    "kind = \"modal\"\nmodes = 2",
];

fn file(bodies: usize, joints: &[J], springs: &[(usize, usize)], load: bool, analysis: &str) -> String {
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
    for (k, &(a, b)) in springs.iter().enumerate() {
        s += &format!("[[spring]]\nname = \"s{k}\"\na = {}\nstiffness = 50.0\ndamping = 0.1\n", ENDS[a]);
        s += &if b < ENDS.len() { format!("b = {}\n\n", ENDS[b]) } else { "at = [0.1, 0.05, 0.3]\n\n".to_string() };
    }
    if load {
        s += "[[load]]\nkind = \"body-force\"\nbody = \"b0\"\nforce = [0.0, 0.1, 0.0]\ntorque = [0.0, 0.0, 0.01]\n\n";
    }
    s += &format!("[analysis]\n{analysis}\n");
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
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn random_joint_layouts_run_or_fail_cleanly(
        bodies in prop_oneof![1 => Just(0usize), 1 => Just(1usize), 4 => Just(2usize)],
        joints in prop::collection::vec(joint(), 0..3),
        springs in prop::collection::vec((0..ENDS.len(), 0..ENDS.len() + 1), 0..3),
        load in any::<bool>(),
        analysis in 0..ANALYSES.len(),
    ) {
        static N: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!("lamina-mbprop-{}-{}", std::process::id(), N.fetch_add(1, Ordering::SeqCst)));
        let src = file(bodies, &joints, &springs, load, ANALYSES[analysis]);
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
