//! `ipp frontiers`: several evaluations in one figure of final RMSE against
//! distance, one colour each (one belief each, say): the CF frontier of
//! each (its `CF p=...` methods) as a line, and chosen methods as points.

use std::path::{Path, PathBuf};

use ipp_eval::plots::FrontierSeries;

use crate::error::{ExperimentError, Result};

/// A results folder and its legend label, `DIR:LABEL`.
#[derive(Clone, Debug, PartialEq)]
pub struct Labelled {
    /// The results folder (`ipp eval --out`).
    pub dir: PathBuf,
    /// Its label in the legend.
    pub label: String,
}

impl std::str::FromStr for Labelled {
    type Err = String;
    /// `DIR:LABEL`, split at the last `:`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.rsplit_once(':') {
            Some((d, l)) if !d.is_empty() && !l.is_empty() => Ok(Labelled {
                dir: d.into(),
                label: l.into(),
            }),
            _ => Err(format!(
                "expected DIR:LABEL (e.g. results/belief/blocked-learned:learned), got {s:?}"
            )),
        }
    }
}

/// The (method, distance, RMSE) rows of `dir/summary.csv`.
fn summary(dir: &Path) -> Result<Vec<(String, f64, f64)>> {
    let path = dir.join("summary.csv");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| ExperimentError::input(&path, format!("cannot read: {e}")))?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        head.iter()
            .position(|h| *h == name)
            .ok_or_else(|| ExperimentError::input(&path, format!("no column {name:?}")))
    };
    let (m, r, d) = (col("method")?, col("rmse_mean")?, col("distance_mean")?);
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let num = |k: usize| {
                cells
                    .get(k)
                    .and_then(|c| c.parse::<f64>().ok())
                    .ok_or_else(|| ExperimentError::input(&path, format!("a bad row: {l:?}")))
            };
            Ok((cells.get(m).unwrap_or(&"").to_string(), num(d)?, num(r)?))
        })
        .collect()
}

/// Draws `sides` into the PNG `out`: each one's `CF p=...` methods as its
/// line and its `methods` (those it has) as points. Gives the lines to
/// print: the file written.
pub fn run(sides: &[Labelled], methods: &[String], out: &Path) -> Result<Vec<String>> {
    if sides.is_empty() {
        return Err(ExperimentError::Input(
            "expected at least one DIR:LABEL".into(),
        ));
    }
    let mut series = Vec::with_capacity(sides.len());
    for s in sides {
        let rows = summary(&s.dir)?;
        let line = rows
            .iter()
            .filter(|(m, _, _)| m.starts_with("CF p="))
            .map(|&(_, d, r)| (d, r))
            .collect();
        let points = rows
            .into_iter()
            .filter(|(m, _, _)| methods.contains(m))
            .collect();
        series.push(FrontierSeries {
            label: s.label.clone(),
            line,
            points,
        });
    }
    ipp_eval::plots::frontiers(&series, out)?;
    Ok(vec![format!("{}", out.display())])
}
