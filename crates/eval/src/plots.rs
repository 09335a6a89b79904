//! PNG figures (plotters, bitmap backend; text in DejaVu Sans, shipped in
//! `assets/` with its licence, so no system font library is needed).

use std::path::Path;

use ipp_planners::Cell;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

use crate::EvalError;
use crate::report::Report;
use crate::stats::mean;

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn register() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is ours and valid; a failure would only lose the text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

fn err(path: &Path, e: impl std::fmt::Display) -> EvalError {
    EvalError::Plot {
        path: path.to_path_buf(),
        msg: e.to_string(),
    }
}

/// Draws into a temporary file next to `path`, then renames it.
fn atomic_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), Box<dyn std::error::Error>>,
) -> Result<(), EvalError> {
    register();
    // The temporary keeps the `.png` extension plotters picks the format by.
    ipp_atomic::write_with(path, |tmp| -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(tmp, size).into_drawing_area();
        root.fill(&WHITE)?;
        draw(&root)?;
        root.present()?;
        Ok(())
    })
    .map_err(|e| err(path, plain(&e.source.to_string())))
}

/// A one-line message from a plotting error: plotters' bitmap backend
/// shows its I/O errors in Debug form (`ImageError(IoError(Os { code: 28,
/// kind: StorageFull, message: "No space left on device" }))`); the quoted
/// message inside is what a user needs.
fn plain(msg: &str) -> String {
    for key in ["message: \"", "error: \""] {
        if let Some(at) = msg.find(key) {
            let rest = &msg[at + key.len()..];
            if let Some(end) = rest.find('"') {
                return rest[..end].to_string();
            }
        }
    }
    msg.replace(char::is_control, " ")
}

fn colour(i: usize) -> RGBColor {
    let c = Palette99::pick(i).to_rgba();
    RGBColor(c.0, c.1, c.2)
}

/// The largest magnitude an axis reaches: values beyond it (a diverged
/// run's RMSE of 1e308) are drawn clipped at it, and the axis arithmetic
/// (padding, tick search) stays finite, so plotting always ends.
const AXIS_MAX: f64 = 1e12;

/// `x` clamped into the drawable range; NaN to 0.
fn clamp_axis(x: f64) -> f64 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(-AXIS_MAX, AXIS_MAX)
    }
}

/// An axis range from `lo` to `hi`, both clamped ([`clamp_axis`]) and at
/// least 1e-9 apart.
fn axis(lo: f64, hi: f64) -> (f64, f64) {
    let (lo, hi) = (clamp_axis(lo), clamp_axis(hi));
    if hi - lo >= 1e-9 {
        (lo, hi)
    } else {
        (lo, lo + 1e-9)
    }
}

fn bounds(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .map(clamp_axis)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9);
    axis(lo - pad, hi + pad)
}

