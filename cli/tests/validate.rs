//! `lamina validate`: the `--quick` subset (what CI runs) passes in full
//! and its report has one row per case; the quick cases are cases of the
//! full study; the report links the convergence plots it writes.

use lamina::formulation::FormulationKind;
use lamina_study::validate::{self, Check, MeshResult, Outcome, Report};

/// The rows of the cases table of a report: the lines `| N | ...`.
fn case_rows(md: &str) -> Vec<&str> {
    md.lines().filter(|l| l.strip_prefix("| ").is_some_and(|r| r.starts_with(|c: char| c.is_ascii_digit()))).collect()
}

#[test]
fn lamina_validate_quick_passes_every_case_with_one_row_each() {
    let dir = std::env::temp_dir().join(format!("lamina-validate-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("VALIDATION.md");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_lamina"))
        .args(["validate", "--quick", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    println!("{stdout}");
    assert!(run.status.success(), "{stdout}\n{stderr}");
    let md = std::fs::read_to_string(&out).unwrap();
    let cases = validate::cases(true);
    let rows = case_rows(&md);
    assert_eq!(rows.len(), cases.len(), "one row per case:\n{md}");
    for (k, (row, case)) in rows.iter().zip(&cases).enumerate() {
        assert!(row.starts_with(&format!("| {} | {} | {} |", k + 1, case.check.problem(), case.formulation.name())));
        assert!(row.ends_with("| pass |"), "{row}");
    }
    assert!(md.contains(&format!("**{} of {} cases pass, 0 fail.**", cases.len(), cases.len())), "{md}");
    assert!(md.contains("lamina validate --quick"));
    // Every problem of BENCHMARKS.md is in the quick subset, with every
    // formulation.
    for p in ["S1", "S1p", "S2", "S3", "S4", "S5", "M1", "M2", "B1", "B2"] {
        for f in FormulationKind::ALL {
            assert!(cases.iter().any(|c| c.check.problem() == p && c.formulation == f), "{p} {f:?}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_quick_cases_are_cases_of_the_full_study_on_their_checked_mesh() {
    let full = validate::cases(false);
    let quick = validate::cases(true);
    assert!(quick.len() < full.len());
    for q in &quick {
        let f = full
            .iter()
            .find(|f| f.check == q.check && f.formulation == q.formulation)
            .unwrap_or_else(|| panic!("{q:?} is not in the full study"));
        assert_eq!((f.checked_mesh, f.tolerance, f.source), (q.checked_mesh, q.tolerance, q.source));
        assert!(q.meshes.iter().all(|n| f.meshes.contains(n)) && q.meshes.contains(&q.checked_mesh));
    }
    // The full study runs every reference problem, B2 included, with every
    // formulation; the mesh sequences refine.
    for p in ["S1", "S1p", "S2", "S3", "S4", "S5", "M1", "M2", "B1", "B2"] {
        assert_eq!(full.iter().filter(|c| c.check.problem() == p).count() % 3, 0, "{p}");
        assert!(full.iter().any(|c| c.check.problem() == p), "{p}");
    }
    for c in &full {
        assert!(c.meshes.windows(2).all(|w| w[0] < w[1]) && c.meshes.contains(&c.checked_mesh), "{c:?}");
    }
}

#[test]
fn a_report_links_its_plots_and_shows_a_failing_case_as_failing() {
    // A made-up report of one S1 case per formulation, one of them failing.
    let mut outcomes = Vec::new();
    for (k, f) in FormulationKind::ALL.into_iter().enumerate() {
        let case =
            validate::cases(false).into_iter().find(|c| c.check == Check::Linear("s1") && c.formulation == f).unwrap();
        let sequence: Vec<MeshResult> = case
            .meshes
            .iter()
            .map(|&n| MeshResult {
                elements: n,
                result: String::new(),
                error: (1 + k) as f64 * 0.1 / (n * n) as f64,
                failure: None,
            })
            .collect();
        let pass = k != 2;
        outcomes.push(Outcome {
            reference: "w = 1 m".into(),
            result: "w = 1 m".into(),
            error: "0".into(),
            sequence,
            within_from: pass.then_some(case.checked_mesh),
            pass,
            failure: None,
            case,
        });
    }
    let report = Report { quick: false, outcomes };
    let dir = std::env::temp_dir().join(format!("lamina-validate-plots-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("docs/VALIDATION.md");
    validate::write(&report, &out, &dir.join("docs/validation")).unwrap();
    let md = std::fs::read_to_string(&out).unwrap();
    assert!(md.contains("![S1: convergence](validation/s1.png)"), "{md}");
    let png = std::fs::read(dir.join("docs/validation/s1.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
    let rows = case_rows(&md);
    assert_eq!(rows.len(), 3);
    assert!(rows[2].ends_with("| **fail** |") && rows[0].ends_with("| pass |"));
    assert!(
        md.contains("**2 of 3 cases pass, 1 fail.**") && md.contains("## Failing cases\n\n- #3 S1 local-von-karman")
    );
    std::fs::remove_dir_all(&dir).ok();
}
