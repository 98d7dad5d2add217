//! Large deflection of a simply supported square plate under uniform
//! pressure, edges held against normal in-plane motion (Levy's "edge
//! displacement zero" case: w = 0, u_n = 0, tangential motion free).

use lamina::formulation::{FormulationKind, Material};
use lamina::mesh::{Edge, Mesh, Placement};
use lamina::model::{Load, Model, Slot, Support};
use lamina::solver::statics::{solve, StaticOptions};

/// Levy's solution (NACA TN 846, 1942) for this case as tabulated in Roark's
/// Formulas for Stress and Strain, nu = 0.316: `(q a^4 / (E h^4), w0 / h)`.
/// Three significant figures: the table itself is good to about 1 %.
const LEVY: [(f64, f64); 10] = [
    (12.5, 0.430),
    (25.0, 0.650),
    (50.0, 0.930),
    (75.0, 1.13),
    (100.0, 1.26),
    (125.0, 1.37),
    (150.0, 1.47),
    (175.0, 1.56),
    (200.0, 1.63),
    (250.0, 1.77),
];

fn supports(mesh: &Mesh) -> Vec<Support> {
    let mut s = Vec::new();
    for (edge, normal, along) in [
        (Edge::X0, 0, Slot::SlopeY),
        (Edge::X1, 0, Slot::SlopeY),
        (Edge::Y0, 1, Slot::SlopeX),
        (Edge::Y1, 1, Slot::SlopeX),
    ] {
        s.push(Support::Coordinates {
            nodes: mesh.edge_nodes(edge),
            slots: vec![Slot::Position, along],
            components: vec![normal, 2],
            offsets: vec![],
        });
    }
    s
}

/// Centre deflection `w0 / h` at 20 equal load steps up to `q_max a^4 / (E h^4)`.
fn sweep(kind: FormulationKind, n: usize, q_top: f64) -> Vec<(f64, f64)> {
    let (a, h, e) = (1.0, 0.01, 1.0e9);
    let m = Material { youngs_modulus: e, poisson_ratio: 0.316, density: 1.0, thickness: h };
    let mesh = Mesh::new(a, a, n, n, Placement::identity());
    let f = kind.build(mesh.element(), &m, 5, (mesh.placement.e1, mesh.placement.e2));
    let sup = supports(&mesh);
    let q_max = q_top * e * h.powi(4) / a.powi(4);
    let model = Model::new(mesh, m, f, sup, &[Load::Pressure { value: q_max, follower: false }]);
    let sol = solve(&model, &StaticOptions { load_steps: 20, ..Default::default() }).unwrap();
    sol.steps
        .iter()
        .map(|st| {
            let w = model.plates[0].mesh.field(&model.positions(&st.u), 0.5 * a, 0.5 * a).unwrap().r[2];
            (q_top * st.factor, w / h)
        })
        .collect()
}

fn at(r: &[(f64, f64)], q: f64) -> f64 {
    r.iter().find(|(x, _)| (x - q).abs() < 1e-9).expect("a load level of the sweep").1
}

#[test]
fn von_karman_matches_levy_and_the_continuum_formulation_up_to_twice_the_thickness() {
    let vk = sweep(FormulationKind::LocalVonKarman, 8, 250.0);
    let cont = sweep(FormulationKind::Continuum, 8, 250.0);
    let mut worst_levy = 0.0f64;
    let mut worst_cont = 0.0f64;
    for (q, levy) in LEVY {
        let (a, b) = (at(&vk, q), at(&cont, q));
        println!(
            "Q = {q:5.1}: von Karman {a:.4}, continuum {b:.4}, Levy {levy:.3}: {:+.2} % / {:+.3} %",
            100.0 * (a / levy - 1.0),
            100.0 * (a / b - 1.0)
        );
        worst_levy = worst_levy.max((a / levy - 1.0).abs());
        worst_cont = worst_cont.max((a / b - 1.0).abs());
    }
    println!(
        "largest difference: {:.2} % from Levy, {:.3} % from the continuum formulation",
        100.0 * worst_levy,
        100.0 * worst_cont
    );
    // Levy's table has three figures; the largest gap is 2.3 % at Q = 25 (w/h = 0.65).
    assert!(worst_levy < 0.025);
    assert!(worst_cont < 1e-3);
    // Small-load limit (w0/h = 0.002): the linear Navier value 0.00406235 q a^4 / D.
    let small = sweep(FormulationKind::LocalVonKarman, 8, 0.05);
    let linear = 0.00406235 * 12.0 * (1.0 - 0.316f64.powi(2)) * 0.05;
    assert!((small.last().unwrap().1 / linear - 1.0).abs() < 1e-3, "{:?} vs {linear}", small.last());
    // Largest deflection reached: about twice the thickness.
    assert!(vk.last().unwrap().1 > 1.75);
}

#[test]
fn levy_point_beyond_w_equal_1_8_h() {
    // Levy's "edge displacement zero" case: Q = 278.5 gives w0/h between
    // 1.827 and 1.846 (as quoted from NACA TN 846).
    let vk = sweep(FormulationKind::LocalVonKarman, 8, 278.5);
    let w = vk.last().unwrap().1;
    println!("Q = 278.5: w0/h = {w:.4}");
    assert!((1.81..=1.86).contains(&w), "{w}");
}

#[test]
fn local_cauchy_captures_membrane_stiffening_by_corotation() {
    // Linear strain in a frame that follows each element still sees the
    // stretching of the mid-surface: at 12 x 12 it is within 1 % of von Karman.
    let c = sweep(FormulationKind::LocalCauchy, 12, 250.0);
    let vk = sweep(FormulationKind::LocalVonKarman, 12, 250.0);
    for (q, _) in LEVY {
        let (a, b) = (at(&c, q), at(&vk, q));
        assert!((a / b - 1.0).abs() < 0.01, "Q = {q}: {a} vs {b}");
    }
}
