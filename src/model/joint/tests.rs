//! The joints' equations against central differences, their reactions,
//! the hinge's angle, the clamp's cubic equations and the errors' texts.

use super::*;
use crate::math::{normalized, rotation};
use crate::mesh::{Mesh, Placement};
use crate::model::body::inertia_tensor;

/// A joint `name` of `kind` between sides `a` and `b`, without `at`,
/// `axis`, spring or drive.
fn spec(name: &str, kind: JointKind, a: Side, b: Side) -> JointSpec {
    JointSpec { name: name.into(), kind, a, b, at: None, axis: None, spring: None, drive: None }
}

/// The gradient `g` of `f` at `z` (`(i, value)` pairs, to be summed)
/// against central differences of step `h`, to within `tol`.
fn gradient_check(f: impl Fn(&[f64]) -> f64, g: Vec<(usize, f64)>, z: &[f64], (h, tol): (f64, f64), what: &str) {
    let mut dense = vec![0.0; z.len()];
    for (i, v) in g {
        dense[i] += v;
    }
    for i in 0..z.len() {
        let (mut zp, mut zm) = (z.to_vec(), z.to_vec());
        zp[i] += h;
        zm[i] -= h;
        let fd = (f(&zp) - f(&zm)) / (2.0 * h);
        assert!((fd - dense[i]).abs() < tol, "{what}: coordinate {i}: {fd} vs {}", dense[i]);
    }
}

/// An equation's gradient at `z` against central differences.
fn finite_difference_check(e: &Equation, z: &[f64]) {
    let mut g = Vec::new();
    e.gradient(z, &mut g);
    gradient_check(|zz| e.value(zz), g, z, (1e-6, 1e-8), "an equation");
}

/// The gradient, Hessian and curvature of `e` at `z` against central
/// differences (along a fixed direction for the last two).
fn second_derivatives_check(e: &Equation, z: &[f64]) {
    finite_difference_check(e, z);
    let v: Vec<f64> = (0..z.len()).map(|i| ((i as f64) * 0.73).cos()).collect();
    let mut hess = Vec::new();
    e.hessian_entries(z, 1.0, &mut hess);
    let mut hv = vec![0.0; z.len()];
    for (r, c, h) in hess {
        hv[r] += h * v[c];
    }
    let h = 1e-6;
    let grad_at = |s: f64| {
        let zs: Vec<f64> = z.iter().zip(&v).map(|(a, b)| a + s * b).collect();
        let mut g = Vec::new();
        e.gradient(&zs, &mut g);
        let mut d = vec![0.0; z.len()];
        for (i, gi) in g {
            d[i] += gi;
        }
        d
    };
    let (gp, gm) = (grad_at(h), grad_at(-h));
    for i in 0..z.len() {
        let fd = (gp[i] - gm[i]) / (2.0 * h);
        assert!((fd - hv[i]).abs() < 1e-7, "Hessian row {i}: {fd} against {}", hv[i]);
    }
    let g2 = |s: f64| e.value(&z.iter().zip(&v).map(|(a, b)| a + s * b).collect::<Vec<_>>());
    let fd = (g2(1e-4) - 2.0 * g2(0.0) + g2(-1e-4)) / 1e-8;
    assert!((fd - e.curvature(z, &v)).abs() < 1e-5, "curvature {fd} against {}", e.curvature(z, &v));
}

