//! PNG heatmaps of fields (plotters, bitmap backend, no fonts needed).

use std::path::Path;

use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

const CELL: u32 = 16;
const MARGIN: u32 = 12;
const BAR: u32 = 24;

/// Draws `field` (row-major `y * nx + x`, row 0 at the top) as a viridis
/// heatmap with a colour bar (low at the bottom) and the `sensors` (cell
/// coordinates) as white dots; written atomically.
pub fn heatmap(
    path: &Path,
    field: &[f64],
    nx: usize,
    ny: usize,
    sensors: &[[f64; 2]],
) -> anyhow::Result<()> {
    let (lo, hi) = field
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let span = if hi > lo { hi - lo } else { 1.0 };
    let w = MARGIN * 3 + CELL * nx as u32 + BAR;
    let h = MARGIN * 2 + CELL * ny as u32;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp{}.png", std::process::id()));
    let result = (|| -> anyhow::Result<()> {
        let root = BitMapBackend::new(&tmp, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let colour = |v: f64| ViridisRGB::get_color_normalized(((v - lo) / span) as f32, 0.0, 1.0);
        for y in 0..ny {
            for x in 0..nx {
                let (x0, y0) = (
                    (MARGIN + CELL * x as u32) as i32,
                    (MARGIN + CELL * y as u32) as i32,
                );
                root.draw(&Rectangle::new(
                    [(x0, y0), (x0 + CELL as i32, y0 + CELL as i32)],
                    colour(field[y * nx + x]).filled(),
                ))?;
            }
        }
        for s in sensors {
            let cx = MARGIN as f64 + (s[0] + 0.5) * CELL as f64;
            let cy = MARGIN as f64 + (s[1] + 0.5) * CELL as f64;
            root.draw(&Circle::new((cx as i32, cy as i32), 4, WHITE.filled()))?;
            root.draw(&Circle::new(
                (cx as i32, cy as i32),
                4,
                BLACK.stroke_width(1),
            ))?;
        }
        let bx = (MARGIN * 2 + CELL * nx as u32) as i32;
        let bh = CELL * ny as u32;
        for i in 0..bh {
            let v = lo + span * (1.0 - i as f64 / (bh - 1).max(1) as f64);
            let y = (MARGIN + i) as i32;
            root.draw(&Rectangle::new(
                [(bx, y), (bx + BAR as i32, y + 1)],
                colour(v).filled(),
            ))?;
        }
        root.present()?;
        Ok(())
    })();
    match result {
        Ok(()) => std::fs::rename(&tmp, path).map_err(Into::into),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}
