//! Reference values of the benchmark problems (BENCHMARKS.md), from plate
//! theory and the literature — never from this code. Tests, the CLI and the
//! docs compare against these.

use lamina::formulation::Material;

/// S1: simply supported square, uniform `q`: centre deflection
/// `0.00406235 q a^4 / D` (Navier series; Timoshenko & Woinowsky-Krieger).
pub fn s1_centre(q: f64, a: f64, m: &Material) -> f64 {
    0.00406235 * q * a.powi(4) / m.bending_stiffness()
}

/// S1p: simply supported square, central point load `P`: centre deflection
/// `0.0116008 P a^2 / D`.
pub fn s1p_centre(p: f64, a: f64, m: &Material) -> f64 {
    0.0116008 * p * a * a / m.bending_stiffness()
}

/// S2: clamped square, uniform `q`: centre deflection `0.0012653 q a^4 / D`.
pub fn s2_centre(q: f64, a: f64, m: &Material) -> f64 {
    0.0012653 * q * a.powi(4) / m.bending_stiffness()
}

/// S3: cantilever strip `L x b`, `nu = 0`, total tip load `P`:
/// `P L^3 / (3 E b h^3 / 12)`.
pub fn s3_tip(p: f64, l: f64, b: f64, m: &Material) -> f64 {
    p * l.powi(3) / (3.0 * m.youngs_modulus * b * m.thickness.powi(3) / 12.0)
}

/// S4 (Sze, Liu & Lo 2004, problem 3.1): load fractions `P / P_max`.
pub const S4_FACTORS: [f64; 10] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0];
/// S4: reference tip `-u` at [`S4_FACTORS`].
pub const S4_MINUS_U: [f64; 10] = [0.103, 0.381, 0.763, 1.184, 1.604, 2.002, 2.370, 2.705, 3.010, 3.286];
/// S4: reference tip `w` at [`S4_FACTORS`].
pub const S4_W: [f64; 10] = [1.309, 2.493, 3.488, 4.292, 4.933, 5.444, 5.855, 6.190, 6.467, 6.698];

/// S5: exact tip `(-u, w)` of a strip of length `l` and bending stiffness
/// `ei` under end moment `moment` (uniform curvature `M / EI`).
pub fn s5_tip(moment: f64, l: f64, ei: f64) -> (f64, f64) {
    let r = ei / moment;
    (l - r * (l / r).sin(), r * (1.0 - (l / r).cos()))
}

/// For the built-in linear benchmarks (S1, S1p, S2, S3 as shipped in
/// `examples/`), the reference deflection \[m\] of their single sensor, from
/// the scenario's own size, material and load.
pub fn linear_reference(name: &str, s: &lamina::scenario::Scenario) -> Option<f64> {
    use lamina::model::Load;
    let (lx, ly) = s.first_plate().size;
    let m = &s.first_plate().material;
    let load = s.first_plate().loads.first()?;
    match (name, load) {
        ("s1", Load::Pressure { value, .. }) => Some(s1_centre(*value, lx, m)),
        ("s1p", Load::Point { force, .. }) => Some(s1p_centre(force[2], lx, m)),
        ("s2", Load::Pressure { value, .. }) => Some(s2_centre(*value, lx, m)),
        ("s3", Load::EdgeForce { per_length, .. }) => Some(s3_tip(per_length[2] * ly, lx, ly, m)),
        _ => None,
    }
}

/// M1 (all edges simply supported): the six lowest `lambda = omega a^2
/// sqrt(rho h / D) = pi^2 (m^2 + n^2)`, as tabulated in BENCHMARKS.md.
pub const M1_LAMBDA: [f64; 6] = [19.739, 49.348, 49.348, 78.957, 98.696, 98.696];

/// M2 (all edges clamped): the six lowest `lambda`, as tabulated in BENCHMARKS.md.
pub const M2_LAMBDA: [f64; 6] = [35.985, 73.394, 73.394, 108.217, 131.581, 132.205];

/// The frequency \[Hz\] of a square plate of side `a` with dimensionless
/// frequency `lambda = omega a^2 sqrt(rho h / D)`:
/// `f = lambda sqrt(D / (rho h)) / (2 pi a^2)`.
pub fn plate_frequency_hz(lambda: f64, a: f64, m: &Material) -> f64 {
    lambda * (m.bending_stiffness() / m.areal_density()).sqrt() / (2.0 * std::f64::consts::PI * a * a)
}

/// The complete elliptic integral of the first kind `K(k)`, by the
/// arithmetic-geometric mean: `K = pi / (2 agm(1, sqrt(1 - k^2)))`.
pub fn elliptic_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0f64, (1.0 - k * k).sqrt());
    for _ in 0..30 {
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    std::f64::consts::PI / (2.0 * a)
}

