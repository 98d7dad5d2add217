//! Reference values of the benchmark problems (BENCHMARKS.md), from plate
//! theory and the literature — never from this code. Tests, the CLI and the
//! docs compare against these.

use crate::formulation::Material;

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
/// `examples/`), the reference deflection [m] of their single sensor, from
/// the scenario's own size, material and load.
pub fn linear_reference(name: &str, s: &crate::scenario::Scenario) -> Option<f64> {
    use crate::model::Load;
    let (lx, ly) = s.size;
    let m = &s.material;
    let load = s.loads.first()?;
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

/// The frequency [Hz] of a square plate of side `a` with dimensionless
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

/// The period of a rigid pendulum released at rest from `theta0` [rad]:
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
