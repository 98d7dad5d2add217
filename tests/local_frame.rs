//! The seed's local-frame formulation (FORMULATION.md §4): rigid motions give
//! `q = 0`; the force is the exact gradient of `U(q(Q))` (frame variation
//! included); the tangent is the exact derivative of the force; the forces of
//! each element are self-equilibrated.

use lamina::element::Plate48;
use lamina::formulation::{Formulation, FormulationKind, LocalFrame, Material, NE};
use lamina::math::{cross, mat_vec, normalized, rotation, Vec3};
use lamina::mesh::{Mesh, Placement};
use proptest::prelude::*;

const A: f64 = 0.12;
const B: f64 = 0.08;

fn material() -> Material {
    Material { youngs_modulus: 2.0e5, poisson_ratio: 0.3, density: 1.0, thickness: 0.01 }
}

fn placement(tilt: [f64; 3]) -> Placement {
    Placement::new([0.3, -0.1, 0.2], [1.0, tilt[0], tilt[1]], [tilt[2], 1.0, 0.4]).unwrap()
}

fn formulation(kind: FormulationKind, p: &Placement) -> LocalFrame {
    LocalFrame::new(kind, &Plate48::new(A, B), &material(), 5, (p.e1, p.e2))
}

/// Reference coordinates of the single element of an `A x B` mesh.
fn reference(p: &Placement) -> [f64; NE] {
    let mesh = Mesh::new(A, B, 1, 1, *p);
    let mut qe = [0.0; NE];
    mesh.gather(0, &mesh.reference_coordinates(), &mut qe);
    qe
}

/// Element displacement of a rigid motion (rotation `rot` about `pivot`, then `t`).
fn rigid(p: &Placement, rot: &[[f64; 3]; 3], pivot: Vec3, t: Vec3) -> [f64; NE] {
    let q = reference(p);
    let mut u = [0.0; NE];
    for k in 0..16 {
        let v = [q[3 * k], q[3 * k + 1], q[3 * k + 2]];
        let (base, shift) =
            if k % 4 == 0 { ([v[0] - pivot[0], v[1] - pivot[1], v[2] - pivot[2]], t) } else { (v, [0.0; 3]) };
        let r = mat_vec(rot, &base);
        for c in 0..3 {
            u[3 * k + c] = r[c] - base[c] + shift[c];
        }
    }
    u
}

/// A large deformation on top of a large rigid rotation.
fn deformed(p: &Placement, amp: f64, angle: f64) -> [f64; NE] {
    let rot = rotation(&normalized(&[0.3, -0.5, 0.8]).unwrap(), angle);
    let mut u = rigid(p, &rot, [0.0; 3], [0.1, 0.2, -0.3]);
    for (i, v) in u.iter_mut().enumerate() {
        *v += amp * ((i as f64) * 1.37).sin() * if (i / 3) % 4 == 0 { A } else { 1.0 };
    }
    u
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn rigid_motions_give_zero_local_coordinates(
        ax in prop::array::uniform3(-1.0f64..1.0),
        angle in -std::f64::consts::PI..=std::f64::consts::PI,
        t in prop::array::uniform3(-10.0f64..10.0),
        pivot in prop::array::uniform3(-1.0f64..1.0),
        tilt in prop::array::uniform3(-1.0f64..1.0),
    ) {
        let axis = normalized(&ax).unwrap_or([0.0, 0.0, 1.0]);
        let p = placement(tilt);
        let u = rigid(&p, &rotation(&axis, angle), pivot, t);
        for kind in [FormulationKind::LocalCauchy, FormulationKind::LocalVonKarman] {
            let f = formulation(kind, &p);
            let q = f.local_coordinates(&u);
            // Position entries relative to the element size, slopes as they are.
            let worst = q.iter().enumerate().map(|(i, v)| if (i / 3) % 4 == 0 { v.abs() / A } else { v.abs() }).fold(0.0, f64::max);
            prop_assert!(worst < 1e-13, "{kind:?}: |q| = {worst:e}");
            let mut force = [0.0; NE];
            let energy = f.force(&u, &mut force);
            let fmax = force.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            // Against the force of a unit strain, E h b.
            prop_assert!(fmax < 1e-10 * 2.0e5 * 0.01 * B, "force {fmax:e}");
            prop_assert!(energy.abs() < 1e-20, "energy {energy:e}");
        }
    }
}