/// The period of a rigid pendulum released at rest from `theta0` \[rad\]:
/// `4 sqrt(I_o / (m g d)) K(sin(theta0 / 2))`, with `I_o` its moment of
/// inertia about the pivot and `d` the distance of its centre of mass
/// (MB1, MB3 of MULTIBODY.md).
pub fn pendulum_period(i_o: f64, m: f64, g: f64, d: f64, theta0: f64) -> f64 {
    4.0 * (i_o / (m * g * d)).sqrt() * elliptic_k((0.5 * theta0).sin())
}

/// MB1: `m = 2 kg`, a 0.1 m cube (`I = m s^2 / 6`), 0.5 m below the pivot,
/// released at 90 deg.
pub fn mb1_period() -> f64 {
    let (m, s, d) = (2.0, 0.1, 0.5);
    pendulum_period(m * s * s / 6.0 + m * d * d, m, 9.81, d, std::f64::consts::FRAC_PI_2)
}

/// MB3: the steel plate (`L = 0.3 m`, `h = 0.01 m`, `rho = 7850`) on its edge
/// line with the body's 0.01 kg m^2, released 5 deg from straight down.
pub fn mb3_period() -> f64 {
    let (l, h, rho) = (0.3, 0.01, 7850.0);
    let mp = rho * l * l * h;
    pendulum_period(mp * l * l / 3.0 + 0.01, mp, 9.81, 0.5 * l, 5f64.to_radians())
}

