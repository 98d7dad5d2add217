//! The bad input the joints, springs and body loads bring, named with its
//! key and line.

use crate::fixtures::*;
use lamina::run::{run, RunOptions, Silent};
use lamina::scenario::Scenario;

#[test]
fn bad_joints_are_named_with_their_line() {
    let cases = [
        // The sides do not meet at t = 0: the body point `at` is not where
        // the plate point is.
        (
            "[[joint]]\nname = \"j\"\nkind = \"spherical\"\na = { plate = \"plate\", point = [0.1, 0.1] }\nb = { body = \"bob\" }\nat = [0.5, 0.0, 0.0]",
            "joint[0]",
            "do not meet",
        ),
        ("[[joint]]\nname = \"j\"\nkind = \"spherical\"\na = { body = \"rob\" }\nat = [0.0, 0.0, 0.0]", "joint[0].a.body", "unknown body 'rob'"),
        (
            "[[joint]]\nname = \"j\"\nkind = \"hinge\"\na = { plate = \"panel\", edge = \"x0\" }\nb = { body = \"bob\" }",
            "joint[0].a.plate",
            "unknown plate 'panel'",
        ),
        ("[[joint]]\nname = \"j\"\nkind = \"spherical\"\na = { body = \"bob\" }", "joint[0]", "`at` is needed"),
        (
            "[[joint]]\nname = \"j\"\nkind = \"revolute\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]",
            "joint[0]",
            "`axis` is needed",
        ),
        (
            "[[joint]]\nname = \"j\"\nkind = \"spherical\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]\ndrive = { law = \"constant-rate\", rate = 1.0 }",
            "joint[0].drive",
            "prescribes the angle of a revolute",
        ),
        ("[[joint]]\nname = \"j\"\nkind = \"weld\"\na = { body = \"bob\" }", "joint[0].kind", "unknown joint kind"),
        (
            "[[joint]]\nname = \"j\"\nkind = \"spherical\"\na = { body = \"bob\", edge = \"x0\" }\nat = [0.0, 0.0, 0.0]",
            "joint[0].a",
            "must be { body = NAME }",
        ),
    ];
    // A plate for the cases that name one (0.3 x 0.3 at the origin).
    let plate = format!("{}\n", b1_plate(2));
    for (joint, key, message) in cases {
        let src = pendulum_with(joint);
        let src = if joint.contains("plate =") || joint.contains("edge =") { format!("{plate}{src}") } else { src };
        let e = Scenario::parse(&src, "case.toml").expect_err(joint);
        let line = src.lines().position(|l| l.starts_with("[[joint]]")).expect("joint") + 1;
        assert_eq!(e.key, key, "{joint}: {e}");
        assert!(e.message.contains(message), "{joint}: {e}");
        let at = e.line.expect("a line");
        assert!(at >= line && at <= line + 6, "{joint}: line {at}, the table starts at {line}: {e}");
    }
    // Without a [plate], a side that names one is refused.
    let src = pendulum_with("[[joint]]\nname = \"j\"\nkind = \"hinge\"\na = { plate = \"plate\", edge = \"x0\" }");
    let e = Scenario::parse(&src, "case.toml").expect_err("no plate");
    assert!(e.key == "joint[0].a" && e.message.contains("no [plate]"), "{e}");
    // An unphysical body is refused with its reason.
    let bad = pendulum_with("").replace("inertia = [0.01, 0.01, 0.01]", "inertia = [0.01, 0.01, 0.03]");
    let e = Scenario::parse(&bad, "case.toml").expect_err("unphysical");
    assert!(e.key == "body[0].inertia" && e.message.contains("not a physical"), "{e}");
    // More modes than the system has coordinates.
    let modal = pendulum_with("").replace(
        "kind = \"dynamic\"\nintegrator = \"verlet\"\nt_end = 0.01\ndt = 1.0e-3",
        "kind = \"modal\"\nmodes = 5000\nmethod = \"shift-invert\"",
    );
    let e = Scenario::parse(&modal, "case.toml").expect_err("modal");
    assert!(e.key == "analysis.modes" && e.message.contains("free coordinates"), "{e}");
}

#[test]
fn redundant_joints_are_refused_before_the_run_naming_the_joint() {
    let two = format!("{PIVOT}\n{}", PIVOT.replace("\"pivot\"", "\"again\""));
    let dir = out_dir("redundant");
    let src = format!("{}\n[output]\ndir = \"{}\"\n", pendulum_with(&two), dir.display());
    let s = Scenario::parse(&src, "case.toml").expect("each joint is fine on its own");
    let e = run(&s, &RunOptions::default(), &mut Silent).expect_err("redundant");
    let text = e.to_string();
    assert!(text.contains("again") && text.contains("singular") && !text.contains("pivot,"), "{text}");
}

