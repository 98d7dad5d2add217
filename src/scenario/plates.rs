//! The plates of a scenario: `[plate]` or `[[plate]]`, `[material]` and
//! `[model]`, checked into [`PlateDef`]s.

use super::checker::{over, overridden, Checker, ScenarioError};
use super::schema::{self, FileSpec, SupportSpec};
use crate::formulation::{Continuum, FormulationKind, Material};
use crate::mesh::{Mesh, Placement};
use crate::model::{Load, Support};
use std::ops::Range;
use toml::Spanned;

/// One plate of a scenario, checked (MULTIBODY.md `[[plate]]`).
#[derive(Clone, Debug, PartialEq)]
pub struct PlateDef {
    /// Its name (`"plate"` unless the file names it).
    pub name: String,
    /// Material size `(Lx, Ly)` \[m\].
    pub size: (f64, f64),
    /// Elements `(nx, ny)`.
    pub elements: (usize, usize),
    /// Reference placement.
    pub placement: Placement,
    /// Material and thickness.
    pub material: Material,
    /// Elastic model.
    pub formulation: FormulationKind,
    /// Its supports.
    pub supports: Vec<Support>,
    /// Its loads (gravity included).
    pub loads: Vec<Load>,
}

impl PlateDef {
    /// Its mesh.
    pub fn mesh(&self) -> Mesh {
        Mesh::new(self.size.0, self.size.1, self.elements.0, self.elements.1, self.placement)
    }
}

/// The model's plates for `defs`, each with its formulation (continuum
/// with `quadrature` Gauss points per direction where that applies).
pub fn model_plates(defs: &[PlateDef], quadrature: usize) -> Vec<crate::model::Plate> {
    defs.iter()
        .map(|d| {
            let mesh = d.mesh();
            let axes = (d.placement.e1, d.placement.e2);
            let formulation = d.formulation.build(mesh.element(), &d.material, quadrature, axes);
            crate::model::Plate::new(&d.name, mesh, d.material, formulation, d.supports.clone(), &d.loads)
        })
        .collect()
}

/// Largest element count accepted per direction (a mesh beyond this is
/// almost certainly a typo, and would not fit in memory anyway).
pub const MAX_ELEMENTS_PER_SIDE: i64 = 2000;

/// Largest number of elements accepted (the tangent's assembly maps take
/// about 9 kB per element).
pub const MAX_ELEMENTS: i64 = 40_000;

/// The stand-in plate of a file of bodies alone (MULTIBODY.md): no plate
/// takes part, but the model still holds one, 1 x 1 and clamped on two
/// edges, which has no free coordinate and writes no plate output. Tables
/// that would need a real plate are errors.
pub(super) fn stand_in(ck: &Checker, spec: &mut FileSpec) -> Result<(), ScenarioError> {
    if spec.body.is_empty() {
        return Err(ck.err(Some(0..0), "plate", "missing field `plate`"));
    }
    let table = spec
        .support
        .first()
        .map(|s| ("support[0]".to_string(), s.kind.span()))
        .or_else(|| {
            let i = spec.sensor.iter().position(|s| s.body.is_none())?;
            Some((format!("sensor[{i}]"), spec.sensor[i].name.span()))
        })
        .or_else(|| {
            spec.load
                .iter()
                .position(|l| !matches!(l.kind.get_ref().as_str(), "gravity" | "body-force"))
                .map(|i| (format!("load[{i}]"), spec.load[i].kind.span()))
        });
    if let Some((key, span)) = table {
        return Err(ck.err(
            Some(span),
            &key,
            "this file has no [plate]: only gravity and body-force loads, and sensors on bodies, apply",
        ));
    }
    if let Some(m) = &spec.material {
        return Err(ck.err(
            Some(m.density.span()),
            "material",
            "this file has no [plate]: [material] has nothing to apply to",
        ));
    }
    spec.plate = Some(schema::Plates::One(Box::new(schema::PlateSpec {
        name: None,
        material: None,
        formulation: None,
        size: over([1.0, 1.0]),
        thickness: over(0.01),
        elements: over([1, 1]),
        origin: None,
        x_axis: None,
        y_axis: None,
    })));
    spec.material = Some(schema::MaterialSpec {
        youngs_modulus: over(1.0e9),
        poisson_ratio: over(0.3),
        density: over(1000.0),
        damping_mass: None,
        damping_stiffness: None,
    });
    for edge in ["x0", "x1"] {
        spec.support.push(SupportSpec {
            plate: None,
            kind: over("clamped".to_string()),
            edge: Some(over(edge.to_string())),
            point: None,
            slots: None,
            components: None,
            offsets: None,
        });
    }
    Ok(())
}

