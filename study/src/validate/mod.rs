//! `lamina validate`: every reference problem of BENCHMARKS.md with every
//! formulation — the static and modal ones on a mesh-convergence sequence,
//! the dynamic ones (B1, B2) through their energy and convergence checks —
//! against the reference values of [`crate::benchmarks`], with the
//! tolerances that the tests assert. `docs/VALIDATION.md` and its
//! convergence plots are the output of the full run; `--quick` is the
//! subset that CI runs (each case on its checked mesh only, no mesh study
//! of B1, of B2 only the energy balance).
//!
//! A case is one reference problem with one formulation: a sequence of
//! meshes, the mesh at which the tolerance is checked, and the tolerance. A
//! mesh-sequence case passes if the error is within the tolerance on the
//! checked mesh and on every finer mesh of its sequence. A case whose solver
//! fails is reported as failing, with the solver's message.
//!
//! The parts: the catalogue of cases (`catalogue`), how they come out
//! (`outcome`), the static and modal cases on their mesh sequences
//! (`sequence`), the dynamic runs of B1 and B2 and their checks
//! (`dynamic`), the multibody problems (`multibody`) and the report with
//! its plots (`report`); [`run`] evaluates every case.

mod catalogue;
mod dynamic;
mod multibody;
mod outcome;
mod report;
mod sequence;

pub use catalogue::{
    cases, Case, Check, Source, Tolerance, B1_MESHES, B1_T_END, B2_T_END, DYNAMIC_MESH, EVERY, TIME_ORDER_MESH,
    TIME_ORDER_T_END,
};
pub use outcome::{MeshResult, Outcome, Report};
pub use report::{markdown, plot_file, write, write_plots};

use dynamic::{alpha_energy_order, energy_balance, energy_order, mesh_convergence, time_order, DynamicRuns};
use multibody::multibody;
use sequence::sequence_case;

/// Run [`cases`]`(quick)`, calling `progress` after each case.
pub fn run(quick: bool, progress: &mut dyn FnMut(&Outcome)) -> Report {
    let mut runs = DynamicRuns::default();
    let outcomes = cases(quick)
        .into_iter()
        .map(|c| {
            let o = evaluate(c, &mut runs);
            progress(&o);
            o
        })
        .collect();
    Report { quick, outcomes }
}

/// Run one case (dynamic runs shared between cases come from `runs`).
fn evaluate(case: Case, runs: &mut DynamicRuns) -> Outcome {
    if case.check.has_sequence() {
        return sequence_case(case);
    }
    let r = match case.check {
        Check::EnergyBalance(name) => energy_balance(name, case.formulation, runs),
        Check::EnergyOrder(name) => energy_order(name, case.formulation, runs),
        Check::TimeOrder(name) => time_order(name, case.formulation, runs),
        Check::AlphaEnergyOrder => alpha_energy_order(case.formulation, runs),
        Check::MeshConvergence(name) => mesh_convergence(name, case.formulation, runs),
        Check::Multibody(name) => multibody(name),
        _ => unreachable!("mesh-sequence cases are handled above"),
    };
    match r {
        Ok(d) => {
            let pass = !d.values.is_empty() && d.values.iter().all(|v| case.tolerance.admits(*v));
            Outcome {
                reference: case.check.dynamic_reference().to_string(),
                result: d.result,
                error: d.error,
                sequence: d.sequence,
                within_from: None,
                pass,
                failure: None,
                case,
            }
        }
        Err(e) => Outcome {
            reference: case.check.dynamic_reference().to_string(),
            result: "failed".into(),
            error: "-".into(),
            sequence: Vec::new(),
            within_from: None,
            pass: false,
            failure: Some(e),
            case,
        },
    }
}
