//! The static and modal cases (S1 to S5, M1, M2): each solved on every mesh
//! of its sequence against the reference of the scenario.

use super::catalogue::{Case, Check};
use super::outcome::{signed_percent, MeshResult, Outcome};
use crate::benchmarks::{self, plate_frequency_hz, S4_MINUS_U, S4_W};
use crate::convergence::{s4_error, s5_errors, s5_half_moment_tip, solve_static};
use lamina::formulation::FormulationKind;
use lamina::model::Load;
use lamina::scenario::{builtin, Overrides, Scenario};
use lamina::solver::modal::{self, ModalOptions};

/// One mesh of a static or modal case: `(reference, result, error)`, the
/// error the largest relative one of the case.
fn one_mesh(check: Check, f: FormulationKind, n: usize) -> Result<(String, String, f64), String> {
    match check {
        Check::Linear(name) => {
            let mesh = if check.strip() { (n, 1) } else { (n, n) };
            let (s, d) = solve_static(name, f, mesh)?;
            let reference = benchmarks::linear_reference(name, &s).ok_or("no reference")?;
            let w = d.last().ok_or("no load step")?[2];
            Ok((format!("w = {reference:.6e} m"), format!("w = {w:.6e} m"), w / reference - 1.0))
        }
        Check::S4 => {
            let (_, d) = solve_static("s4", f, (n, 1))?;
            let last = d.last().ok_or("no load step")?;
            let reference = format!("Sze et al.; at P_max -u = {}, w = {}", S4_MINUS_U[9], S4_W[9]);
            Ok((reference, format!("at P_max -u = {:.4}, w = {:.4}", -last[0], last[2]), s4_error(&d)))
        }
        Check::S5 => {
            let (s, d) = solve_static("s5", f, (n, 1))?;
            let (e_half, gap) = s5_errors(&s, &d)?;
            let Load::EdgeMoment { per_length, .. } = s.first_plate().loads[0] else {
                return Err("S5 has an edge moment".into());
            };
            let (u, w) = s5_half_moment_tip(&s, per_length);
            let half = d[d.len() / 2 - 1];
            let reference = format!("M_max/2: -u = {u:.4}, w = {w:.4}; M_max: tip at the clamp");
            let result =
                format!("M_max/2: -u = {:.4}, w = {:.4}; M_max: tip {:.4} L from the clamp", -half[0], half[2], gap);
            Ok((reference, result, e_half.max(gap)))
        }
        Check::Modal(name) => {
            let lambda = if name == "m1" { &benchmarks::M1_LAMBDA } else { &benchmarks::M2_LAMBDA };
            let o = Overrides {
                formulation: Some(f.name().into()),
                elements: Some((n as i64, n as i64)),
                ..Default::default()
            };
            let src = builtin(name).ok_or("not built in")?;
            let s = Scenario::parse_with(src, name, &o).map_err(|e| e.to_string())?;
            let model = s.build_model();
            let u = vec![0.0; model.n_coords()];
            let sol = modal::solve(&model, &u, 0.0, &ModalOptions { modes: lambda.len(), ..Default::default() })
                .map_err(|e| e.to_string())?;
            if sol.frequencies_hz.len() < lambda.len() {
                return Err(format!("{} modes found", sol.frequencies_hz.len()));
            }
            let computed: Vec<f64> = lambda
                .iter()
                .zip(&sol.frequencies_hz)
                .map(|(l, f)| l * f / plate_frequency_hz(*l, s.first_plate().size.0, &s.first_plate().material))
                .collect();
            let worst =
                lambda.iter().zip(&computed).map(|(l, c)| c / l - 1.0).fold(
                    0.0,
                    |m: f64, e| {
                        if e.abs() > m.abs() {
                            e
                        } else {
                            m
                        }
                    },
                );
            let list = |v: &[f64]| v.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", ");
            Ok((list(lambda), list(&computed), worst))
        }
        _ => Err("not a mesh-sequence case".into()),
    }
}

/// A static or modal case on its mesh sequence.
pub(super) fn sequence_case(case: Case) -> Outcome {
    let mut reference = String::new();
    let mut sequence = Vec::new();
    for &n in &case.meshes {
        let r = one_mesh(case.check, case.formulation, n);
        sequence.push(match r {
            Ok((reference_n, result, error)) => {
                reference = reference_n;
                MeshResult { elements: n, result, error, failure: None }
            }
            Err(e) => MeshResult { elements: n, result: "failed".into(), error: f64::NAN, failure: Some(e) },
        });
    }
    let checked: Vec<&MeshResult> = sequence.iter().filter(|m| m.elements >= case.checked_mesh).collect();
    let pass = !checked.is_empty() && checked.iter().all(|m| case.tolerance.admits(m.error));
    let mut within_from = None;
    for m in sequence.iter().rev() {
        if !case.tolerance.admits(m.error) {
            break;
        }
        within_from = Some(m.elements);
    }
    let at = sequence.iter().find(|m| m.elements == case.checked_mesh);
    let failure =
        sequence.iter().find_map(|m| m.failure.as_ref().map(|f| format!("{}: {f}", case.mesh_name(m.elements))));
    Outcome {
        reference,
        result: at.map_or_else(|| "not run".to_string(), |m| m.result.clone()),
        error: at.map_or_else(|| "-".to_string(), |m| signed_percent(m.error)),
        within_from,
        pass,
        failure,
        sequence,
        case,
    }
}