/// `[material]`'s damping `(damping_mass, damping_stiffness)`, the same for
/// all `count` plates (0 without a `[material]`).
pub(super) fn damping(ck: &Checker, spec: &FileSpec, count: usize) -> Result<(f64, f64), ScenarioError> {
    let (damping_mass, damping_stiffness) = match &spec.material {
        None => (0.0, 0.0),
        Some(m) => (
            ck.non_negative(&m.damping_mass, "material.damping_mass", "1/s")?,
            ck.non_negative(&m.damping_stiffness, "material.damping_stiffness", "s")?,
        ),
    };
    if count > 1 && damping_mass > 0.0 {
        let span = spec.material.as_ref().and_then(|m| m.damping_mass.as_ref()).map(|d| d.span());
        return Err(ck.err(
            span,
            "material.damping_mass",
            "mass-proportional damping takes one plate (it spares the rigid motion of a single plate); \
             with several plates use damping_stiffness",
        ));
    }
    Ok((damping_mass, damping_stiffness))
}

/// `model.quadrature`: Gauss points per direction of the continuum
/// formulation.
pub(super) fn quadrature(ck: &Checker, spec: &FileSpec) -> Result<usize, ScenarioError> {
    match spec.model.as_ref().and_then(|m| m.quadrature.as_ref()) {
        None => Ok(Continuum::DEFAULT_ORDER),
        Some(q) => {
            let n = *q.get_ref();
            if !(4..=10).contains(&n) {
                return Err(ck.err(
                    Some(q.span()),
                    "model.quadrature",
                    format!(
                        "must be a whole number from 4 to 10 (fewer points under-integrate the stiffness), got {n}"
                    ),
                ));
            }
            Ok(n as usize)
        }
    }
}

/// Every plate table of the file (`tables`, keyed), checked in order with
/// the file's `[material]` (`shared`) and `[model]` formulation as
/// defaults.
pub(super) fn plate_defs(
    ck: &Checker,
    spec: &FileSpec,
    tables: &[(String, &schema::PlateSpec)],
    shared: Option<Material>,
) -> Result<Vec<PlateDef>, ScenarioError> {
    let model_formulation = spec.model.as_ref().and_then(|m| m.formulation.as_ref());
    let mut plates: Vec<PlateDef> = Vec::new();
    for (key, p) in tables {
        plates.push(plate_def(ck, key, p, shared, model_formulation, tables.len(), &plates)?);
    }
    Ok(plates)
}

