//! External loads and their consistent generalized forces
//! (FORMULATION.md §2): gravity `rho h integral S^T g dA`, pressure (dead:
//! `p integral S^T n0 dA`; follower: `p integral S^T (r_x x r_y) dA`), point
//! forces `S(X, Y)^T F` at any material point, edge line forces
//! `integral S^T f ds`, and follower edge moments.
//!
//! Follower edge moment `m` per unit length on an edge with outward material
//! direction `d` (`+X` on `x1`, `-X` on `x0`, `+Y` on `y1`, `-Y` on `y0`):
//! its virtual work is `m integral n . delta t ds`, with `t = r_d / |r_d|`
//! the outward unit tangent, so
//! `f = +/- m integral S_d^T n / |r_d| ds`. A positive `m` turns the outward
//! tangent towards `+n`: it bends the plate towards its normal (positive
//! curvature), and on a strip clamped at `x0` it rolls the free end `x1` up
//! by `M L / EI` (benchmark S5). Follower loads depend on the configuration;
//! their tangents are not symmetric in general.

use crate::element::{Field, GaussRule, D_N, D_X, D_Y};
use crate::formulation::NE;
use crate::math::{cross, norm, skew, Vec3};
use crate::mesh::{Edge, Mesh};

/// One external load, in the mesh's terms.
#[derive(Clone, Debug, PartialEq)]
pub enum Load {
    /// Body acceleration `g` [m/s^2] acting on the mass `rho h dA`.
    Gravity(Vec3),
    /// Uniform pressure `p` \[Pa\] along the reference normal (dead) or the
    /// current normal (follower).
    Pressure {
        /// Pressure \[Pa\].
        value: f64,
        /// Follow the current normal.
        follower: bool,
    },
    /// Force \[N\] at material point `(X, Y)`.
    Point {
        /// Material point.
        at: (f64, f64),
        /// Force in global components \[N\].
        force: Vec3,
    },
    /// Dead line force [N/m] along an edge.
    EdgeForce {
        /// The edge.
        edge: Edge,
        /// Force per unit reference length [N/m].
        per_length: Vec3,
    },
    /// Follower moment [N m/m] about an edge's tangent (see module docs).
    EdgeMoment {
        /// The edge.
        edge: Edge,
        /// Moment per unit reference length [N m / m].
        per_length: f64,
    },
}

/// Gauss order used for load integrals over an element or along an edge.
const LOAD_ORDER: usize = 5;

/// The loads of a model, with the configuration-independent part summed once.
#[derive(Clone, Debug)]
pub struct LoadSet {
    /// Sum of the dead loads as a full coordinate vector (factor 1).
    pub constant: Vec<f64>,
    /// Loads that follow the deformation.
    followers: Vec<Load>,
    /// The gravity part of `constant`, for the potential energy.
    gravity: Vec<f64>,
}

/// Points `(element, x, y, weight * ds)` along an edge.
fn edge_points(mesh: &Mesh, edge: Edge) -> Vec<(usize, f64, f64, f64)> {
    let (a, b) = mesh.element().size();
    let rule = GaussRule::new(LOAD_ORDER);
    let mut pts = Vec::new();
    for e in mesh.edge_elements(edge) {
        for (t, w) in rule.points.iter().zip(&rule.weights) {
            pts.push(match edge {
                Edge::X0 => (e, 0.0, t * b, w * b),
                Edge::X1 => (e, a, t * b, w * b),
                Edge::Y0 => (e, t * a, 0.0, w * a),
                Edge::Y1 => (e, t * a, b, w * a),
            });
        }
    }
    pts
}

/// `K_e += scale * s^T (A S_x + B S_y)` (row-major `48 x 48`): the tangent of
/// a load density `scale * s_k v(r_x, r_y)` with `dv = A dr_x + B dr_y`.
fn add_load_tangent(
    ke: &mut [f64],
    s_row: &[f64],
    scale: f64,
    a: &[[f64; 3]; 3],
    b: &[[f64; 3]; 3],
    s: &crate::element::ShapeDerivatives,
) {
    for k in 0..NE / 3 {
        let sk = scale * s_row[k];
        for l in 0..NE / 3 {
            for c in 0..3 {
                for d in 0..3 {
                    ke[(3 * k + c) * NE + 3 * l + d] += sk * (a[c][d] * s.d[D_X][l] + b[c][d] * s.d[D_Y][l]);
                }
            }
        }
    }
}

