//! Invariance of the continuum formulation (BENCHMARKS.md, "Invariance and
//! consistency"): rigid motions of any size give zero strain energy and zero
//! elastic force, to rounding.

use lamina::formulation::{Continuum, Material};
use lamina::math::{mat_vec, normalized, rotation, sub};
use lamina::mesh::{Mesh, Placement};
use lamina::model::Model;
use proptest::prelude::*;

fn model(placement: Placement) -> Model {
    let m = Material { youngs_modulus: 1.0e5, poisson_ratio: 0.3, density: 7810.0, thickness: 0.01 };
    let mesh = Mesh::new(0.3, 0.3, 3, 3, placement);
    let f = Continuum::new(mesh.element(), &m, Continuum::DEFAULT_ORDER, (placement.e1, placement.e2));
    Model::new(mesh, m, Box::new(f), vec![], &[])
}

/// Displacement of a rigid motion: rotation `rot` about `pivot`, then `t`.
fn rigid_displacement(model: &Model, rot: &[[f64; 3]; 3], pivot: [f64; 3], t: [f64; 3]) -> Vec<f64> {
    let q = &model.q_ref;
    let mut u = vec![0.0; q.len()];
    for n in 0..model.plates[0].mesh.n_nodes() {
        let b = 12 * n;
        let r = [q[b], q[b + 1], q[b + 2]];
        let rp = sub(&r, &pivot);
        let moved = mat_vec(rot, &rp);
        for c in 0..3 {
            u[b + c] = moved[c] - rp[c] + t[c];
        }
        for s in 1..4 {
            let v = [q[b + 3 * s], q[b + 3 * s + 1], q[b + 3 * s + 2]];
            let rv = mat_vec(rot, &v);
            for c in 0..3 {
                u[b + 3 * s + c] = rv[c] - v[c];
            }
        }
    }
    u
}

/// Norm of the elastic force of a unit uniaxial strain `u = X e1` (the
/// scale "relative to a unit-strain force").
fn unit_strain_force(model: &Model) -> f64 {
    let p = model.plates[0].mesh.placement;
    let mut u = vec![0.0; model.q_ref.len()];
    for n in 0..model.plates[0].mesh.n_nodes() {
        let (x, _) = model.plates[0].mesh.node_material(n);
        for c in 0..3 {
            u[12 * n + c] = x * p.e1[c];
            u[12 * n + 3 + c] = p.e1[c];
        }
    }
    let mut f = vec![0.0; u.len()];
    model.elastic_force(&u, &mut f);
    f.iter().map(|v| v * v).sum::<f64>().sqrt()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn rigid_motions_give_zero_energy_and_force(
        ax in prop::array::uniform3(-1.0f64..1.0),
        angle in -std::f64::consts::PI..std::f64::consts::PI,
        t in prop::array::uniform3(-10.0f64..10.0),
        pivot in prop::array::uniform3(-1.0f64..1.0),
        tilt in prop::array::uniform3(-1.0f64..1.0),
    ) {
        let axis = normalized(&ax).unwrap_or([0.0, 0.0, 1.0]);
        // A placement that is itself tilted, so the reference is not the XY plane.
        let placement = Placement::new([0.1, -0.2, 0.3], [1.0, tilt[0], tilt[1]], [tilt[2], 1.0, 0.0]).unwrap();
        let m = model(placement);
        let scale = unit_strain_force(&m);
        let u = rigid_displacement(&m, &rotation(&axis, angle), pivot, t);
        let mut f = vec![0.0; u.len()];
        let energy = m.elastic_force(&u, &mut f);
        let fnorm = f.iter().map(|v| v * v).sum::<f64>().sqrt();
        prop_assert!(fnorm <= 1e-10 * scale, "force {fnorm:e} vs unit-strain force {scale:e}");
        // Unit-strain energy is 1/2 E h / (1 - nu^2) A (times O(1)); compare with it.
        let unit_energy = 0.5 * 1.0e5 * 0.01 / 0.91 * 0.09;
        prop_assert!(energy.abs() <= 1e-12 * unit_energy, "energy {energy:e}");
    }
}

#[test]
fn elastic_forces_of_each_element_sum_to_zero_force_and_moment() {
    // Equilibrium of the element's own internal forces at a deformed state:
    // zero net force and zero net moment about the origin (a rotation-invariant
    // energy has a gradient orthogonal to every rigid velocity field).
    let m = model(Placement::identity());
    let mut u = vec![0.0; m.q_ref.len()];
    for (i, v) in u.iter_mut().enumerate() {
        *v = 0.02 * ((i as f64) * 0.77).sin();
    }
    let q = m.positions(&u);
    let formulation = &m.plates[0].formulation;
    for e in 0..m.plates[0].mesh.n_elements() {
        let mut ue = [0.0; 48];
        let mut qe = [0.0; 48];
        m.plates[0].mesh.gather(e, &u, &mut ue);
        m.plates[0].mesh.gather(e, &q, &mut qe);
        let mut f = [0.0; 48];
        formulation.force(&ue, &mut f);
        let fmax = f.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut net = [0.0; 3];
        let mut moment = [0.0; 3];
        for k in 0..16 {
            let fk = [f[3 * k], f[3 * k + 1], f[3 * k + 2]];
            let vk = [qe[3 * k], qe[3 * k + 1], qe[3 * k + 2]];
            if k % 4 == 0 {
                for c in 0..3 {
                    net[c] += fk[c];
                }
            }
            // Every nodal vector turns with a rigid rotation: moment sum v x f.
            let mk = lamina::math::cross(&vk, &fk);
            for c in 0..3 {
                moment[c] += mk[c];
            }
        }
        for c in 0..3 {
            assert!(net[c].abs() < 1e-10 * fmax, "element {e}: net force {net:?}");
            assert!(moment[c].abs() < 1e-10 * fmax, "element {e}: net moment {moment:?}");
        }
    }
}
