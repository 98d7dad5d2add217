//! PNG plots of a dynamic run, drawn from its own CSV files (so nothing of
//! the history is held in memory during the run): sensor positions and the
//! energy balance over time, and side views of the plate at a few instants.

use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

/// A projection of spatial points onto a picture plane.
type Projection = fn(&[f64; 3]) -> (f64, f64);

/// Make the embedded font (DejaVu Sans, `assets/`) known to plotters.
fn font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/DejaVuSans.ttf");
        // The font ships with the crate: registering it cannot fail.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

fn err(e: impl std::fmt::Display) -> String {
    format!("plot: {e}")
}

/// Line plot of columns `cols` of a CSV table against its first column.
fn lines(
    path: &Path,
    title: &str,
    y_label: &str,
    header: &[String],
    rows: &[Vec<f64>],
    cols: &[usize],
) -> Result<(), String> {
    font();
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let t_max = rows.last().map(|r| r[0]).unwrap_or(1.0).max(1e-12);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for r in rows {
        for &c in cols {
            lo = lo.min(r[c]);
            hi = hi.max(r[c]);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return Err("plot: no data".into());
    }
    let pad = 0.05 * (hi - lo).max(1e-12 * hi.abs().max(1.0));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))
        .map_err(err)?;
    chart.configure_mesh().x_desc("t [s]").y_desc(y_label).label_style(("sans-serif", 16)).draw().map_err(err)?;
    for (k, &c) in cols.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(rows.iter().map(|r| (r[0], r[c])), color.stroke_width(2)))
            .map_err(err)?
            .label(header[c].clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// `sensors.png` (the z coordinate of every sensor) and `energy.png` from
/// the run's `sensors.csv` and `energy.csv` in `dir`.
pub fn time_series(dir: &Path) -> Result<(), String> {
    let (h, rows) = super::csv::read(&dir.join("sensors.csv")).map_err(err)?;
    let z: Vec<usize> = (1..h.len()).filter(|&i| h[i].ends_with(".z")).collect();
    if !z.is_empty() && !rows.is_empty() {
        lines(&dir.join("sensors.png"), "Sensor heights", "z [m]", &h, &rows, &z)?;
    }
    let (h, rows) = super::csv::read(&dir.join("energy.csv")).map_err(err)?;
    if !rows.is_empty() {
        let cols: Vec<usize> = (1..h.len()).collect();
        lines(&dir.join("energy.png"), "Energy", "energy [J]", &h, &rows, &cols)?;
    }
    // Bodies and joints: the joint angles and the bodies' paths.
    if dir.join("joints.csv").exists() {
        let (h, rows) = super::csv::read(&dir.join("joints.csv")).map_err(err)?;
        let angles: Vec<usize> = (1..h.len()).filter(|&i| h[i].ends_with(".angle")).collect();
        if !angles.is_empty() && !rows.is_empty() {
            lines(&dir.join("joints.png"), "Joint angles", "angle [rad]", &h, &rows, &angles)?;
        }
    }
    if dir.join("bodies.csv").exists() {
        let (h, rows) = super::csv::read(&dir.join("bodies.csv")).map_err(err)?;
        let path: Vec<usize> = (1..h.len()).filter(|&i| [".x", ".y", ".z"].iter().any(|s| h[i].ends_with(s))).collect();
        if !path.is_empty() && !rows.is_empty() {
            lines(&dir.join("bodies.png"), "Body paths (centres of mass)", "position [m]", &h, &rows, &path)?;
        }
    }
    Ok(())
}

/// `plate.png`: the plate's mid-surface lines at a few instants, seen along
/// the reference Y axis (an X–Z side view) and obliquely.
/// `shapes` holds, per instant, `(t, lines)` with each line a polyline of
/// spatial points.
pub fn snapshots(path: &Path, shapes: &[(f64, Vec<Vec<[f64; 3]>>)]) -> Result<(), String> {
    font();
    let root = BitMapBackend::new(path, (1200, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let halves = root.split_evenly((1, 2));
    let views: [(&str, Projection); 2] =
        [("side view (X-Z)", |p| (p[0], p[2])), ("oblique view", |p| (p[0] + 0.5 * p[1], p[2] + 0.35 * p[1]))];
    for (area, (name, proj)) in halves.iter().zip(views) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for (_, ls) in shapes {
            for l in ls {
                for p in l {
                    let (x, y) = proj(p);
                    x0 = x0.min(x);
                    x1 = x1.max(x);
                    y0 = y0.min(y);
                    y1 = y1.max(y);
                }
            }
        }
        let span = (x1 - x0).max(y1 - y0).max(1e-9) * 0.55;
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let mut chart = ChartBuilder::on(area)
            .caption(name, ("sans-serif", 22))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d((cx - span)..(cx + span), (cy - span)..(cy + span))
            .map_err(err)?;
        chart.configure_mesh().label_style(("sans-serif", 14)).draw().map_err(err)?;
        for (k, (t, ls)) in shapes.iter().enumerate() {
            let color = ViridisRGB::get_color(k as f64 / (shapes.len().max(2) - 1) as f64);
            let mut first = true;
            for l in ls {
                let s = chart.draw_series(LineSeries::new(l.iter().map(proj), color.stroke_width(1))).map_err(err)?;
                if first {
                    s.label(format!("t = {t:.3} s"))
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
                    first = false;
                }
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// One line of a [`convergence`] plot: its label and its `(elements, error)`
/// points.
pub type Series = (String, Vec<(f64, f64)>);

/// Line colours of [`convergence`] plots, distinct on white.
const LINE_COLORS: [RGBColor; 4] =
    [RGBColor(0x1f, 0x77, 0xb4), RGBColor(0xd6, 0x27, 0x28), RGBColor(0x2c, 0xa0, 0x2c), RGBColor(0xff, 0x7f, 0x0e)];

/// A log-log convergence plot: the error against the elements (labelled
/// `x_label`, ticks at the meshes), one line per series (each with its own
/// marker, so that lines that coincide stay visible), and the tolerance as
/// a dashed horizontal line. Points with an error that is not positive and
/// finite have no place on a log axis and are left out.
pub fn convergence(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    tolerance: Option<f64>,
) -> Result<(), String> {
    font();
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let shown: Vec<(&String, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(label, pts)| {
            (label, pts.iter().copied().filter(|(n, e)| *n > 0.0 && e.is_finite() && *e > 0.0).collect())
        })
        .collect();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in shown.iter().flat_map(|(_, p)| p) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if let Some(t) = tolerance.filter(|t| t.is_finite() && *t > 0.0) {
        y0 = y0.min(t);
        y1 = y1.max(t);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        return Err("plot: no data".into());
    }
    let mut ticks: Vec<f64> = shown.iter().flat_map(|(_, p)| p.iter().map(|q| q.0)).collect();
    ticks.sort_by(f64::total_cmp);
    ticks.dedup();
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d((x0 / 1.25..x1 * 1.25).log_scale().with_key_points(ticks), (y0 / 3.0..y1 * 3.0).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    if let Some(t) = tolerance {
        let style = BLACK.mix(0.6).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new([(x0 / 1.25, t), (x1 * 1.25, t)], 8, 6, style))
            .map_err(err)?
            .label("tolerance")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    for (k, (label, pts)) in shown.iter().enumerate() {
        let line = LINE_COLORS[k % LINE_COLORS.len()].stroke_width(2);
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), line))
            .map_err(err)?
            .label(label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], line));
        let size = 9 - 2 * (k as i32 % 3);
        match k % 3 {
            0 => chart.draw_series(pts.iter().map(|&p| Circle::new(p, size, line))).map(|_| ()),
            1 => chart.draw_series(pts.iter().map(|&p| TriangleMarker::new(p, size, line))).map(|_| ()),
            _ => chart.draw_series(pts.iter().map(|&p| Cross::new(p, size, line))).map(|_| ()),
        }
        .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}