#[test]
fn bad_springs_are_named_with_their_line() {
    let cases = [
        ("[[spring]]\nname = \"s\"\na = { body = \"bob\" }\nat = [0.5, 0.0, 0.0]\nstiffness = 1.0", "spring[0]", "ends meet"),
        ("[[spring]]\nname = \"s\"\na = { body = \"rob\" }\nat = [0.0, 0.0, 0.0]\nstiffness = 1.0", "spring[0].a.body", "unknown body 'rob'"),
        ("[[spring]]\nname = \"s\"\na = { body = \"bob\" }\nstiffness = 1.0", "spring[0]", "give its point as at"),
        (
            "[[spring]]\nname = \"s\"\na = { body = \"bob\" }\nb = { body = \"bob\", point = [0.1, 0.0, 0.0] }\nat = [0.0, 0.0, 0.0]\nstiffness = 1.0",
            "spring[0]",
            "not both",
        ),
        ("[[spring]]\nname = \"s\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]\nstiffness = -1.0", "spring[0].stiffness", "N/m"),
        (
            "[[spring]]\nname = \"s\"\na = { body = \"bob\", point = [0.1, 0.0] }\nat = [0.0, 0.0, 0.0]\nstiffness = 1.0",
            "spring[0].a.point",
            "3 finite numbers",
        ),
        (
            "[[spring]]\nname = \"s\"\na = { body = \"bob\" }\nat = [0.0, 0.0, 0.0]\nstiffness = 1.0\nlength = -0.1",
            "spring[0].length",
            "zero or positive",
        ),
        (
            "[[spring]]\nname = \"s\"\na = { plate = \"plate\", point = [0.1, 0.1] }\nat = [0.0, 0.0, 1.0]\nstiffness = 1.0",
            "spring[0].a.plate",
            "no [plate]",
        ),
    ];
    for (spring, key, message) in cases {
        let src = pendulum_with(spring);
        let e = Scenario::parse(&src, "case.toml").expect_err(spring);
        let line = src.lines().position(|l| l.starts_with("[[spring]]")).expect("spring") + 1;
        assert_eq!(e.key, key, "{spring}: {e}");
        assert!(e.message.contains(message), "{spring}: {e}");
        let at = e.line.expect("a line");
        assert!(at >= line && at <= line + 6, "{spring}: line {at}, the table starts at {line}: {e}");
    }
}

#[test]
fn bad_body_loads_are_named_with_their_line() {
    let cases = [
        ("[[load]]\nkind = \"body-force\"\nforce = [1.0, 0.0, 0.0]", "load[1].body", "is required"),
        (
            "[[load]]\nkind = \"body-force\"\nbody = \"rob\"\nforce = [1.0, 0.0, 0.0]",
            "load[1].body",
            "unknown body 'rob'",
        ),
        ("[[load]]\nkind = \"body-force\"\nbody = \"bob\"", "load[1]", "needs force"),
        (
            "[[load]]\nkind = \"body-force\"\nbody = \"bob\"\nforce = [1.0, 0.0, 0.0]\ntable = \"nowhere.csv\"",
            "load[1].table",
            "cannot read",
        ),
        (
            "[[load]]\nkind = \"body-force\"\nbody = \"bob\"\nforce = [1.0, 0.0, 0.0]\nedge = \"x0\"",
            "load[1].edge",
            "body-force",
        ),
        ("[[load]]\nkind = \"point\"\nbody = \"bob\"\nforce = [1.0, 0.0, 0.0]", "load[1].body", "point"),
    ];
    let plate = format!("{}\n", b1_plate(2));
    for (load, key, message) in cases {
        let src = pendulum_with(load);
        let src = if load.contains("\"point\"") { format!("{plate}{src}") } else { src };
        let e = Scenario::parse(&src, "case.toml").expect_err(load);
        assert_eq!(e.key, key, "{load}: {e}");
        assert!(e.message.contains(message), "{load}: {e}");
        let line = src.lines().collect::<Vec<_>>().iter().rposition(|l| l.starts_with("[[load]]")).expect("load") + 1;
        let at = e.line.expect("a line");
        assert!(at >= line && at <= line + 5, "{load}: line {at}, the table starts at {line}: {e}");
    }
}