/// Add `scale * sum_k s_k v` into the full vector `f` for element `e`.
fn scatter_value(mesh: &Mesh, e: usize, s: &[f64], v: &Vec3, scale: f64, f: &mut [f64]) {
    let dofs = mesh.element_dofs(e);
    for (k, sk) in s.iter().take(NE / 3).enumerate() {
        for c in 0..3 {
            f[dofs[3 * k + c]] += scale * sk * v[c];
        }
    }
}

impl LoadSet {
    /// Sum the dead loads and keep the follower loads of `loads`.
    /// `areal_density` is `rho h` [kg/m^2].
    pub fn new(mesh: &Mesh, areal_density: f64, loads: &[Load]) -> Self {
        let n = mesh.n_coords();
        let mut constant = vec![0.0; n];
        let mut gravity = vec![0.0; n];
        let mut followers = Vec::new();
        let el = mesh.element();
        let area_points = el.gauss_points(LOAD_ORDER);
        let n0 = mesh.placement.normal();
        for load in loads {
            match load {
                Load::Gravity(g) => {
                    for e in 0..mesh.n_elements() {
                        for &(x, y, w) in &area_points {
                            let s = el.shape(x, y);
                            scatter_value(mesh, e, &s.d[D_N], g, areal_density * w, &mut gravity);
                        }
                    }
                }
                Load::Pressure { value, follower: false } => {
                    for e in 0..mesh.n_elements() {
                        for &(x, y, w) in &area_points {
                            let s = el.shape(x, y);
                            scatter_value(mesh, e, &s.d[D_N], &n0, value * w, &mut constant);
                        }
                    }
                }
                Load::Point { at, force } => {
                    if let Some((e, x, y)) = mesh.locate(at.0, at.1) {
                        let s = el.shape(x, y);
                        scatter_value(mesh, e, &s.d[D_N], force, 1.0, &mut constant);
                    }
                }
                Load::EdgeForce { edge, per_length } => {
                    for (e, x, y, w) in edge_points(mesh, *edge) {
                        let s = el.shape(x, y);
                        scatter_value(mesh, e, &s.d[D_N], per_length, w, &mut constant);
                    }
                }
                Load::Pressure { follower: true, .. } | Load::EdgeMoment { .. } => followers.push(load.clone()),
            }
        }
        for (c, g) in constant.iter_mut().zip(&gravity) {
            *c += g;
        }
        Self { constant, followers, gravity }
    }

    /// `true` if some load follows the deformation (its tangent is then
    /// generally unsymmetric).
    pub fn has_followers(&self) -> bool {
        !self.followers.is_empty()
    }

    /// Potential energy of gravity at displacement `u`, `-u . f_g` \[J\]
    /// (zero in the reference configuration).
    pub fn gravity_potential(&self, u: &[f64]) -> f64 {
        -u.iter().zip(&self.gravity).map(|(a, b)| a * b).sum::<f64>()
    }

    /// Work potential of all dead loads at displacement `u`, `-u . f_dead` \[J\].
    pub fn dead_potential(&self, u: &[f64]) -> f64 {
        -u.iter().zip(&self.constant).map(|(a, b)| a * b).sum::<f64>()
    }

    /// The generalized external force (factor 1) at displacement `u` from
    /// the reference `q_ref`: writes `f`.
    pub fn force(&self, mesh: &Mesh, q_ref: &[f64], u: &[f64], f: &mut [f64]) {
        f.copy_from_slice(&self.constant);
        self.followers_apply(
            mesh,
            q_ref,
            u,
            |e, fe, _| {
                let dofs = mesh.element_dofs(e);
                for (i, &d) in dofs.iter().enumerate() {
                    f[d] += fe[i];
                }
            },
            false,
        );
    }

    /// Calls `sink(element, f_e, Some(K_e))` with each element's follower
    /// force and its derivative `K_e = d f_e / d q_e` (row-major 48 x 48),
    /// at displacement `u` from the reference `q_ref`.
    pub fn follower_tangents(
        &self,
        mesh: &Mesh,
        q_ref: &[f64],
        u: &[f64],
        sink: impl FnMut(usize, &[f64; NE], Option<&[f64]>),
    ) {
        self.followers_apply(mesh, q_ref, u, sink, true);
    }