/// The mean period of an oscillating series `(t, value)`: the mean
/// interval between its upward crossings of the middle of its range
/// (linear interpolation), `None` if it crosses fewer than twice.
pub fn mean_period(series: &[(f64, f64)]) -> Option<f64> {
    let (lo, hi) = series.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let mid = 0.5 * (lo + hi);
    let ups: Vec<f64> = series
        .windows(2)
        .filter(|w| w[0].1 < mid && w[1].1 >= mid)
        .map(|w| w[0].0 + (w[1].0 - w[0].0) * (mid - w[0].1) / (w[1].1 - w[0].1))
        .collect();
    (ups.len() >= 2).then(|| (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64)
}

/// MB5's independent beam solution: the tip's transverse displacement in
/// the hub frame `(t, v(L, t))` of a uniform Euler–Bernoulli beam clamped
/// on the axis of a hub whose angle follows `law`, every `every` seconds
/// from 0 to `t_end`.
///
/// The beam is axially rigid and its transverse motion `v(x, t)` in the
/// rotating frame is linear with the centrifugal stiffening (Kane, Ryan &
/// Banerjee 1987, the "dynamically correct" linear model):
///
/// ```text
/// rho A v'' + EI v'''' - (T v')' - rho A Omega^2 v = -rho A alpha x,
/// T(x) = rho A Omega^2 (L^2 - x^2) / 2,
/// ```
///
/// with `Omega`, `alpha` the hub's rate and acceleration. It is discretized
/// by `elements` Hermite cubic beam elements (consistent mass; the tension
/// and the load by 4-point Gauss) and integrated by Newmark's average
/// acceleration with the step `dt` (dividing `every`). A different model,
/// discretization and integrator from the plate's: it checks the whole
/// chain of the plate clamped to a driven body.
#[allow(clippy::too_many_arguments)]
pub fn spin_up_beam_tip(
    law: &lamina::model::joint::DriveLaw,
    length: f64,
    ei: f64,
    rho_a: f64,
    elements: usize,
    dt: f64,
    every: f64,
    t_end: f64,
) -> Vec<(f64, f64)> {
    use faer::linalg::solvers::Solve;
    use faer::Mat;
    let le = length / elements as f64;
    let n = 2 * elements; // (v, v') at nodes 1..=elements; node 0 clamped
    let (gx, gw) = (
        [-0.861_136_311_594_053, -0.339_981_043_584_856, 0.339_981_043_584_856, 0.861_136_311_594_053],
        [0.347_854_845_137_454, 0.652_145_154_862_546, 0.652_145_154_862_546, 0.347_854_845_137_454],
    );
    // Hermite shape functions and their slopes on [0, le].
    let shape = |s: f64| -> ([f64; 4], [f64; 4]) {
        let (x, l) = (s, le);
        let xi = x / l;
        (
            [
                1.0 - 3.0 * xi * xi + 2.0 * xi.powi(3),
                x * (1.0 - xi).powi(2),
                3.0 * xi * xi - 2.0 * xi.powi(3),
                x * (xi * xi - xi),
            ],
            [
                (-6.0 * xi + 6.0 * xi * xi) / l,
                1.0 - 4.0 * xi + 3.0 * xi * xi,
                (6.0 * xi - 6.0 * xi * xi) / l,
                3.0 * xi * xi - 2.0 * xi,
            ],
        )
    };
    let (mut m, mut kb, mut kg, mut fx) =
        (Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, n), Mat::<f64>::zeros(n, n), vec![0.0; n]);
    let c = ei / le.powi(3);
    let kbe = [
        [12.0, 6.0 * le, -12.0, 6.0 * le],
        [6.0 * le, 4.0 * le * le, -6.0 * le, 2.0 * le * le],
        [-12.0, -6.0 * le, 12.0, -6.0 * le],
        [6.0 * le, 2.0 * le * le, -6.0 * le, 4.0 * le * le],
    ];
    let me = [
        [156.0, 22.0 * le, 54.0, -13.0 * le],
        [22.0 * le, 4.0 * le * le, 13.0 * le, -3.0 * le * le],
        [54.0, 13.0 * le, 156.0, -22.0 * le],
        [-13.0 * le, -3.0 * le * le, -22.0 * le, 4.0 * le * le],
    ];
    for e in 0..elements {
        // Global index of local dof a (none for the clamped node 0).
        let dof = |a: usize| -> Option<usize> {
            let node = e + a / 2;
            (node > 0).then(|| 2 * (node - 1) + a % 2)
        };
        let x0 = e as f64 * le;
        let (mut ge, mut fe) = ([[0.0; 4]; 4], [0.0; 4]);
        for (xg, wg) in gx.iter().zip(&gw) {
            let s = 0.5 * le * (1.0 + xg);
            let w = 0.5 * le * wg;
            let (nv, dn) = shape(s);
            let x = x0 + s;
            let tension = 0.5 * rho_a * (length * length - x * x);
            for a in 0..4 {
                fe[a] += w * rho_a * x * nv[a];
                for b in 0..4 {
                    ge[a][b] += w * tension * dn[a] * dn[b];
                }
            }
        }
        for a in 0..4 {
            let Some(i) = dof(a) else { continue };
            fx[i] += fe[a];
            for b in 0..4 {
                let Some(j) = dof(b) else { continue };
                m[(i, j)] += rho_a * le / 420.0 * me[a][b];
                kb[(i, j)] += c * kbe[a][b];
                kg[(i, j)] += ge[a][b];
            }
        }
    }
    let (beta, gamma) = (0.25, 0.5);
    let tip = n - 2;
    let stiffness = |t: f64| {
        let (_, w, _) = law.at(t);
        &kb + (&kg - &m) * faer::Scale(w * w)
    };
    let load = |t: f64| -> Vec<f64> {
        let (_, _, alpha) = law.at(t);
        fx.iter().map(|f| -alpha * f).collect()
    };
    let (mut v, mut vd) = (vec![0.0; n], vec![0.0; n]);
    // Initial acceleration: M a = f(0) - K(0) v.
    let mut acc = {
        let mut rhs = Mat::<f64>::from_fn(n, 1, |i, _| load(0.0)[i]);
        m.partial_piv_lu().solve_in_place(rhs.as_mut());
        (0..n).map(|i| rhs[(i, 0)]).collect::<Vec<f64>>()
    };
    let per = (every / dt).round() as usize;
    let steps = (t_end / dt).round() as usize;
    let mut out = vec![(0.0, 0.0)];
    for k in 1..=steps {
        let t = k as f64 * dt;
        let kt = stiffness(t);
        let keff = &m * faer::Scale(1.0 / (beta * dt * dt)) + &kt;
        // Predictors.
        let vp: Vec<f64> = (0..n).map(|i| v[i] + dt * vd[i] + (0.5 - beta) * dt * dt * acc[i]).collect();
        let f = load(t);
        let vpm = Mat::<f64>::from_fn(n, 1, |i, _| vp[i]);
        let mv = &m * &vpm;
        let mut rhs = Mat::<f64>::from_fn(n, 1, |i, _| f[i] + mv[(i, 0)] / (beta * dt * dt));
        keff.partial_piv_lu().solve_in_place(rhs.as_mut());
        for i in 0..n {
            let vn = rhs[(i, 0)];
            let an = (vn - vp[i]) / (beta * dt * dt);
            vd[i] += dt * ((1.0 - gamma) * acc[i] + gamma * an);
            acc[i] = an;
            v[i] = vn;
        }
        if k % per == 0 {
            out.push((t, v[tip]));
        }
    }
    out
}