#[test]
fn joint_equations_hold_at_the_start_and_their_gradients_are_exact() {
    let model = crate::model::testing::steel_plate(Mesh::new(0.3, 0.2, 3, 2, Placement::identity()), vec![]);
    let layout = model.layout();
    let r = rotation(&normalized(&[0.3, 0.4, 0.5]).expect("axis"), 0.6);
    let body =
        RigidBody::new("hub", 2.0, inertia_tensor(&[0.1, 0.2, 0.25]).expect("three"), [-0.1, 0.1, 0.05], &r, None)
            .expect("body");
    let bodies = vec![body];
    let z0 = reference(&layout, &bodies);
    let specs = [
        JointSpec {
            at: Some([0.3, 0.2, 0.0]),
            ..spec("s", JointKind::Spherical, Side::PlatePoint(0, 0.3, 0.2), Side::Ground)
        },
        JointSpec {
            at: Some([0.0, 0.1, 0.0]),
            axis: Some([0.0, 1.0, 0.0]),
            ..spec("r", JointKind::Revolute, Side::Body(0), Side::Ground)
        },
        JointSpec { at: Some([0.0, 0.0, 0.0]), ..spec("f", JointKind::Fixed, Side::Body(0), Side::Ground) },
        spec("c", JointKind::Clamp, Side::PlateEdge(0, Edge::X0), Side::Body(0)),
    ];
    // Perturbed coordinates, for the gradients.
    let z: Vec<f64> = z0.iter().enumerate().map(|(i, v)| v + 0.01 * ((i * 31 % 17) as f64 - 8.0)).collect();
    for spec in specs.iter().cloned() {
        let j = Joint::new(spec.clone(), &layout, &bodies).unwrap_or_else(|e| panic!("{}: {e}", spec.name));
        let expect = match spec.kind {
            JointKind::Spherical => 3,
            JointKind::Revolute => 5,
            JointKind::Fixed => 6,
            _ => 8 * 3,
        };
        assert_eq!(j.equations.len(), expect, "{}", spec.name);
        for e in &j.equations {
            assert!(e.value(&z0).abs() < 1e-12, "{}: g = {} at t = 0", spec.name, e.value(&z0));
            finite_difference_check(e, &z);
        }
    }
    // The angle's gradient, by central differences, for a revolute and a hinge.
    for spec in [specs[1].clone(), spec("h", JointKind::Hinge, Side::PlateEdge(0, Edge::X0), Side::Body(0))] {
        let j = Joint::new(spec, &layout, &bodies).expect("joint");
        let mut g = Vec::new();
        j.angle_gradient(&z, &mut g).expect("an angle");
        let zero = vec![0.0; z.len()];
        gradient_check(|zz| j.angle(zz, &zero).expect("an angle").0, g, &z, (1e-6, 1e-7), &j.spec.name);
    }
    // Sides that do not meet are refused.
    let apart = JointSpec {
        at: Some([0.3, 0.2, 0.1]),
        ..spec("x", JointKind::Spherical, Side::PlatePoint(0, 0.3, 0.2), Side::Ground)
    };
    assert!(Joint::new(apart, &layout, &bodies).unwrap_err().to_string().contains("do not meet"));
}

#[test]
fn the_reaction_of_a_spherical_joint_on_a_body() {
    // Body point X = (0.1, 0, 0) at the joint: multipliers lambda give the
    // force -lambda on the body (g = r_a - r_b) and no moment about the point.
    let supports = vec![crate::model::Support::Clamped(Edge::X0), crate::model::Support::Clamped(Edge::X1)];
    let model = crate::model::testing::steel_plate(Mesh::new(0.3, 0.2, 1, 1, Placement::identity()), supports);
    let layout = model.layout();
    let id = rotation(&[0.0, 0.0, 1.0], 0.0);
    let bodies =
        vec![RigidBody::new("b", 1.0, inertia_tensor(&[1.0, 1.0, 1.0]).expect("three"), [1.0, 0.0, 0.0], &id, None)
            .expect("body")];
    let spec = JointSpec { at: Some([1.1, 0.0, 0.0]), ..spec("s", JointKind::Spherical, Side::Body(0), Side::Ground) };
    let j = Joint::new(spec, &layout, &bodies).expect("joint");
    let z0 = reference(&layout, &bodies);
    let (f, m) = j.reaction(&z0, &[1.0, -2.0, 3.0]);
    assert_eq!(f, [-1.0, 2.0, -3.0]);
    assert!(m.iter().all(|v| v.abs() < 1e-15), "{m:?}");
}

