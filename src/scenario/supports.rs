//! Supports (`[[support]]`) and plate loads (`[[load]]`), each on the
//! plate it names.

use super::checker::{Checker, ScenarioError};
use super::plates::{off_plate, which_plate, PlateDef};
use super::schema::{FileSpec, LoadSpec, SupportSpec};
use crate::mesh::Mesh;
use crate::model::{Load, Slot, Support};
use std::ops::Range;
use toml::Spanned;

/// Every `[[support]]` and plate load of the file onto the plate it names
/// (gravity onto every plate), checked on that plate's mesh: the index of
/// each support's plate, and the sum of the gravity loads [m/s^2].
pub(super) fn place(
    ck: &Checker,
    spec: &FileSpec,
    plates: &mut [PlateDef],
    meshes: &[Mesh],
) -> Result<(Vec<usize>, crate::math::Vec3), ScenarioError> {
    let owned: Vec<String> = plates.iter().map(|p| p.name.clone()).collect();
    let names: Vec<&str> = owned.iter().map(String::as_str).collect();
    let mut owners = Vec::new();
    for (i, sp) in spec.support.iter().enumerate() {
        let p = which_plate(ck, &sp.plate, &format!("support[{i}]"), &names, sp.kind.span())?;
        plates[p].supports.push(support(ck, &meshes[p], i, sp)?);
        owners.push(p);
    }
    let mut gravity = [0.0; 3];
    for (i, l) in spec.load.iter().enumerate().filter(|(_, l)| l.kind.get_ref() != "body-force") {
        let key = format!("load[{i}]");
        if l.kind.get_ref() == "gravity" {
            let load = load(ck, &meshes[0], i, l)?;
            if let Load::Gravity(g) = load {
                gravity = crate::math::add(&gravity, &g);
            }
            for p in plates.iter_mut() {
                p.loads.push(load.clone());
            }
            continue;
        }
        let p = which_plate(ck, &l.plate, &key, &names, l.kind.span())?;
        let load = load(ck, &meshes[p], i, l)?;
        plates[p].loads.push(load);
    }
    Ok((owners, gravity))
}

/// A `[[support]]` (the `i`-th) on the plate of `mesh`.
fn support(ck: &Checker, mesh: &Mesh, i: usize, s: &SupportSpec) -> Result<Support, ScenarioError> {
    let key = format!("support[{i}]");
    let kind = s.kind.get_ref().as_str();
    let table = Some(s.kind.span());
    let sp = |v: &Option<Spanned<Vec<String>>>| v.as_ref().map(|x| x.span());
    let edge_span = s.edge.as_ref().map(|e| e.span());
    let point_span = s.point.as_ref().map(|e| e.span());
    let extras =
        [("slots", sp(&s.slots)), ("components", sp(&s.components)), ("offsets", s.offsets.as_ref().map(|o| o.span()))];
    match kind {
        "hinged" | "clamped" => {
            ck.forbid(&[("point", point_span)], &key, kind)?;
            ck.forbid(&extras, &key, kind)?;
            let edge = ck.edge(ck.require(&s.edge, table, &format!("{key}.edge"), kind)?, &format!("{key}.edge"))?;
            Ok(if kind == "hinged" { Support::Hinged(edge) } else { Support::Clamped(edge) })
        }
        "pinned" | "fixed" => {
            ck.forbid(&[("edge", edge_span)], &key, kind)?;
            ck.forbid(&extras, &key, kind)?;
            let node = node_at(
                ck,
                mesh,
                ck.require(&s.point, table, &format!("{key}.point"), kind)?,
                &format!("{key}.point"),
            )?;
            Ok(if kind == "pinned" { Support::Pinned(node) } else { Support::Fixed(node) })
        }
        "coordinates" => {
            let nodes = match (&s.edge, &s.point) {
                (Some(e), None) => mesh.edge_nodes(ck.edge(e, &format!("{key}.edge"))?),
                (None, Some(p)) => vec![node_at(ck, mesh, p, &format!("{key}.point"))?],
                _ => return Err(ck.err(table, &key, "kind 'coordinates' needs exactly one of 'edge' or 'point'")),
            };
            let slots_spec = ck.require(&s.slots, table.clone(), &format!("{key}.slots"), kind)?;
            let slots = slots_spec
                .get_ref()
                .iter()
                .map(|n| {
                    Slot::parse(n).ok_or_else(|| {
                        ck.err(
                            Some(slots_spec.span()),
                            &format!("{key}.slots"),
                            format!("unknown slot '{n}'; expected position, slope-x, slope-y or twist"),
                        )
                    })
                })
                .collect::<Result<Vec<_>, _>>()?;
            let comps_spec = ck.require(&s.components, table.clone(), &format!("{key}.components"), kind)?;
            let components = comps_spec
                .get_ref()
                .iter()
                .map(|c| match c.as_str() {
                    "x" => Ok(0),
                    "y" => Ok(1),
                    "z" => Ok(2),
                    _ => Err(ck.err(
                        Some(comps_spec.span()),
                        &format!("{key}.components"),
                        format!("unknown component '{c}'; expected x, y or z"),
                    )),
                })
                .collect::<Result<Vec<_>, _>>()?;
            if slots.is_empty() || components.is_empty() {
                return Err(ck.err(table, &key, "slots and components must not be empty"));
            }
            let offsets = match &s.offsets {
                None => Vec::new(),
                Some(o) => {
                    if o.get_ref().len() != components.len() || o.get_ref().iter().any(|v| !v.is_finite()) {
                        return Err(ck.err(
                            Some(o.span()),
                            &format!("{key}.offsets"),
                            format!("must be {} finite numbers, one per component", components.len()),
                        ));
                    }
                    o.get_ref().clone()
                }
            };
            Ok(Support::Coordinates { nodes, slots, components, offsets })
        }
        other => Err(ck.err(
            Some(s.kind.span()),
            &format!("{key}.kind"),
            format!("unknown support kind '{other}'; expected hinged, clamped, pinned, fixed or coordinates"),
        )),
    }
}

