//! Mesh convergence of the large-rotation benchmarks S4 and S5 for every
//! formulation: the error against the reference as the strip is refined.
//! `lamina convergence` prints the table; `docs/CONVERGENCE.md` is its
//! output.

use crate::benchmarks::{s5_tip, S4_MINUS_U, S4_W};
use lamina::formulation::FormulationKind;
use lamina::model::Load;
use lamina::run::read_sensors;
use lamina::scenario::{builtin, Analysis, Overrides, Scenario};
use lamina::solver::statics::{solve, StaticOptions};

/// One mesh of one case with one formulation.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// `"S4"` or `"S5"`.
    pub case: &'static str,
    /// The formulation.
    pub formulation: FormulationKind,
    /// Elements along the strip.
    pub elements: usize,
    /// The errors reported for the case (see [`columns`]), as fractions.
    pub errors: Vec<f64>,
}

/// Column headings of the errors of `case`.
pub fn columns(case: &str) -> &'static [&'static str] {
    match case {
        "S4" => &["max error over the ten load levels (-u and w) vs Sze et al."],
        _ => &["M = M_max/2: max error of -u, w vs exact", "M = M_max: tip distance from the clamp / L"],
    }
}

/// Solve built-in static scenario `name` with `formulation` on `nx x ny`
/// elements; returns the scenario and the first sensor's displacement at
/// every load step. The solving code of both studies (`lamina convergence`,
/// `lamina validate`).
pub fn solve_static(
    name: &str,
    formulation: FormulationKind,
    (nx, ny): (usize, usize),
) -> Result<(Scenario, Vec<[f64; 3]>), String> {
    let overrides = Overrides {
        formulation: Some(formulation.name().to_string()),
        elements: Some((nx as i64, ny as i64)),
        ..Default::default()
    };
    let src = builtin(name).ok_or_else(|| format!("{name} is not a built-in scenario"))?;
    let s = Scenario::parse_with(src, name, &overrides).map_err(|e| e.to_string())?;
    let Analysis::Static { load_steps } = s.analysis else { return Err(format!("{name} is not static")) };
    let model = s.build_model();
    let sol = solve(&model, &StaticOptions { load_steps, ..Default::default() }).map_err(|e| e.to_string())?;
    let d = sol
        .steps
        .iter()
        .map(|st| {
            read_sensors(&model, &s.sensors, &st.u, &[])
                .into_values()
                .next()
                .map(|v| v.displacement)
                .unwrap_or([f64::NAN; 3])
        })
        .collect();
    Ok((s, d))
}

/// S4: the largest relative error of the tip `-u` and `w` over the ten load
/// levels, from the tip displacement `d` at every load step.
pub fn s4_error(d: &[[f64; 3]]) -> f64 {
    if d.len() != S4_MINUS_U.len() {
        return f64::NAN;
    }
    d.iter()
        .zip(S4_MINUS_U.iter().zip(&S4_W))
        .map(|(dk, (u, w))| ((-dk[0] / u - 1.0).abs()).max((dk[2] / w - 1.0).abs()))
        .fold(0.0, f64::max)
}

/// S5, from the tip displacement `d` at every load step of scenario `s`:
/// the relative error at half the moment (the larger of `-u` and `w`
/// against the exact tip) and the distance of the tip from the clamp at the
/// full moment relative to `L`.
pub fn s5_errors(s: &Scenario, d: &[[f64; 3]]) -> Result<(f64, f64), String> {
    let (l, _) = s.first_plate().size;
    let Load::EdgeMoment { per_length, .. } = s.first_plate().loads[0] else {
        return Err("S5 has an edge moment".into());
    };
    if d.len() < 2 || d.len() % 2 != 0 {
        return Err(format!("S5 needs an even number of load steps, not {}", d.len()));
    }
    let half = d[d.len() / 2 - 1];
    let (u_ex, w_ex) = s5_half_moment_tip(s, per_length);
    let e_half = ((-half[0] / u_ex - 1.0).abs()).max((half[2] / w_ex - 1.0).abs());
    let full = d[d.len() - 1];
    let gap = ((l + full[0]).powi(2) + full[2].powi(2)).sqrt() / l;
    Ok((e_half, gap))
}