/// Fig. 3 (top): mean RMSE and distance against the number of samples.
pub fn curves(report: &Report<'_>, path: &Path) -> Result<(), EvalError> {
    let steps: Vec<usize> = (report.seeds.max(1)..=report.budget).collect();
    let mut rm = vec![Vec::new(); report.methods.len()];
    let mut dm = vec![Vec::new(); report.methods.len()];
    for &s in &steps {
        let pf = report.per_field(s);
        let (r, d) = (&pf.rmse, &pf.distance);
        for i in 0..report.methods.len() {
            rm[i].push((s as f64, mean(&r[i])));
            dm[i].push((s as f64, mean(&d[i])));
        }
    }
    atomic_png(path, (1200, 480), |root| {
        let panels = root.split_evenly((1, 2));
        for (k, (area, series, ylabel)) in [
            (&panels[0], &rm, "RMSE (mean over fields)"),
            (&panels[1], &dm, "travel distance (cells)"),
        ]
        .into_iter()
        .enumerate()
        {
            let (lo, hi) = bounds(series.iter().flatten().map(|p| p.1));
            let x0 = steps[0] as f64;
            let x1 = (report.budget as f64).max(x0 + 1.0);
            let mut chart = ChartBuilder::on(area)
                .caption(
                    if k == 0 {
                        "Prediction error"
                    } else {
                        "Travel distance"
                    },
                    ("sans-serif", 22),
                )
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d(x0..x1, lo..hi)?;
            chart
                .configure_mesh()
                .x_desc("samples")
                .y_desc(ylabel)
                .draw()?;
            for (i, m) in report.methods.iter().enumerate() {
                let c = colour(i);
                chart
                    .draw_series(LineSeries::new(
                        series[i].iter().copied(),
                        c.stroke_width(2),
                    ))?
                    .label(if m.is_bound() {
                        format!("{} (bound)", m.name)
                    } else {
                        m.name.clone()
                    })
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .position(if k == 0 {
                    SeriesLabelPosition::UpperRight
                } else {
                    SeriesLabelPosition::UpperLeft
                })
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()?;
        }
        Ok(())
    })
}

/// Fig. 3 (bottom): final RMSE and distance per method, +- the standard
/// deviation across fields.
pub fn finals(report: &Report<'_>, path: &Path) -> Result<(), EvalError> {
    let rows = report.summary();
    atomic_png(path, (1200, 480), |root| {
        let panels = root.split_evenly((1, 2));
        for (k, area) in panels.iter().enumerate() {
            let vals: Vec<(f64, f64)> = rows
                .iter()
                .map(|r| {
                    if k == 0 {
                        (r.rmse_mean, r.rmse_std)
                    } else {
                        (r.distance_mean, r.distance_std)
                    }
                })
                .collect();
            let hi = clamp_axis(vals.iter().map(|(m, s)| m + s).fold(0.0, f64::max) * 1.1);
            let n = rows.len();
            let mut chart = ChartBuilder::on(area)
                .caption(
                    if k == 0 {
                        "Final RMSE (+- sd over fields)"
                    } else {
                        "Final travel distance (+- sd)"
                    },
                    ("sans-serif", 22),
                )
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(56)
                .build_cartesian_2d((0..n).into_segmented(), 0.0..hi.max(1e-9))?;
            let names: Vec<String> = rows
                .iter()
                .map(|r| {
                    if r.bound {
                        format!("{} (bound)", r.method)
                    } else {
                        r.method.clone()
                    }
                })
                .collect();
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_label_formatter(&|v| match v {
                    SegmentValue::CenterOf(i) => names.get(*i).cloned().unwrap_or_default(),
                    _ => String::new(),
                })
                .draw()?;
            for (i, (m, s)) in vals.iter().enumerate() {
                let c = colour(i);
                chart.draw_series(std::iter::once(Rectangle::new(
                    [
                        (SegmentValue::Exact(i), 0.0),
                        (SegmentValue::Exact(i + 1), *m),
                    ],
                    c.mix(0.8).filled(),
                )))?;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![
                        (SegmentValue::CenterOf(i), m - s),
                        (SegmentValue::CenterOf(i), m + s),
                    ],
                    BLACK.stroke_width(2),
                )))?;
            }
        }
        Ok(())
    })
}

/// Fig. 4a: final RMSE against final distance; `*` marks a method whose
/// final RMSE differs from the first reference's at p < .05.
pub fn tradeoff(report: &Report<'_>, path: &Path) -> Result<(), EvalError> {
    let rows = report.summary();
    atomic_png(path, (760, 560), |root| {
        let (xl, xh) = bounds(rows.iter().map(|r| r.distance_mean));
        let (yl, yh) = bounds(rows.iter().map(|r| r.rmse_mean));
        let reference = rows
            .first()
            .and_then(|r| r.p.first())
            .map(|p| p.reference.clone())
            .unwrap_or_default();
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("Error against travel (* : RMSE differs from {reference}, p < .05)"),
                ("sans-serif", 20),
            )
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(xl..xh, yl..yh)?;
        chart
            .configure_mesh()
            .x_desc("final travel distance (cells)")
            .y_desc("final RMSE")
            .draw()?;
        for (i, r) in rows.iter().enumerate() {
            let c = colour(i);
            let star = r.p.first().is_some_and(|p| p.rmse < 0.05);
            let label = format!(
                "{}{}{}",
                r.method,
                if r.bound { " (bound)" } else { "" },
                if star { " *" } else { "" }
            );
            let pt = (r.distance_mean, r.rmse_mean);
            // Bounds (oracles reading the truth): open markers.
            let style = if r.bound {
                c.stroke_width(2)
            } else {
                c.filled()
            };
            chart.draw_series(std::iter::once(Circle::new(pt, 6, style)))?;
            chart.draw_series(std::iter::once(Text::new(
                label,
                pt,
                ("sans-serif", 15).into_font(),
            )))?;
        }
        Ok(())
    })
}