#[test]
fn force_is_the_gradient_of_energy_including_the_frame_variation() {
    let p = placement([0.2, -0.1, 0.3]);
    for kind in [FormulationKind::LocalCauchy, FormulationKind::LocalVonKarman] {
        let f = formulation(kind, &p);
        for angle in [0.0, 0.7, 2.9] {
            let u = deformed(&p, 0.02, angle);
            let mut g = [0.0; NE];
            f.force(&u, &mut g);
            let gmax = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let h = 1e-7;
            for i in 0..NE {
                let (mut up, mut um) = (u, u);
                up[i] += h;
                um[i] -= h;
                let fd = (f.energy(&up) - f.energy(&um)) / (2.0 * h);
                assert!((fd - g[i]).abs() < 1e-6 * gmax, "{kind:?} angle {angle} coord {i}: {fd} vs {}", g[i]);
            }
        }
    }
}

#[test]
fn tangent_is_the_derivative_of_force() {
    let p = placement([0.2, -0.1, 0.3]);
    for kind in [FormulationKind::LocalCauchy, FormulationKind::LocalVonKarman] {
        let f = formulation(kind, &p);
        let u = deformed(&p, 0.02, 1.3);
        let mut g = [0.0; NE];
        let mut k = [0.0; NE * NE];
        f.tangent(&u, &mut g, &mut k);
        let kmax = k.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let h = 1e-7;
        let (mut fp, mut fm) = ([0.0; NE], [0.0; NE]);
        for j in 0..NE {
            let (mut up, mut um) = (u, u);
            up[j] += h;
            um[j] -= h;
            f.force(&up, &mut fp);
            f.force(&um, &mut fm);
            for i in 0..NE {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                assert!((fd - k[i * NE + j]).abs() < 1e-6 * kmax, "{kind:?} ({i},{j}): {fd} vs {}", k[i * NE + j]);
            }
        }
    }
}

#[test]
fn element_forces_have_zero_net_force_and_moment_about_any_point() {
    let p = placement([0.2, -0.1, 0.3]);
    let q_ref = reference(&p);
    for kind in [FormulationKind::LocalCauchy, FormulationKind::LocalVonKarman] {
        let f = formulation(kind, &p);
        for angle in [0.4, 2.5] {
            let u = deformed(&p, 0.03, angle);
            let mut force = [0.0; NE];
            f.force(&u, &mut force);
            let fmax = force.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for point in [[0.0; 3], [5.0, -3.0, 2.0]] {
                let (mut net, mut moment) = ([0.0; 3], [0.0; 3]);
                for k in 0..16 {
                    let fk = [force[3 * k], force[3 * k + 1], force[3 * k + 2]];
                    let mut v =
                        [q_ref[3 * k] + u[3 * k], q_ref[3 * k + 1] + u[3 * k + 1], q_ref[3 * k + 2] + u[3 * k + 2]];
                    if k % 4 == 0 {
                        for c in 0..3 {
                            net[c] += fk[c];
                            v[c] -= point[c];
                        }
                    }
                    let m = cross(&v, &fk);
                    for c in 0..3 {
                        moment[c] += m[c];
                    }
                }
                for c in 0..3 {
                    assert!(net[c].abs() < 1e-11 * fmax, "{kind:?}: net force {net:?}");
                    assert!(moment[c].abs() < 1e-11 * fmax, "{kind:?}: net moment {moment:?} about {point:?}");
                }
            }
        }
    }
}