/// One `[plate]` or `[[plate]]` table `p` (key `key`), checked, with the
/// file's `[material]` (`shared`) and `[model]` formulation as defaults;
/// `count` plates in all, `earlier` those before it. No supports or loads
/// yet.
fn plate_def(
    ck: &Checker,
    key: &str,
    p: &schema::PlateSpec,
    shared: Option<Material>,
    model_formulation: Option<&Spanned<String>>,
    count: usize,
    earlier: &[PlateDef],
) -> Result<PlateDef, ScenarioError> {
    let k = |n: &str| format!("{key}.{n}");
    let name = match &p.name {
        Some(n) => {
            let name = ck.column_name(n, key, "plate", |x| earlier.iter().any(|o| o.name == x))?;
            if name == "bodies" {
                return Err(ck.err(
                    Some(n.span()),
                    &k("name"),
                    "\"bodies\" names the bodies' VTK files (bodies.pvd): choose another plate name",
                ));
            }
            name
        }
        None if count == 1 => "plate".to_string(),
        None => {
            return Err(ck.err(
                Some(p.size.span()),
                key,
                format!(
                    "this file has {count} plates: give each a name = \"...\" (supports, loads and joints name them)"
                ),
            ))
        }
    };
    let [lx, ly] = ck.finite(&p.size, &k("size"))?;
    if lx <= 0.0 || ly <= 0.0 {
        return Err(ck.err(
            Some(p.size.span()),
            &k("size"),
            format!("both sides must be positive [m], got [{lx}, {ly}]"),
        ));
    }
    let thickness = ck.positive(&p.thickness, &k("thickness"), "m")?;
    let [nx, ny] = *p.elements.get_ref();
    for n in [nx, ny] {
        if !(1..=MAX_ELEMENTS_PER_SIDE).contains(&n) {
            return Err(ck.err(
                Some(p.elements.span()),
                &k("elements"),
                format!("element counts must be whole numbers from 1 to {MAX_ELEMENTS_PER_SIDE}, got [{nx}, {ny}]"),
            ));
        }
    }
    let total = nx * ny + earlier.iter().map(|o| (o.elements.0 * o.elements.1) as i64).sum::<i64>();
    if total > MAX_ELEMENTS {
        return Err(ck.err(
            Some(p.elements.span()),
            &k("elements"),
            format!(
                "{nx} x {ny} = {} elements{} is more than this version handles ({MAX_ELEMENTS}, e.g. 200 x 200)",
                nx * ny,
                if earlier.is_empty() { String::new() } else { format!(" ({total} with the plates before)") }
            ),
        ));
    }
    let origin = p.origin.as_ref().map(|v| ck.finite(v, &k("origin"))).transpose()?.unwrap_or([0.0; 3]);
    let x_axis = p.x_axis.as_ref().map(|v| ck.finite(v, &k("x_axis"))).transpose()?.unwrap_or([1.0, 0.0, 0.0]);
    let y_axis = p.y_axis.as_ref().map(|v| ck.finite(v, &k("y_axis"))).transpose()?.unwrap_or([0.0, 1.0, 0.0]);
    let placement = Placement::new(origin, x_axis, y_axis).ok_or_else(|| {
        let span = p.y_axis.as_ref().or(p.x_axis.as_ref()).map(|s| s.span());
        ck.err(span, &k("y_axis"), "x_axis and y_axis must be non-zero and not parallel")
    })?;
    let material = match (&p.material, shared) {
        (Some(m), _) => {
            let damping = m.damping_mass.as_ref().or(m.damping_stiffness.as_ref());
            if let Some(d) = damping {
                return Err(ck.err(
                    Some(d.span()),
                    &k("material"),
                    "damping is set once for all plates, in [material]",
                ));
            }
            material(ck, m, &k("material"))?
        }
        (None, Some(m)) => m,
        (None, None) if count == 1 => return Err(ck.err(Some(0..0), "material", "missing field `material`")),
        (None, None) => {
            return Err(ck.err(
                Some(p.size.span()),
                &k("material"),
                "needs material = { youngs_modulus, poisson_ratio, density } or a [material] table",
            ))
        }
    };
    let material = Material { thickness, ..material };
    let (formulation, fkey) = match (&p.formulation, model_formulation) {
        (Some(f), _) => (Some(f), k("formulation")),
        (None, f) => (f, "model.formulation".to_string()),
    };
    let expected = format!("one of {}", FormulationKind::NAMES.join(", "));
    let formulation =
        ck.choice(formulation, &fkey, ("formulation", &expected), FormulationKind::Continuum, FormulationKind::parse)?;
    Ok(PlateDef {
        name,
        size: (lx, ly),
        elements: (nx as usize, ny as usize),
        placement,
        material,
        formulation,
        supports: Vec::new(),
        loads: Vec::new(),
    })
}