/// Two 0.4 x 0.3 plates folded at the edge x = 0.4: the second's X axis
/// `fold` deg up from -X, its Y axis along -Y (the edges run opposite
/// ways).
fn folded(fold: f64) -> crate::model::Model {
    let plate = |name: &str, placement: Placement| {
        let mesh = Mesh::new(0.4, 0.3, 2, 3, placement);
        let m = crate::formulation::Material {
            youngs_modulus: 7e10,
            poisson_ratio: 0.3,
            density: 2700.0,
            thickness: 0.002,
        };
        let f =
            crate::formulation::FormulationKind::LocalCauchy.build(mesh.element(), &m, 5, (placement.e1, placement.e2));
        crate::model::Plate::new(name, mesh, m, f, vec![], &[])
    };
    let (c, s) = (fold.to_radians().cos(), fold.to_radians().sin());
    let second = Placement::new([0.4, 0.3, 0.0], [-c, 0.0, s], [0.0, -1.0, 0.0]).expect("axes");
    crate::model::Model::from_plates(vec![plate("a", Placement::identity()), plate("b", second)])
}

#[test]
fn an_edge_to_edge_hinge_holds_its_edges_together_and_reads_its_angle() {
    use crate::mesh::Edge;
    for fold in [10.0, 60.0, 135.0] {
        let model = folded(fold);
        let layout = model.layout();
        let spec = JointSpec {
            spring: Some(TorsionSpring { stiffness: 2.0, damping: 0.0, angle0: None }),
            ..spec("fold", JointKind::Hinge, Side::PlateEdge(1, Edge::X0), Side::PlateEdge(0, Edge::X1))
        };
        let j = Joint::new(spec, &layout, &[]).expect("joint");
        let z0 = reference(&layout, &[]);
        // 6 per node of the edge, all holding at t = 0.
        assert_eq!(j.equations.len(), 6 * 4);
        assert!(j.equations.iter().all(|e| e.value(&z0).abs() < 1e-14));
        // Side a (the second plate) leaves the edge fold deg up from
        // over the first: about its edge tangent (-Y) the angle from
        // the first's outward direction (+X) is 180 - fold deg; the
        // spring's rest angle defaults to it.
        let (theta, rate) = j.angle(&z0, &vec![0.0; z0.len()]).expect("angle");
        assert!((theta.to_degrees() - (180.0 - fold)).abs() < 1e-9, "{fold}: {}", theta.to_degrees());
        assert_eq!(rate, 0.0);
        assert_eq!(j.spec.spring.and_then(|s| s.angle0), Some(theta));
        // The angle's gradient against central differences, at a
        // perturbed state.
        let z: Vec<f64> = z0.iter().enumerate().map(|(i, v)| v + 1e-3 * ((i as f64) * 0.37).sin()).collect();
        let mut g = Vec::new();
        let at = j.angle_gradient(&z, &mut g).expect("angle");
        let zero = vec![0.0; z.len()];
        let theta = |zz: &[f64]| j.angle(zz, &zero).expect("angle").0;
        assert!((at - theta(&z)).abs() < 1e-15);
        gradient_check(theta, g, &z, (1e-7, 1e-7), &format!("fold {fold}"));
        // The equations' gradients are exact too.
        for e in &j.equations {
            finite_difference_check(e, &z);
        }
    }
}

/// `z` with plate `p`'s nodes turned by `q` about the point `o`
/// (positions `o + q (r - o)`, slopes and twist `q r'`).
fn turned(layout: &Layout, z: &[f64], p: usize, q: &[[f64; 3]; 3], o: &Vec3) -> Vec<f64> {
    let mut out = z.to_vec();
    for node in 0..layout.plates[p].mesh.n_nodes() {
        for slot in 0..4 {
            let base = layout.plates[p].coords.start + 12 * node + 3 * slot;
            let idx: [usize; 3] = std::array::from_fn(|c| layout.dofs.full_to_free[base + c].expect("free"));
            let v: Vec3 = std::array::from_fn(|c| z[idx[c]]);
            let w = if slot == 0 {
                crate::math::add(o, &crate::math::mat_vec(q, &sub(&v, o)))
            } else {
                crate::math::mat_vec(q, &v)
            };
            for c in 0..3 {
                out[idx[c]] = w[c];
            }
        }
    }
    out
}

