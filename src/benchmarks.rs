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