/// S5: the exact tip `(-u, w)` of scenario `s` at half of its end moment
/// `per_length` [N m / m].
pub fn s5_half_moment_tip(s: &Scenario, per_length: f64) -> (f64, f64) {
    let (l, b) = s.first_plate().size;
    let ei = s.first_plate().material.youngs_modulus * b * s.first_plate().material.thickness.powi(3) / 12.0;
    s5_tip(0.5 * per_length * b, l, ei)
}

/// S4 on `n` elements: the largest relative error of `-u` and `w` over the
/// ten load levels.
pub fn s4(formulation: FormulationKind, n: usize) -> Result<Row, String> {
    let (_, d) = solve_static("s4", formulation, (n, 1))?;
    Ok(Row { case: "S4", formulation, elements: n, errors: vec![s4_error(&d)] })
}

/// S5 on `n` elements: the error at half the moment, and the closure gap
/// of the full circle relative to `L`.
pub fn s5(formulation: FormulationKind, n: usize) -> Result<Row, String> {
    let (s, d) = solve_static("s5", formulation, (n, 1))?;
    let (e_half, gap) = s5_errors(&s, &d)?;
    Ok(Row { case: "S5", formulation, elements: n, errors: vec![e_half, gap] })
}

/// Meshes of the study.
pub const S4_MESHES: [usize; 4] = [8, 16, 32, 64];
/// Meshes of the study.
pub const S5_MESHES: [usize; 5] = [8, 16, 32, 64, 128];

/// Every row of the study.
pub fn study() -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    for f in FormulationKind::ALL {
        for n in S4_MESHES {
            rows.push(s4(f, n)?);
        }
    }
    for f in FormulationKind::ALL {
        for n in S5_MESHES {
            rows.push(s5(f, n)?);
        }
    }
    Ok(rows)
}

/// The study as a Markdown page: notes, then one table per case.
pub fn markdown(rows: &[Row]) -> String {
    let mut out = String::from(
        "# Mesh convergence of the large-rotation benchmarks\n\n\
         Generated by `lamina convergence --out docs/CONVERGENCE.md` (BENCHMARKS.md S4, S5; static,\n\
         Newton with the load steps of `examples/s4.toml` and `examples/s5.toml`; n x 1 elements along\n\
         the strip). Errors are relative to the reference.\n\n\
         - S4 compares with the S4R shell solution tabulated by Sze, Liu & Lo (2004) to three decimals.\n\
         \x20 The largest error of a converged run sits at the smallest load level, where -u = 0.103 is\n\
         \x20 given to three figures: converged runs give -u = 0.1035 there, and the floor of about\n\
         \x20 0.5 % in the table is that of the reference, not of the element.\n\
         - S5 compares with the inextensible elastica. Each strain model couples stretching with bending\n\
         \x20 at order (kappa h)^2, so each converges to its own small offset from it.\n\n",
    );
    for case in ["S4", "S5"] {
        let cols = columns(case);
        out += &format!(
            "### {case}\n\n| formulation | elements | {} |\n|---|---:|{}\n",
            cols.join(" | "),
            "---:|".repeat(cols.len())
        );
        for r in rows.iter().filter(|r| r.case == case) {
            let errs: Vec<String> = r.errors.iter().map(|e| format!("{:.3} %", 100.0 * e)).collect();
            out += &format!("| {} | {} x 1 | {} |\n", r.formulation.name(), r.elements, errs.join(" | "));
        }
        out += "\n";
    }
    out +=
        "### Coarsest mesh within 1 % (that mesh and every finer one)\n\n| formulation | S4 | S5 |\n|---|---:|---:|\n";
    for f in FormulationKind::ALL {
        let cell = |case: &str| match coarsest_within(rows, case, f, 0.01) {
            Some(n) => format!("{n} x 1"),
            None => "not reached".to_string(),
        };
        out += &format!("| {} | {} | {} |\n", f.name(), cell("S4"), cell("S5"));
    }
    out
}

/// The coarsest mesh from which on every error of `case` with `f` stays
/// below `tol`.
pub fn coarsest_within(rows: &[Row], case: &str, f: FormulationKind, tol: f64) -> Option<usize> {
    let mut sel: Vec<&Row> = rows.iter().filter(|r| r.case == case && r.formulation == f).collect();
    sel.sort_by_key(|r| r.elements);
    let mut best = None;
    for r in sel.iter().rev() {
        if r.errors.iter().all(|e| *e < tol) {
            best = Some(r.elements);
        } else {
            break;
        }
    }
    best
}