#[test]
fn an_edge_to_edge_clamp_freezes_the_fold_and_its_cubic_equations_are_exact() {
    use crate::mesh::Edge;
    let model = folded(60.0);
    let layout = model.layout();
    let spec = spec("fold", JointKind::Clamp, Side::PlateEdge(1, Edge::X0), Side::PlateEdge(0, Edge::X1));
    let j = Joint::new(spec, &layout, &[]).expect("joint");
    let z0 = reference(&layout, &[]);
    // 8 per node of the edge, all holding at t = 0; two per node cubic.
    assert_eq!(j.equations.len(), 8 * 4);
    assert_eq!(j.equations.iter().filter(|e| !e.higher.is_empty()).count(), 2 * 4);
    assert!(j.equations.iter().all(|e| e.value(&z0).abs() < 1e-14));
    // Both plates turned together: every equation still holds. Plate a
    // turned about the common edge (the line x = 0.4, z = 0 along Y):
    // the hinge's equations hold, the clamp's across the edge do not.
    let q = rotation(&normalized(&[0.2, -0.5, 0.8]).expect("axis"), 0.7);
    let both = turned(&layout, &turned(&layout, &z0, 0, &q, &[0.1, 0.2, 0.3]), 1, &q, &[0.1, 0.2, 0.3]);
    let worst = j.equations.iter().map(|e| e.value(&both).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-14, "a rigid turn of both plates breaks the clamp by {worst:e}");
    let fold = turned(&layout, &z0, 1, &rotation(&[0.0, 1.0, 0.0], 0.1), &[0.4, 0.0, 0.0]);
    let (held, broken): (Vec<_>, Vec<_>) = j.equations.iter().partition(|e| e.higher.is_empty());
    assert!(held.iter().all(|e| e.value(&fold).abs() < 1e-14));
    let across = broken.iter().map(|e| e.value(&fold).abs()).fold(0.0, f64::max);
    assert!(across > 0.05, "the turn about the edge leaves the clamp at {across:e}");
    // Gradients, Hessians and curvatures against central differences at
    // a perturbed state.
    let z: Vec<f64> = z0.iter().enumerate().map(|(i, v)| v + 1e-2 * ((i as f64) * 0.37).sin()).collect();
    for e in &broken {
        second_derivatives_check(e, &z);
    }
}

#[test]
fn joints_between_plate_points_take_their_normals() {
    // Between the folded plates' points at the fold's middle: revolutes
    // whose axis is in a's plane, or along a's normal (the equations
    // then take the axis in b), and a fixed joint (all cubic: a slope .
    // b's normal). An axis oblique to both planes would make them
    // quartic: refused.
    let model = folded(60.0);
    let layout = model.layout();
    let z0 = reference(&layout, &[]);
    let q = rotation(&normalized(&[0.2, -0.5, 0.8]).expect("axis"), 0.7);
    let both = turned(&layout, &turned(&layout, &z0, 0, &q, &[0.1, 0.2, 0.3]), 1, &q, &[0.1, 0.2, 0.3]);
    let one = turned(&layout, &z0, 1, &rotation(&[1.0, 0.0, 0.0], 0.05), &[0.4, 0.15, 0.0]);
    let z: Vec<f64> = z0.iter().enumerate().map(|(i, v)| v + 1e-2 * ((i as f64) * 0.37).sin()).collect();
    let between = |kind, axis| JointSpec {
        at: Some([0.4, 0.15, 0.0]),
        axis,
        ..spec("j", kind, Side::PlatePoint(1, 0.0, 0.15), Side::PlatePoint(0, 0.4, 0.15))
    };
    let e = Joint::new(between(JointKind::Revolute, Some([0.3, 0.0, 1.0])), &layout, &[]).expect_err("quartic");
    assert!(e.to_string().contains("oblique to both"), "{e}");
    // Plate a (the second) lies along (-cos 60, 0, sin 60) and -Y.
    let (s60, c60) = (0.75f64.sqrt(), 0.5);
    let in_a = [-c60 * 0.6, 0.8, s60 * 0.6];
    let normal_a = [s60, 0.0, c60];
    for (kind, axis, degree) in
        [(JointKind::Revolute, Some(in_a), 3), (JointKind::Revolute, Some(normal_a), 3), (JointKind::Fixed, None, 3)]
    {
        let j = Joint::new(between(kind, axis), &layout, &[]).expect("joint");
        assert_eq!(j.equations.iter().map(Equation::degree).max(), Some(degree), "{kind:?}");
        // They hold at t = 0 and under a rigid turn of both plates, not
        // when one plate turns about an axis off the revolute's.
        for (state, at) in [(&z0, "t = 0"), (&both, "a rigid turn")] {
            let worst = j.equations.iter().map(|e| e.value(state).abs()).fold(0.0, f64::max);
            assert!(worst < 1e-14, "{kind:?} at {at}: {worst:e}");
        }
        let broken = j.equations.iter().skip(3).map(|e| e.value(&one).abs()).fold(0.0, f64::max);
        assert!(broken > 1e-3, "{kind:?}: a relative turn leaves {broken:e}");
        for e in &j.equations {
            second_derivatives_check(e, &z);
        }
    }
}