/// One evaluation's points for [`frontiers`]: a line through `line`
/// (distance, RMSE; a CF frontier, say) and labelled `points`.
#[derive(Clone, Debug, PartialEq)]
pub struct FrontierSeries {
    /// The legend label (a belief, say).
    pub label: String,
    /// The line's points, drawn in distance order.
    pub line: Vec<(f64, f64)>,
    /// Single methods: (name, distance, RMSE).
    pub points: Vec<(String, f64, f64)>,
}

/// Final RMSE against distance, one colour per series: its line (a
/// frontier) and its labelled points, into the PNG at `path`.
pub fn frontiers(series: &[FrontierSeries], path: &Path) -> Result<(), EvalError> {
    let xs = || {
        series.iter().flat_map(|s| {
            s.line
                .iter()
                .map(|p| p.0)
                .chain(s.points.iter().map(|p| p.1))
        })
    };
    let ys = || {
        series.iter().flat_map(|s| {
            s.line
                .iter()
                .map(|p| p.1)
                .chain(s.points.iter().map(|p| p.2))
        })
    };
    atomic_png(path, (900, 620), |root| {
        let (xl, xh) = bounds(xs());
        let (yl, yh) = bounds(ys());
        let mut chart = ChartBuilder::on(root)
            .caption(
                "Final RMSE against travel, one frontier per belief",
                ("sans-serif", 20),
            )
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(xl..xh, yl..yh)?;
        chart
            .configure_mesh()
            .x_desc("final travel distance (cells)")
            .y_desc("final RMSE")
            .draw()?;
        for (i, s) in series.iter().enumerate() {
            let c = colour(i);
            let mut line: Vec<(f64, f64)> = s
                .line
                .iter()
                .map(|&(x, y)| (clamp_axis(x), clamp_axis(y)))
                .collect();
            line.sort_by(|a, b| a.0.total_cmp(&b.0));
            chart
                .draw_series(LineSeries::new(line, c.stroke_width(2)))?
                .label(s.label.clone())
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
            for (name, x, y) in &s.points {
                let pt = (clamp_axis(*x), clamp_axis(*y));
                chart.draw_series(std::iter::once(Circle::new(pt, 5, c.filled())))?;
                chart.draw_series(std::iter::once(Text::new(
                    name.clone(),
                    pt,
                    ("sans-serif", 13).into_font(),
                )))?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    })
}

/// Where a map panel's cells are: `cell` pixels each, from `(ox, oy)`.
#[derive(Clone, Copy)]
struct MapGrid {
    nx: usize,
    ny: usize,
    cell: u32,
    ox: i32,
    oy: i32,
}

impl MapGrid {
    fn centre(&self, c: &Cell) -> (i32, i32) {
        (
            self.ox + (self.cell * c.0 as u32 + self.cell / 2) as i32,
            self.oy + (self.cell * c.1 as u32 + self.cell / 2) as i32,
        )
    }
}

/// One map panel: `field` as a viridis heatmap scaled to `range`, the path
/// through `visits` in white, and a dot per visit (red for the first
/// `seeds`).
fn map_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    g: &MapGrid,
    field: &[f64],
    range: (f64, f64),
    visits: &[Cell],
    seeds: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let (lo, hi) = range;
    for y in 0..g.ny {
        for x in 0..g.nx {
            let v = ((field[y * g.nx + x] - lo) / (hi - lo).max(1e-12)).clamp(0.0, 1.0) as f32;
            let (x0, y0) = (
                g.ox + (g.cell * x as u32) as i32,
                g.oy + (g.cell * y as u32) as i32,
            );
            area.draw(&Rectangle::new(
                [(x0, y0), (x0 + g.cell as i32, y0 + g.cell as i32)],
                ViridisRGB::get_color_normalized(v, 0.0, 1.0).filled(),
            ))?;
        }
    }
    if visits.len() > 1 {
        area.draw(&PathElement::new(
            visits.iter().map(|c| g.centre(c)).collect::<Vec<_>>(),
            WHITE.stroke_width(2),
        ))?;
    }
    for (k, c) in visits.iter().enumerate() {
        let style = if k < seeds {
            RED.filled()
        } else {
            WHITE.filled()
        };
        area.draw(&Circle::new(g.centre(c), 3, style))?;
    }
    Ok(())
}

/// Fig. 2: one field's ground truth and each method's final prediction with
/// its path (cells in visiting order; the seeds are the first three).
pub fn paths(
    path: &Path,
    truth: &[f64],
    nx: usize,
    ny: usize,
    title: &str,
    panels: &[(String, Vec<f64>, Vec<Cell>)],
) -> Result<(), EvalError> {
    let cols = (panels.len() + 1).div_ceil(2).max(1);
    let cell = 9u32;
    let pw = cell * nx as u32 + 24;
    let ph = cell * ny as u32 + 44;
    let (lo, hi) = bounds(truth.iter().copied());
    atomic_png(path, (pw * cols as u32, ph * 2 + 30), |root| {
        root.draw(&Text::new(
            title.to_string(),
            (10, 6),
            ("sans-serif", 18).into_font(),
        ))?;
        let body = root.margin(30, 0, 0, 0);
        let areas = body.split_evenly((2, cols));
        let all = std::iter::once(("ground truth".to_string(), truth.to_vec(), Vec::new()))
            .chain(panels.iter().cloned());
        let g = MapGrid {
            nx,
            ny,
            cell,
            ox: 12,
            oy: 26,
        };
        for (area, (name, field, visits)) in areas.iter().zip(all) {
            area.draw(&Text::new(name, (12, 4), ("sans-serif", 16).into_font()))?;
            map_panel(area, &g, &field, (lo, hi), &visits, 3)?;
        }
        Ok(())
    })
}

/// A field as a viridis heatmap (row 0 at the top) with a titled colour bar
/// and `sensors` (cell coordinates) as white dots.
pub fn field_heatmap(
    path: &Path,
    field: &[f64],
    nx: usize,
    ny: usize,
    sensors: &[[f64; 2]],
    title: &str,
    unit: &str,
) -> Result<(), EvalError> {
    const CELL: u32 = 16;
    let (lo, hi) = field
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let span = if hi > lo { hi - lo } else { 1.0 };
    let (ox, oy) = (12i32, 34i32);
    let w = 12 * 3 + CELL * nx as u32 + 24 + 70;
    let h = oy as u32 + CELL * ny as u32 + 12;
    atomic_png(path, (w, h), |root| {
        root.draw(&Text::new(
            title.to_string(),
            (12, 8),
            ("sans-serif", 16).into_font(),
        ))?;
        let colour = |v: f64| ViridisRGB::get_color_normalized(((v - lo) / span) as f32, 0.0, 1.0);
        for y in 0..ny {
            for x in 0..nx {
                let (x0, y0) = (ox + (CELL * x as u32) as i32, oy + (CELL * y as u32) as i32);
                root.draw(&Rectangle::new(
                    [(x0, y0), (x0 + CELL as i32, y0 + CELL as i32)],
                    colour(field[y * nx + x]).filled(),
                ))?;
            }
        }
        for s in sensors {
            let cx = ox as f64 + (s[0] + 0.5) * CELL as f64;
            let cy = oy as f64 + (s[1] + 0.5) * CELL as f64;
            root.draw(&Circle::new((cx as i32, cy as i32), 4, WHITE.filled()))?;
            root.draw(&Circle::new(
                (cx as i32, cy as i32),
                4,
                BLACK.stroke_width(1),
            ))?;
        }
        let bx = ox + (CELL * nx as u32) as i32 + 12;
        let bh = CELL * ny as u32;
        for i in 0..bh {
            let v = lo + span * (1.0 - i as f64 / (bh - 1).max(1) as f64);
            let y = oy + i as i32;
            root.draw(&Rectangle::new(
                [(bx, y), (bx + 24, y + 1)],
                colour(v).filled(),
            ))?;
        }
        let label = ("sans-serif", 13).into_font();
        root.draw(&Text::new(
            format!("{hi:.1} {unit}"),
            (bx + 28, oy),
            label.clone(),
        ))?;
        root.draw(&Text::new(
            format!("{lo:.1} {unit}"),
            (bx + 28, oy + bh as i32 - 14),
            label,
        ))?;
        Ok(())
    })
}

/// The paper's Fig. 5 for one method with choices: fields (rows, in
/// evaluation order) by decisions (columns, samples seeds+1..budget),
/// coloured by the share of runs choosing the method's first choice
/// (e.g. LS-2 for RL-21), with a colour bar.
pub fn choices(report: &Report<'_>, method: usize, path: &Path) -> Result<(), EvalError> {
    let labels = report.choice_labels(method).to_vec();
    let shares = report.choice_shares(method);
    let nd = shares.first().map_or(0, |r| r.len());
    let nf = shares.len();
    if labels.is_empty() || nd == 0 || nf == 0 {
        return Err(err(path, "the method reports no choices"));
    }
    let (cw, ch) = (28u32, (480 / nf as u32).clamp(2, 12));
    let (ox, oy) = (60i32, 40i32);
    let w = ox as u32 + cw * nd as u32 + 120;
    let h = oy as u32 + ch * nf as u32 + 40;
    let m = &report.methods[method];
    let name = if m.is_bound() {
        format!("{} (bound: reads the truth)", m.name)
    } else {
        m.name.clone()
    };
    let seeds = report.seeds;
    atomic_png(path, (w, h), |root| {
        root.draw(&Text::new(
            format!(
                "{name}: share of runs choosing {} (rows: fields)",
                labels[0]
            ),
            (10, 10),
            ("sans-serif", 15).into_font(),
        ))?;
        for (f, rows) in shares.iter().enumerate() {
            for (d, row) in rows.iter().enumerate() {
                let x0 = ox + (cw * d as u32) as i32;
                let y0 = oy + (ch * f as u32) as i32;
                let c = ViridisRGB::get_color_normalized(row[0] as f32, 0.0, 1.0);
                root.draw(&Rectangle::new(
                    [(x0, y0), (x0 + cw as i32, y0 + ch as i32)],
                    c.filled(),
                ))?;
            }
        }
        let base = oy + (ch * nf as u32) as i32 + 4;
        for d in 0..nd {
            root.draw(&Text::new(
                format!("{}", seeds + 1 + d),
                (ox + (cw * d as u32) as i32 + 6, base),
                ("sans-serif", 12).into_font(),
            ))?;
        }
        root.draw(&Text::new(
            "sample".to_string(),
            (ox, base + 16),
            ("sans-serif", 12).into_font(),
        ))?;
        let bx = ox + (cw * nd as u32) as i32 + 16;
        let bh = ch * nf as u32;
        for i in 0..bh {
            let v = 1.0 - i as f64 / (bh - 1).max(1) as f64;
            root.draw(&Rectangle::new(
                [(bx, oy + i as i32), (bx + 14, oy + i as i32 + 1)],
                ViridisRGB::get_color_normalized(v as f32, 0.0, 1.0).filled(),
            ))?;
        }
        for (v, y) in [(1.0, oy), (0.0, oy + bh as i32 - 10)] {
            root.draw(&Text::new(
                format!("{v:.0}"),
                (bx + 18, y),
                ("sans-serif", 12).into_font(),
            ))?;
        }
        Ok(())
    })
}

/// The learning curve (the paper's Fig. 4b): left, every training
/// episode's reward (grey) and its rolling mean over `window` episodes
/// against environment steps; right, the rolling mean of the training
/// episodes' final RMSE and the greedy validation's mean final RMSE.
/// `episodes` holds `(timesteps, reward, final_rmse)`, `validation`
/// `(timesteps, mean_final_rmse)`; `references` are drawn as dashed
/// horizontal lines on the RMSE panel (e.g. each LS planner alone on the
/// validation fields).
pub fn learning_curve(
    path: &Path,
    title: &str,
    episodes: &[(f64, f64, f64)],
    validation: &[(f64, f64)],
    references: &[(String, f64)],
    window: usize,
) -> Result<(), EvalError> {
    if episodes.is_empty() {
        return Err(err(path, "no episodes to plot"));
    }
    let x1 = episodes.last().map_or(1.0, |e| e.0).max(1.0);
    atomic_png(path, (1200, 480), |root| {
        let (top, body) = root.split_vertically(30);
        top.draw(&Text::new(
            title.to_string(),
            (12, 6),
            ("sans-serif", 18).into_font(),
        ))?;
        let panels = body.split_evenly((1, 2));
        reward_panel(&panels[0], episodes, window, x1)?;
        rmse_panel(&panels[1], episodes, validation, references, window, x1)
    })
}

/// The rolling mean over `window` episodes of each episode's reward (`k =
/// 0`) or final RMSE (`k = 1`), against its timesteps.
fn rolling(episodes: &[(f64, f64, f64)], window: usize, k: usize) -> Vec<(f64, f64)> {
    let w = window.max(1);
    let value = |e: &(f64, f64, f64)| if k == 0 { e.1 } else { e.2 };
    let mut sum = 0.0;
    let mut out = Vec::with_capacity(episodes.len());
    for (i, e) in episodes.iter().enumerate() {
        sum += value(e);
        if i >= w {
            sum -= value(&episodes[i - w]);
        }
        out.push((e.0, sum / (i + 1).min(w) as f64));
    }
    out
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// The learning curve's left panel: every episode's reward (grey) and its
/// rolling mean. The grey cloud is clipped to the rolling mean's range
/// widened 3x, so rare huge rewards do not flatten the curve.
fn reward_panel(
    area: &Area<'_>,
    episodes: &[(f64, f64, f64)],
    window: usize,
    x1: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    let reward_mean = rolling(episodes, window, 0);
    let (lo, hi) = bounds(reward_mean.iter().map(|p| p.1));
    let pad = (hi - lo).max(1e-12);
    let (lo, hi) = axis(lo - pad, hi + pad);
    let mut chart = ChartBuilder::on(area)
        .caption("Reward per episode", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..x1, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("environment steps")
        .y_desc("episode reward")
        .draw()?;
    chart.draw_series(
        episodes
            .iter()
            .filter(|e| e.1 >= lo && e.1 <= hi)
            .map(|e| Circle::new((e.0, e.1), 1, RGBColor(190, 190, 190).filled())),
    )?;
    chart
        .draw_series(LineSeries::new(reward_mean, colour(0).stroke_width(2)))?
        .label(format!("rolling mean ({window} episodes)"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour(0).stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

/// The learning curve's right panel: the rolling mean of the training
/// episodes' final RMSE, the greedy validation's and the references as
/// dashed lines.
fn rmse_panel(
    area: &Area<'_>,
    episodes: &[(f64, f64, f64)],
    validation: &[(f64, f64)],
    references: &[(String, f64)],
    window: usize,
    x1: f64,
) -> Result<(), Box<dyn std::error::Error>> {
    let rmse_mean = rolling(episodes, window, 1);
    let (lo, hi) = bounds(
        rmse_mean
            .iter()
            .map(|p| p.1)
            .chain(validation.iter().map(|v| v.1))
            .chain(references.iter().map(|r| r.1)),
    );
    let mut chart = ChartBuilder::on(area)
        .caption("Final RMSE", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x1, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("environment steps")
        .y_desc("RMSE after the last sample")
        .draw()?;
    chart
        .draw_series(LineSeries::new(rmse_mean, colour(1).stroke_width(2)))?
        .label(format!("training episodes (rolling mean, {window})"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour(1).stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            validation.iter().copied(),
            colour(2).stroke_width(2),
        ))?
        .label("greedy on the validation fields")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour(2).stroke_width(2)));
    chart.draw_series(
        validation
            .iter()
            .map(|v| Circle::new(*v, 3, colour(2).filled())),
    )?;
    for (i, (label, v)) in references.iter().enumerate() {
        let c = colour(3 + i);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, *v), (x1, *v)],
                6,
                4,
                c.stroke_width(2),
            ))?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

/// The paper's Fig. 1: a field's ground truth, a method's final prediction
/// with its path (red: seeds), and the kriging variance after chosen
/// numbers of samples (`snapshots`: `(samples, variance)`), each with the
/// path so far and, beside every planned sample, the label of the planner
/// that chose it (`labels[k]` for visit `seeds + k`).
#[allow(clippy::too_many_arguments)]
pub fn figure1(
    path: &Path,
    title: &str,
    truth: &[f64],
    nx: usize,
    ny: usize,
    prediction: &[f64],
    visits: &[Cell],
    seeds: usize,
    labels: &[String],
    snapshots: &[(usize, Vec<f64>)],
) -> Result<(), EvalError> {
    let cell = 10u32;
    let pw = cell * nx as u32 + 30;
    let ph = cell * ny as u32 + 44;
    let cols = (2 + snapshots.len()).div_ceil(2).max(1);
    let (lo, hi) = bounds(truth.iter().copied());
    atomic_png(path, (pw * cols as u32, ph * 2 + 30), |root| {
        root.draw(&Text::new(
            title.to_string(),
            (10, 6),
            ("sans-serif", 16).into_font(),
        ))?;
        let body = root.margin(30, 0, 0, 0);
        let areas = body.split_evenly((2, cols));
        // (title, values, colour range low/high, visits shown, labelled)
        type Panel<'a> = (String, &'a [f64], f64, f64, usize, bool);
        let mut panels: Vec<Panel<'_>> = vec![
            ("ground truth".into(), truth, lo, hi, 0, false),
            (
                format!("prediction after {}", visits.len()),
                prediction,
                lo,
                hi,
                visits.len(),
                false,
            ),
        ];
        for (n, v) in snapshots {
            let vmax = v.iter().copied().fold(0.0, f64::max).max(1e-12);
            panels.push((
                format!("kriging variance after {n}"),
                v,
                0.0,
                vmax,
                *n,
                true,
            ));
        }
        let g = MapGrid {
            nx,
            ny,
            cell,
            ox: 12,
            oy: 24,
        };
        for (area, (name, field, a, b, upto, label)) in areas.iter().zip(panels) {
            area.draw(&Text::new(name, (12, 4), ("sans-serif", 14).into_font()))?;
            let shown = &visits[..upto.min(visits.len())];
            map_panel(area, &g, field, (a, b), shown, seeds)?;
            if label {
                planner_labels(area, &g, shown, seeds, labels)?;
            }
        }
        Ok(())
    })
}

/// Beside every planned sample of `shown` (after the `seeds`), the label
/// of the planner that chose it: above-right of the dot, or below / left
/// of it at the panel's top and right edges.
fn planner_labels(
    area: &Area<'_>,
    g: &MapGrid,
    shown: &[Cell],
    seeds: usize,
    labels: &[String],
) -> Result<(), Box<dyn std::error::Error>> {
    for (k, c) in shown.iter().enumerate().skip(seeds) {
        let Some(l) = labels.get(k - seeds) else {
            continue;
        };
        let (x, y) = g.centre(c);
        let ty = if y - g.oy < 14 { y + 4 } else { y - 12 };
        let right = g.ox + (g.cell * g.nx as u32) as i32;
        let tx = if right - x < 34 { x - 32 } else { x + 4 };
        area.draw(&Text::new(
            l.clone(),
            (tx, ty),
            ("sans-serif", 11).into_font().color(&WHITE),
        ))?;
    }
    Ok(())
}

/// How a point of [`frontier`] is drawn.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum PointStyle {
    /// A fixed planner or a context-free mixture: a filled triangle.
    Fixed,
    /// An adaptive selector (learned or not): a filled circle.
    Adaptive,
    /// A bound (an oracle reading the truth): an open circle.
    Bound,
}