/// A node at a material point, or an error saying where the nodes are.
fn node_at(ck: &Checker, mesh: &Mesh, p: &Spanned<[f64; 2]>, key: &str) -> Result<usize, ScenarioError> {
    let [x, y] = ck.finite(p, key)?;
    if !mesh.contains(x, y) {
        return Err(ck.err(Some(p.span()), key, off_plate(x, y, mesh.lx, mesh.ly)));
    }
    let (a, b) = mesh.element().size();
    mesh.node_at(x, y).ok_or_else(|| {
        ck.err(Some(p.span()), key, format!("no node at ({x}, {y}): nodes lie every {a} m in X and every {b} m in Y"))
    })
}

/// A plate load (the `i`-th `[[load]]`) on the plate of `mesh`.
fn load(ck: &Checker, mesh: &Mesh, i: usize, l: &LoadSpec) -> Result<Load, ScenarioError> {
    let key = format!("load[{i}]");
    let kind = l.kind.get_ref().as_str();
    let table = Some(l.kind.span());
    let all = load_keys(l);
    let allowed: &[&str] = match kind {
        "gravity" => &["acceleration"],
        "pressure" => &["plate", "value", "follower"],
        "point" => &["plate", "point", "force"],
        "edge-force" => &["plate", "edge", "force_per_length"],
        "edge-moment" => &["plate", "edge", "moment_per_length"],
        other => {
            return Err(ck.err(
                Some(l.kind.span()),
                &format!("{key}.kind"),
                format!(
                "unknown load kind '{other}'; expected gravity, pressure, point, edge-force, edge-moment or body-force"
            ),
            ))
        }
    };
    let extra: Vec<_> = all.iter().filter(|(n, _)| !allowed.contains(n)).cloned().collect();
    ck.forbid(&extra, &key, kind)?;
    let k = |n: &str| format!("{key}.{n}");
    let scalar = |v: &Option<Spanned<f64>>, n: &str| -> Result<f64, ScenarioError> {
        let v = ck.require(v, table.clone(), &k(n), kind)?;
        if v.get_ref().is_finite() {
            Ok(*v.get_ref())
        } else {
            Err(ck.err(Some(v.span()), &k(n), "must be a finite number"))
        }
    };
    Ok(match kind {
        "gravity" => Load::Gravity(
            ck.finite(ck.require(&l.acceleration, table.clone(), &k("acceleration"), kind)?, &k("acceleration"))?,
        ),
        "pressure" => Load::Pressure {
            value: scalar(&l.value, "value")?,
            follower: l.follower.as_ref().is_some_and(|f| *f.get_ref()),
        },
        "point" => {
            let p = ck.require(&l.point, table.clone(), &k("point"), kind)?;
            let [x, y] = ck.finite(p, &k("point"))?;
            if !mesh.contains(x, y) {
                return Err(ck.err(Some(p.span()), &k("point"), off_plate(x, y, mesh.lx, mesh.ly)));
            }
            Load::Point {
                at: (x, y),
                force: ck.finite(ck.require(&l.force, table.clone(), &k("force"), kind)?, &k("force"))?,
            }
        }
        "edge-force" => Load::EdgeForce {
            edge: ck.edge(ck.require(&l.edge, table.clone(), &k("edge"), kind)?, &k("edge"))?,
            per_length: ck.finite(
                ck.require(&l.force_per_length, table.clone(), &k("force_per_length"), kind)?,
                &k("force_per_length"),
            )?,
        },
        _ => Load::EdgeMoment {
            edge: ck.edge(ck.require(&l.edge, table.clone(), &k("edge"), kind)?, &k("edge"))?,
            per_length: scalar(&l.moment_per_length, "moment_per_length")?,
        },
    })
}