#[test]
fn joint_errors_read_in_the_scenario_s_words() {
    use JointError as E;
    let cases = [
        (E::SamePlate, "an edge-to-edge joint joins two different plates"),
        (
            E::EdgesDiffer { length_a: 0.4, nodes_a: 3, length_b: 0.3, nodes_b: 4 },
            "the edges must have the same length and node count: 0.4 m with 3 nodes against 0.3 m with 4 nodes",
        ),
        (
            E::EdgesApart { gap: 0.0123 },
            "the edges do not meet at t = 0: their nodes are 1.230e-2 m apart, matched by position",
        ),
        (E::GroundNeedsAt, "`at` is needed to place the joint on the ground"),
        (E::BodyNeedsAt, "`at` is needed to place the joint on a body"),
        (E::OffPlate { x: 0.5, y: -1.0 }, "the point [0.5, -1] is off the plate"),
        (E::EdgeOfPointKind(JointKind::Fixed), "a fixed joint takes points or bodies, not an edge"),
        (E::DriveOnKind(JointKind::Hinge), "a drive prescribes the angle of a revolute joint, not of a hinge joint"),
        (E::SidesApart { gap: 2.5 }, "the sides of the joint do not meet at t = 0: they are 2.500e0 m apart"),
        (E::MissingAxis, "`axis` is needed by a revolute joint"),
        (E::ZeroAxis, "`axis` must not be zero"),
        (
            E::ObliqueAxis,
            "a revolute between two plate points needs its axis in the plane of, or normal to, one of them; \
             with an axis oblique to both, put a body between",
        ),
        (E::SideANotEdge(JointKind::Clamp), "side a of a clamp joint must be a plate edge, { plate, edge }"),
        (E::SideBPoint(JointKind::Hinge), "side b of a hinge joint must be a body, the ground or another plate's edge"),
    ];
    for (error, text) in cases {
        assert_eq!(error.to_string(), text);
    }
}

#[test]
fn a_torsion_spring_turns_the_short_way_across_half_a_turn() {
    // A hinge at rest at -175 deg that turns 7 deg on, past -180 deg,
    // reads +178 deg: the spring's turn from rest is -7 deg, not +353.
    let sp = TorsionSpring { stiffness: 1.0, damping: 0.0, angle0: Some((-175.0f64).to_radians()) };
    for (theta, turn) in [(178.0, -7.0), (-178.0, -3.0), (-175.0, 0.0), (5.0, 180.0), (4.0, 179.0), (6.0, -179.0)] {
        let d = sp.deflection(f64::to_radians(theta)).to_degrees();
        assert!((d - turn).abs() < 1e-9, "{theta}: {d} against {turn}");
    }
}