/// One method of [`frontier`]: means with standard errors.
#[derive(Clone, Debug, PartialEq)]
pub struct FrontierPoint {
    /// Label.
    pub label: String,
    /// Mean final distance.
    pub distance: f64,
    /// Its standard error.
    pub distance_se: f64,
    /// Mean final RMSE.
    pub rmse: f64,
    /// Its standard error.
    pub rmse_se: f64,
    /// How it is drawn.
    pub style: PointStyle,
}

/// Final RMSE against final distance: the context-free `line` (points in
/// distance order), and every method with its standard errors as bars;
/// oracles open circles, adaptive selectors filled circles, fixed planners
/// and mixtures filled triangles.
pub fn frontier(
    path: &Path,
    title: &str,
    line: &[(f64, f64)],
    points: &[FrontierPoint],
) -> Result<(), EvalError> {
    atomic_png(path, (900, 640), |root| {
        let (xl, xh) = bounds(
            points
                .iter()
                .flat_map(|p| [p.distance - p.distance_se, p.distance + p.distance_se]),
        );
        let (yl, yh) = bounds(
            points
                .iter()
                .flat_map(|p| [p.rmse - p.rmse_se, p.rmse + p.rmse_se]),
        );
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 18))
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(xl..xh, yl..yh)?;
        chart
            .configure_mesh()
            .x_desc("final travel distance (cells)")
            .y_desc("final RMSE (bars: 1 standard error over fields)")
            .draw()?;
        chart.draw_series(LineSeries::new(line.iter().copied(), BLACK.stroke_width(2)))?;
        for (i, p) in points.iter().enumerate() {
            let c = colour(i);
            let (x, y) = (p.distance, p.rmse);
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x - p.distance_se, y), (x + p.distance_se, y)],
                c.stroke_width(1),
            )))?;
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x, y - p.rmse_se), (x, y + p.rmse_se)],
                c.stroke_width(1),
            )))?;
            match p.style {
                PointStyle::Bound => {
                    chart.draw_series(std::iter::once(Circle::new(
                        (x, y),
                        6,
                        c.stroke_width(2),
                    )))?;
                }
                PointStyle::Adaptive => {
                    chart.draw_series(std::iter::once(Circle::new((x, y), 6, c.filled())))?;
                }
                PointStyle::Fixed => {
                    chart.draw_series(std::iter::once(TriangleMarker::new(
                        (x, y),
                        6,
                        c.filled(),
                    )))?;
                }
            }
            // The label beside its marker, not over it.
            chart.draw_series(std::iter::once(
                EmptyElement::at((x, y))
                    + Text::new(p.label.clone(), (8, -14), ("sans-serif", 13).into_font()),
            ))?;
        }
        Ok(())
    })
}