/// `[material]` or a plate's `material = { ... }` (key `key`): the elastic
/// constants and density, checked (the thickness, 0 here, is the plate's).
pub(super) fn material(ck: &Checker, m: &schema::MaterialSpec, key: &str) -> Result<Material, ScenarioError> {
    let youngs_modulus = ck.positive(&m.youngs_modulus, &format!("{key}.youngs_modulus"), "Pa")?;
    let nu = *m.poisson_ratio.get_ref();
    if !(nu > -1.0 && nu < 0.5) {
        return Err(ck.err(
            Some(m.poisson_ratio.span()),
            &format!("{key}.poisson_ratio"),
            format!("must lie in (-1, 0.5) for an isotropic solid, got {nu}"),
        ));
    }
    let density = ck.positive(&m.density, &format!("{key}.density"), "kg/m^3")?;
    Ok(Material { youngs_modulus, poisson_ratio: nu, density, thickness: 0.0 })
}

/// The plates' checks across tables: each plate thin, and `quadrature` not
/// where the file itself names local-cauchy.
pub(super) fn consistency(
    ck: &Checker,
    spec: &FileSpec,
    tables: &[(String, &schema::PlateSpec)],
    plates: &[PlateDef],
) -> Result<(), ScenarioError> {
    // A thin plate: thicker than it is wide is a unit slip (mm for m).
    for ((key, table), p) in tables.iter().zip(plates) {
        let (h, (lx, ly)) = (p.material.thickness, p.size);
        if h >= lx.min(ly) {
            return Err(ck.err(
                Some(table.thickness.span()),
                &format!("{key}.thickness"),
                format!("{h} m is not thin: it must be smaller than both sides of the plate ({lx} x {ly} m)"),
            ));
        }
    }
    // `quadrature` where the file itself names local-cauchy, which has no
    // Gauss points (a formulation switched on the command line keeps it).
    if let Some(m) = &spec.model {
        let named = m.formulation.as_ref().is_some_and(|f| !overridden(f.span().start));
        let gauss = plates.iter().any(|p| p.formulation != FormulationKind::LocalCauchy);
        if let (Some(q), false, true) = (&m.quadrature, gauss, named) {
            return Err(ck.err(
                Some(q.span()),
                "model.quadrature",
                "applies to the continuum and local-von-karman formulations, not to local-cauchy",
            ));
        }
    }
    Ok(())
}

/// The plate a table names with `plate = NAME` (`name`; `key` the table,
/// `span` where to point if it is left out): by index among `names`. With
/// one plate the key may be left out.
pub(super) fn which_plate(
    ck: &Checker,
    name: &Option<Spanned<String>>,
    key: &str,
    names: &[&str],
    span: Range<usize>,
) -> Result<usize, ScenarioError> {
    match name {
        Some(n) => names.iter().position(|p| *p == n.get_ref()).ok_or_else(|| {
            let list = names.iter().map(|p| format!("\"{p}\"")).collect::<Vec<_>>().join(", ");
            let has = if names.len() == 1 { format!("one plate, named {list}") } else { format!("the plates {list}") };
            ck.err(
                Some(n.span()),
                &format!("{key}.plate"),
                format!("unknown plate '{}'; this file has {has}", n.get_ref()),
            )
        }),
        None if names.len() == 1 => Ok(0),
        None => Err(ck.err(
            Some(span),
            key,
            format!("this file has {} plates ({}): name this one's with plate = NAME", names.len(), names.join(", ")),
        )),
    }
}

/// The message for a material point `(x, y)` off an `lx` x `ly` plate.
pub(super) fn off_plate(x: f64, y: f64, lx: f64, ly: f64) -> String {
    format!("material point ({x}, {y}) is off the plate [0, {lx}] x [0, {ly}]")
}