#[test]
fn multipliers_are_the_energy_gradient_in_the_frame() {
    // lambda = dU/dq (closed form): check against finite differences of the
    // strain energy in local coordinates, through a state whose q is known.
    let p = placement([0.0, 0.0, 0.0]);
    let f = formulation(FormulationKind::LocalVonKarman, &p);
    let u = deformed(&p, 0.01, 0.0);
    let lambda = f.multipliers(&u);
    let q = f.local_coordinates(&u);
    assert!(q.iter().any(|v| v.abs() > 1e-3));
    // U as a function of q alone: perturbing u along a coordinate that only
    // moves q (a slope of node 2 at zero rotation) changes U by lambda . dq.
    let h = 1e-7;
    let i = 3 * 6 + 2; // z of R_Y at local node 1: a slope, so it changes q but not the frame
    let (mut up, mut um) = (u, u);
    up[i] += h;
    um[i] -= h;
    let dq: Vec<f64> = f
        .local_coordinates(&up)
        .iter()
        .zip(f.local_coordinates(&um).iter())
        .map(|(a, b)| (a - b) / (2.0 * h))
        .collect();
    let predicted: f64 = lambda.iter().zip(&dq).map(|(l, d)| l * d).sum();
    let fd = (f.energy(&up) - f.energy(&um)) / (2.0 * h);
    assert!((predicted - fd).abs() < 1e-6 * fd.abs().max(1e-12), "{predicted} vs {fd}");
}

#[test]
fn von_karman_quadrature_order_5_is_close_to_the_exact_order_7() {
    // The membrane integrand is of degree 12 per direction: 7 x 7 Gauss
    // points integrate it exactly, the default 5 x 5 all but the quartic
    // |grad u3|^4 term. On a state with w ~ 3 h (far beyond the benchmarks)
    // the energies differ by less than 1e-5 relative.
    let p = placement([0.0, 0.0, 0.0]);
    let m = material();
    let exact = LocalFrame::new(FormulationKind::LocalVonKarman, &Plate48::new(A, B), &m, 7, (p.e1, p.e2));
    let default = formulation(FormulationKind::LocalVonKarman, &p);
    let mut u = [0.0; NE];
    // A bending bump: normal displacement of 3 thicknesses at corner 3, with slopes.
    u[3 * 8 + 2] = 0.03;
    u[3 * 9 + 2] = 0.2;
    u[3 * 10 + 2] = 0.15;
    let (e5, e7) = (default.energy(&u), exact.energy(&u));
    println!("von Karman energy: order 5 {e5:.8e}, order 7 {e7:.8e}, relative {:.2e}", (e5 / e7 - 1.0).abs());
    assert!((e5 / e7 - 1.0).abs() < 1e-5);
}

#[test]
fn batched_block_forces_equal_the_element_forces() {
    // The Cauchy block kernel (matrix-matrix products over a block) and the
    // element-by-element path of the default method compute the same sums
    // in another order: equal to round-off, energies too.
    let p = placement([0.1, 0.4, -0.2]);
    for kind in [FormulationKind::LocalCauchy, FormulationKind::LocalVonKarman] {
        let f = formulation(kind, &p);
        for n in [1, 7, lamina::formulation::BLOCK] {
            let ue: Vec<[f64; NE]> = (0..n).map(|k| deformed(&p, 0.01 + 0.001 * k as f64, 0.3 * k as f64)).collect();
            let mut fe = vec![[0.0; NE]; n];
            let energy = f.force_block(&ue, &mut fe);
            let mut sum = 0.0;
            for (u, fb) in ue.iter().zip(&fe) {
                let mut g = [0.0; NE];
                sum += f.force(u, &mut g);
                let gmax = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let worst = g.iter().zip(fb).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                assert!(worst <= 1e-13 * gmax, "{kind:?} block of {n}: {worst:e} of {gmax:e}");
            }
            assert!((energy - sum).abs() <= 1e-13 * sum.abs(), "{kind:?}: energy {energy} vs {sum}");
        }
    }
}