/// A learning-curve band over training seeds: each seed's greedy
/// validation RMSE (`seeds[k]`: `(timesteps, mean_final_rmse)`, thin), and
/// their mean with a band of +- one standard deviation (n - 1) at the
/// steps every seed reached (`ipp sweep report`'s figure per setting).
pub fn seed_band(path: &Path, title: &str, seeds: &[Vec<(f64, f64)>]) -> Result<(), EvalError> {
    let n = seeds.iter().map(Vec::len).min().unwrap_or(0);
    if n == 0 {
        return Err(err(path, "no validation points to plot"));
    }
    let band: Vec<(f64, f64, f64)> = (0..n)
        .map(|i| {
            let v: Vec<f64> = seeds.iter().map(|s| s[i].1).collect();
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let sd = if v.len() > 1 {
                (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
            } else {
                0.0
            };
            (seeds[0][i].0, m, sd)
        })
        .collect();
    let x1 = seeds
        .iter()
        .flat_map(|s| s.iter().map(|p| p.0))
        .fold(1.0, f64::max);
    let x1 = clamp_axis(x1);
    let (lo, hi) = bounds(
        seeds
            .iter()
            .flat_map(|s| s.iter().map(|p| p.1))
            .chain(band.iter().flat_map(|b| [b.1 - b.2, b.1 + b.2])),
    );
    atomic_png(path, (900, 520), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x1, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("environment steps")
            .y_desc("validation final RMSE (greedy)")
            .draw()?;
        let mut area: Vec<(f64, f64)> = band.iter().map(|b| (b.0, b.1 + b.2)).collect();
        area.extend(band.iter().rev().map(|b| (b.0, b.1 - b.2)));
        chart
            .draw_series(std::iter::once(Polygon::new(
                area,
                colour(0).mix(0.2).filled(),
            )))?
            .label(format!("mean +- sd over {} seeds", seeds.len()))
            .legend(|(x, y)| {
                Rectangle::new([(x, y - 5), (x + 18, y + 5)], colour(0).mix(0.2).filled())
            });
        for s in seeds {
            chart.draw_series(LineSeries::new(s.iter().copied(), RGBColor(170, 170, 170)))?;
        }
        chart.draw_series(LineSeries::new(
            band.iter().map(|b| (b.0, b.1)),
            colour(0).stroke_width(2),
        ))?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plotting_errors_read_as_the_os_message_and_axes_stay_finite() {
        let dump = r#"Drawing backend error: ImageError(IoError(Os { code: 28, kind: StorageFull, message: "No space left on device" }))"#;
        assert_eq!(plain(dump), "No space left on device");
        let custom = r#"ImageError(IoError(Custom { kind: Other, error: "disk quota exceeded" }))"#;
        assert_eq!(plain(custom), "disk quota exceeded");
        assert_eq!(plain("plain\ntext"), "plain text");
        let (lo, hi) = bounds([1.7e308, -1.7e308, f64::NAN, 0.5].into_iter());
        assert!(lo.is_finite() && hi.is_finite() && lo < hi && hi <= 2e12);
        assert_eq!(axis(f64::INFINITY, f64::INFINITY), (1e12, 1e12 + 1e-9));
    }
}