/// Every optional key of a `[[load]]` with its span where given.
pub(super) fn load_keys(l: &LoadSpec) -> [(&'static str, Option<Range<usize>>); 12] {
    [
        ("plate", l.plate.as_ref().map(|v| v.span())),
        ("acceleration", l.acceleration.as_ref().map(|v| v.span())),
        ("value", l.value.as_ref().map(|v| v.span())),
        ("follower", l.follower.as_ref().map(|v| v.span())),
        ("point", l.point.as_ref().map(|v| v.span())),
        ("force", l.force.as_ref().map(|v| v.span())),
        ("edge", l.edge.as_ref().map(|v| v.span())),
        ("force_per_length", l.force_per_length.as_ref().map(|v| v.span())),
        ("moment_per_length", l.moment_per_length.as_ref().map(|v| v.span())),
        ("body", l.body.as_ref().map(|v| v.span())),
        ("torque", l.torque.as_ref().map(|v| v.span())),
        ("table", l.table.as_ref().map(|v| v.span())),
    ]
}

/// The supports' checks across tables: they must leave something to move,
/// and no two may hold one coordinate at different values (`owners`: the
/// plate of each support, in file order).
pub(super) fn consistency(
    ck: &Checker,
    spec: &FileSpec,
    plates: &[PlateDef],
    owners: &[usize],
) -> Result<(), ScenarioError> {
    let last = spec.support.len().saturating_sub(1);
    let last_span = spec.support.last().map(|s| s.kind.span());
    // Supports that fix everything: nothing left to solve for.
    let n_free: usize = plates.iter().map(|p| crate::model::DofMap::new(&p.mesh(), &p.supports).n_free()).sum();
    if !spec.support.is_empty() && n_free == 0 && spec.body.is_empty() {
        return Err(ck.err(
            last_span,
            &format!("support[{last}]"),
            "the supports fix every coordinate of the plate: nothing is left to move",
        ));
    }
    // One coordinate prescribed two different values by two supports.
    let prescribes =
        |s: &Support| matches!(s, Support::Coordinates { offsets, .. } if offsets.iter().any(|o| *o != 0.0));
    for (p, plate) in plates.iter().enumerate().filter(|(_, p)| p.supports.iter().any(prescribes)) {
        let mesh = plate.mesh();
        // The file's index of each of this plate's supports.
        let index: Vec<usize> = (0..owners.len()).filter(|&j| owners[j] == p).collect();
        let mut owner: Vec<Option<(usize, f64)>> = vec![None; mesh.n_coords()];
        for (s, &j) in plate.supports.iter().zip(&index) {
            let dofs = crate::model::DofMap::new(&mesh, std::slice::from_ref(s));
            for (i, free) in dofs.full_to_free.iter().enumerate() {
                if free.is_some() {
                    continue;
                }
                let value = dofs.prescribed[i];
                match owner[i] {
                    Some((k, other)) if (other - value).abs() > 1e-12 * other.abs().max(value.abs()) => {
                        let spec_j = &spec.support[j];
                        let span = spec_j.offsets.as_ref().map(|o| o.span()).unwrap_or(spec_j.kind.span());
                        let (x, y) = mesh.node_material(i / 12);
                        return Err(ck.err(
                            Some(span),
                            &format!("support[{j}].offsets"),
                            format!(
                                "contradicts support[{k}]: the {} {} coordinate of the node at ({x}, {y}) would be held at both {other} and {value}",
                                ["position", "slope-x", "slope-y", "twist"][i % 12 / 3],
                                ["x", "y", "z"][i % 3]
                            ),
                        ));
                    }
                    Some(_) => {}
                    None => owner[i] = Some((j, value)),
                }
            }
        }
    }
    Ok(())
}