    fn followers_apply(
        &self,
        mesh: &Mesh,
        q_ref: &[f64],
        u: &[f64],
        mut sink: impl FnMut(usize, &[f64; NE], Option<&[f64]>),
        want_tangent: bool,
    ) {
        if self.followers.is_empty() {
            return;
        }
        let el = mesh.element();
        let q: Vec<f64> = q_ref.iter().zip(u).map(|(a, b)| a + b).collect();
        let mut qe = [0.0; NE];
        let mut fe = [0.0; NE];
        let mut ke = vec![0.0; if want_tangent { NE * NE } else { 0 }];
        for load in &self.followers {
            match load {
                Load::Pressure { value, .. } => {
                    let pts = el.gauss_points(LOAD_ORDER);
                    for e in 0..mesh.n_elements() {
                        mesh.gather(e, &q, &mut qe);
                        fe.fill(0.0);
                        ke.fill(0.0);
                        for &(x, y, w) in &pts {
                            let s = el.shape(x, y);
                            let fl = Field::interpolate(&s, &qe);
                            let m = cross(&fl.r_x, &fl.r_y);
                            let pw = value * w;
                            for k in 0..NE / 3 {
                                for c in 0..3 {
                                    fe[3 * k + c] += pw * s.d[D_N][k] * m[c];
                                }
                            }
                            if want_tangent {
                                // dm = -[r_y]x dr_x + [r_x]x dr_y
                                let jx = skew(&fl.r_y).map(|r| r.map(|v| -v));
                                let jy = skew(&fl.r_x);
                                add_load_tangent(&mut ke, &s.d[D_N], pw, &jx, &jy, &s);
                            }
                        }
                        sink(e, &fe, want_tangent.then_some(&ke[..]));
                    }
                }
                Load::EdgeMoment { edge, per_length } => {
                    let (row, sign) = match edge {
                        Edge::X0 => (D_X, -1.0),
                        Edge::X1 => (D_X, 1.0),
                        Edge::Y0 => (D_Y, -1.0),
                        Edge::Y1 => (D_Y, 1.0),
                    };
                    let mut current = usize::MAX;
                    let pts = edge_points(mesh, *edge);
                    for (i, &(e, x, y, w)) in pts.iter().enumerate() {
                        if e != current {
                            current = e;
                            mesh.gather(e, &q, &mut qe);
                            fe.fill(0.0);
                            ke.fill(0.0);
                        }
                        let s = el.shape(x, y);
                        let fl = Field::interpolate(&s, &qe);
                        let m = cross(&fl.r_x, &fl.r_y);
                        let g = norm(&m);
                        let nrm = [m[0] / g, m[1] / g, m[2] / g];
                        let rd = if row == D_X { fl.r_x } else { fl.r_y };
                        let ld = norm(&rd);
                        let mw = sign * per_length * w;
                        for k in 0..NE / 3 {
                            for c in 0..3 {
                                fe[3 * k + c] += mw * s.d[row][k] * nrm[c] / ld;
                            }
                        }
                        if want_tangent {
                            // v = n/|r_d|; dv = P dm /(g |r_d|) - n (r_d . dr_d)/|r_d|^3
                            let mut p = [[0.0; 3]; 3];
                            for (r, pr) in p.iter_mut().enumerate() {
                                for (c, pc) in pr.iter_mut().enumerate() {
                                    *pc = (f64::from(u8::from(r == c)) - nrm[r] * nrm[c]) / (g * ld);
                                }
                            }
                            let sy = skew(&fl.r_y);
                            let sx = skew(&fl.r_x);
                            let mut dvx = [[0.0; 3]; 3];
                            let mut dvy = [[0.0; 3]; 3];
                            for r in 0..3 {
                                for c in 0..3 {
                                    for t in 0..3 {
                                        dvx[r][c] -= p[r][t] * sy[t][c];
                                        dvy[r][c] += p[r][t] * sx[t][c];
                                    }
                                }
                            }
                            let dv_d = if row == D_X { &mut dvx } else { &mut dvy };
                            for r in 0..3 {
                                for c in 0..3 {
                                    dv_d[r][c] -= nrm[r] * rd[c] / (ld * ld * ld);
                                }
                            }
                            add_load_tangent(&mut ke, &s.d[row], mw, &dvx, &dvy, &s);
                        }
                        let last = pts.get(i + 1).is_none_or(|p| p.0 != e);
                        if last {
                            sink(e, &fe, want_tangent.then_some(&ke[..]));
                        }
                    }
                }
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Placement;

    fn mesh() -> Mesh {
        let p = Placement::new([0.2, 0.0, -0.1], [1.0, 0.2, 0.1], [0.0, 1.0, 0.3]).unwrap();
        Mesh::new(0.6, 0.4, 3, 2, p)
    }

    fn wavy(n: usize, amp: f64) -> Vec<f64> {
        (0..n).map(|i| amp * ((i as f64) * 0.91).sin()).collect()
    }

    #[test]
    fn dead_loads_do_the_work_of_the_interpolated_field() {
        // Virtual work of each dead load on a displacement field u equals
        // u . f: checked against the field evaluated directly.
        let m = mesh();
        let u = wavy(m.n_coords(), 0.01);
        let dot_u = |f: &[f64]| u.iter().zip(f).map(|(a, b)| a * b).sum::<f64>();
        let point = LoadSet::new(&m, 1.0, &[Load::Point { at: (0.37, 0.11), force: [1.0, -2.0, 0.5] }]);
        let fu = m.field(&u, 0.37, 0.11).unwrap().r;
        assert!((dot_u(&point.constant) - (fu[0] - 2.0 * fu[1] + 0.5 * fu[2])).abs() < 1e-14);
        // Gravity on a translation: total weight.
        let g = [0.0, 0.0, -9.81];
        let grav = LoadSet::new(&m, 3.0, &[Load::Gravity(g)]);
        let mut t = vec![0.0; m.n_coords()];
        for n in 0..m.n_nodes() {
            t[12 * n + 2] = 1.0;
        }
        let w: f64 = t.iter().zip(&grav.constant).map(|(a, b)| a * b).sum();
        assert!((w - 3.0 * 0.24 * -9.81).abs() < 1e-12);
        assert!((grav.gravity_potential(&t) - 3.0 * 0.24 * 9.81).abs() < 1e-12);
        // Edge force on a translation: total force = per_length * edge length.
        let edge = LoadSet::new(&m, 1.0, &[Load::EdgeForce { edge: Edge::Y1, per_length: [0.0, 0.0, 2.0] }]);
        let w: f64 = t.iter().zip(&edge.constant).map(|(a, b)| a * b).sum();
        assert!((w - 2.0 * 0.6).abs() < 1e-12);
    }

    /// `d f_ext / du` of the follower loads against central differences.
    fn check_follower_tangent(load: Load) {
        let m = mesh();
        let set = LoadSet::new(&m, 1.0, &[load]);
        let q_ref = m.reference_coordinates();
        let u = wavy(m.n_coords(), 0.02);
        let mut k = vec![0.0; m.n_coords() * m.n_coords()];
        let n = m.n_coords();
        set.follower_tangents(&m, &q_ref, &u, |e, _, ke| {
            let dofs = m.element_dofs(e);
            let ke = ke.unwrap();
            for i in 0..NE {
                for j in 0..NE {
                    k[dofs[i] * n + dofs[j]] += ke[i * NE + j];
                }
            }
        });
        let kmax = k.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(kmax > 0.0);
        let h = 1e-6;
        let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
        for j in (0..n).step_by(5) {
            let (mut up, mut um) = (u.clone(), u.clone());
            up[j] += h;
            um[j] -= h;
            set.force(&m, &q_ref, &up, &mut fp);
            set.force(&m, &q_ref, &um, &mut fm);
            for i in 0..n {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                assert!((fd - k[i * n + j]).abs() < 1e-6 * kmax, "({i},{j}): {fd} vs {}", k[i * n + j]);
            }
        }
    }

    #[test]
    fn follower_pressure_tangent_matches_finite_differences() {
        check_follower_tangent(Load::Pressure { value: 3.0, follower: true });
    }

    #[test]
    fn follower_edge_moment_tangent_matches_finite_differences() {
        for edge in [Edge::X0, Edge::X1, Edge::Y0, Edge::Y1] {
            check_follower_tangent(Load::EdgeMoment { edge, per_length: 1.7 });
        }
    }

    #[test]
    fn edge_moment_does_work_on_a_rotation_about_the_edge() {
        // A virtual rigid rotation d(theta) that turns +X towards +Z (the
        // outward tangent of edge x1 towards +n): the moment's virtual work is
        // m * (edge length) * d(theta).
        let m = Mesh::new(0.6, 0.4, 3, 2, Placement::identity());
        let set = LoadSet::new(&m, 1.0, &[Load::EdgeMoment { edge: Edge::X1, per_length: 2.0 }]);
        let q_ref = m.reference_coordinates();
        let u = vec![0.0; m.n_coords()];
        let mut f = vec![0.0; m.n_coords()];
        set.force(&m, &q_ref, &u, &mut f);
        // Virtual rotation dtheta about -Y turns +X towards +Z: delta R_X = dtheta e_z.
        let mut du = vec![0.0; m.n_coords()];
        for n in 0..m.n_nodes() {
            let (x, _) = m.node_material(n);
            du[12 * n + 2] = x; // delta R = dtheta (x e_z) (rotation about the Y axis through X = 0)
            du[12 * n + 5] = 1.0; // delta R_X = dtheta e_z
        }
        let w: f64 = du.iter().zip(&f).map(|(a, b)| a * b).sum();
        assert!((w - 2.0 * 0.4).abs() < 1e-12, "{w}");
    }
}
