//! Cost of the elastic force per element and per 25 x 25 mesh, for each
//! formulation (the seed's efficiency claim). Run with
//! `cargo bench --bench elastic_force` (`lamina bench` measures the same
//! quantities for docs/PERFORMANCE.md).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use lamina::formulation::{FormulationKind, Material, NE};
use lamina::mesh::{Edge, Mesh, Placement};
use lamina::model::{Model, Support};
use lamina_study::bench::deformed_state;
use std::hint::black_box;

/// The B1 plate (BENCHMARKS.md) on an `n x n` mesh.
fn model(kind: FormulationKind, n: usize) -> Model {
    let m = Material { youngs_modulus: 1.0e5, poisson_ratio: 0.3, density: 7810.0, thickness: 0.01 };
    let mesh = Mesh::new(0.3, 0.3, n, n, Placement::identity());
    let f = kind.build(mesh.element(), &m, 5, (mesh.placement.e1, mesh.placement.e2));
    Model::new(mesh, m, f, vec![Support::Hinged(Edge::X0)], &[])
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("element");
    for kind in FormulationKind::ALL {
        let m = model(kind, 25);
        let u = deformed_state(&m);
        let mut ue = [0.0; NE];
        m.plates[0].mesh.gather(300, &u, &mut ue);
        let mut f = [0.0; NE];
        let mut k = vec![0.0; NE * NE];
        g.bench_with_input(BenchmarkId::new("force", kind.name()), &ue, |b, ue| {
            b.iter(|| m.plates[0].formulation.force(black_box(ue), &mut f))
        });
        g.bench_with_input(BenchmarkId::new("force+tangent", kind.name()), &ue, |b, ue| {
            let k: &mut [f64; NE * NE] = (&mut k[..]).try_into().unwrap();
            b.iter(|| m.plates[0].formulation.tangent(black_box(ue), &mut f, k))
        });
    }
    g.finish();
    let mut g = c.benchmark_group("mesh-25x25");
    for kind in FormulationKind::ALL {
        let m = model(kind, 25);
        let u = deformed_state(&m);
        let mut f = vec![0.0; u.len()];
        let mut work = lamina::model::ForceWork::new(&m);
        g.bench_function(BenchmarkId::new("force", kind.name()), |b| {
            b.iter(|| m.elastic_force_with(black_box(&u), &mut f, &mut work))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
