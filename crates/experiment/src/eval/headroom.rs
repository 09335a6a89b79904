//! The headroom report: every method's final RMSE and distance with
//! standard errors, against a reference and against the context-free
//! frontier interpolated at the method's distance.

use std::path::Path;

use ipp_eval::plots::{FrontierPoint, PointStyle};
use ipp_eval::report::{PerField, Report};
use ipp_eval::stats::{TTest, mean, p_value, sample_std};

use super::method::Role;
use crate::error::Result;

/// One row of `headroom.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct HeadroomRow {
    /// Method.
    pub method: String,
    /// What the row is.
    pub kind: RowKind,
    /// Mean over fields of the per-field mean final RMSE.
    pub rmse: f64,
    /// Its standard error over fields.
    pub rmse_se: f64,
    /// Mean final distance.
    pub distance: f64,
    /// Its standard error.
    pub distance_se: f64,
    /// Paired t-test of the per-field RMSE against the reference's.
    pub p_vs_reference: f64,
    /// The frontier's RMSE at this method's mean distance (linear between
    /// the two frontier points around it; the end point outside).
    pub frontier_rmse: f64,
    /// Paired t-test of the per-field RMSE against the frontier's
    /// per-field RMSE interpolated the same way.
    pub p_vs_frontier: f64,
    /// A group's members: the standard deviation across them of their mean
    /// RMSE and mean distance, and how many (`None` for a method's row).
    pub spread: Option<Spread>,
}

/// What a headroom row is; its name is the `kind` column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RowKind {
    /// A fixed planner (a baseline).
    Fixed,
    /// A context-free mixture of planners.
    Mixture,
    /// A point of the `cf-frontier`.
    Frontier,
    /// A trained policy.
    Policy,
    /// An adaptive method that needs no training (the belief rollout).
    Adaptive,
    /// A bound (an oracle that reads the truth).
    Bound,
    /// A `[[headroom.group]]` row.
    Group,
}

impl RowKind {
    /// Its name in the tables.
    pub fn name(self) -> &'static str {
        match self {
            RowKind::Fixed => "fixed",
            RowKind::Mixture => "mixture",
            RowKind::Frontier => "frontier",
            RowKind::Policy => "policy",
            RowKind::Adaptive => "adaptive",
            RowKind::Bound => "bound",
            RowKind::Group => "group",
        }
    }

    /// The kind of a method of role `role` (`frontier`: a point of the
    /// frontier).
    fn of(role: &Role, frontier: bool) -> RowKind {
        if frontier {
            return RowKind::Frontier;
        }
        match role {
            Role::Baseline => RowKind::Fixed,
            Role::Mixture | Role::ContextFree { .. } => RowKind::Mixture,
            Role::Policy { .. } => RowKind::Policy,
            Role::Adaptive => RowKind::Adaptive,
            Role::Oracle => RowKind::Bound,
        }
    }
}

/// The spread of a group's members (e.g. training seeds) around the group.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    /// Number of members.
    pub members: usize,
    /// Sample standard deviation of the members' mean final RMSE (0 for one).
    pub rmse_sd: f64,
    /// Sample standard deviation of their mean final distance (0 for one).
    pub distance_sd: f64,
}

fn se(v: &[f64]) -> f64 {
    sample_std(v) / (v.len() as f64).sqrt()
}

/// The rows: one per method, then one per group (`groups`: a name and its
/// members' method indices); `frontier` lists the indices of the
/// frontier's methods.
pub fn rows(
    report: &Report<'_>,
    roles: &[Role],
    reference: usize,
    frontier: &[usize],
    groups: &[(String, Vec<usize>)],
) -> Vec<HeadroomRow> {
    let PerField { rmse, distance } = report.per_field(report.budget);
    let mut front: Vec<usize> = frontier.to_vec();
    front.sort_by(|&a, &b| mean(&distance[a]).total_cmp(&mean(&distance[b])));
    let fd: Vec<f64> = front.iter().map(|&i| mean(&distance[i])).collect();
    // Weights of the frontier's points at distance d.
    let weights = |d: f64| -> Vec<(usize, f64)> {
        match fd.iter().position(|&x| x >= d) {
            Some(0) | None if fd.is_empty() => Vec::new(),
            Some(0) => vec![(front[0], 1.0)],
            None => vec![(front[front.len() - 1], 1.0)],
            Some(j) => {
                let w = (d - fd[j - 1]) / (fd[j] - fd[j - 1]).max(1e-12);
                vec![(front[j - 1], 1.0 - w), (front[j], w)]
            }
        }
    };
    let fields = rmse.first().map_or(0, Vec::len);
    let row = |method: String, kind: RowKind, r: &[f64], dist: &[f64], spread| {
        let d = mean(dist);
        let w = weights(d);
        let f: Vec<f64> = (0..fields)
            .map(|k| w.iter().map(|&(j, wj)| wj * rmse[j][k]).sum())
            .collect();
        HeadroomRow {
            method,
            kind,
            rmse: mean(r),
            rmse_se: se(r),
            distance: d,
            distance_se: se(dist),
            p_vs_reference: p_value(r, &rmse[reference], TTest::Paired),
            frontier_rmse: mean(&f),
            p_vs_frontier: p_value(r, &f, TTest::Paired),
            spread,
        }
    };
    let mut out: Vec<HeadroomRow> = report
        .methods
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let kind = RowKind::of(&roles[i], frontier.contains(&i));
            row(m.name.clone(), kind, &rmse[i], &distance[i], None)
        })
        .collect();
    for (name, members) in groups {
        let (r, d, spread) = group(members, &rmse, &distance);
        out.push(row(name.clone(), RowKind::Group, &r, &d, Some(spread)));
    }
    out
}

/// A group of `members` (method indices): field by field, the mean of the
/// members' per-field RMSE and distance, and the members' spread.
fn group(
    members: &[usize],
    rmse: &[Vec<f64>],
    distance: &[Vec<f64>],
) -> (Vec<f64>, Vec<f64>, Spread) {
    let fields = rmse.first().map_or(0, Vec::len);
    let n = members.len().max(1) as f64;
    let avg = |v: &[Vec<f64>]| -> Vec<f64> {
        (0..fields)
            .map(|k| members.iter().map(|&j| v[j][k]).sum::<f64>() / n)
            .collect()
    };
    let sd = |v: &[Vec<f64>]| {
        let means: Vec<f64> = members.iter().map(|&j| mean(&v[j])).collect();
        if means.len() < 2 {
            0.0
        } else {
            sample_std(&means)
        }
    };
    let spread = Spread {
        members: members.len(),
        rmse_sd: sd(rmse),
        distance_sd: sd(distance),
    };
    (avg(rmse), avg(distance), spread)
}

/// Writes `headroom.csv`, `headroom.md` and `fig_headroom.png` into `out`;
/// the figure leaves out the methods named in `hidden` (a group's members,
/// drawn as their group).
pub fn write(out: &Path, rows: &[HeadroomRow], reference: &str, hidden: &[&str]) -> Result<()> {
    // The group columns only when there are groups: a config without them
    // writes the tables it wrote before groups existed.
    let grouped = rows.iter().any(|r| r.spread.is_some());
    let mut csv = format!(
        "method,kind,rmse_mean,rmse_se,distance_mean,distance_se,p_rmse_vs_{reference},frontier_rmse_at_distance,p_rmse_vs_frontier{}\n",
        if grouped {
            ",members,rmse_sd_members,distance_sd_members"
        } else {
            ""
        }
    );
    let mut md = format!(
        "| method | kind | final RMSE (SE) | distance (SE) | p vs {reference} | CF frontier at that distance | p vs frontier |{}\n| --- | --- | --- | --- | --- | --- | --- |{}\n",
        if grouped {
            " members: sd of RMSE, distance |"
        } else {
            ""
        },
        if grouped { " --- |" } else { "" }
    );
    for r in rows {
        let (spread_csv, spread_md) = match (grouped, r.spread) {
            (false, _) => (String::new(), String::new()),
            (true, Some(s)) => (
                format!(",{},{},{}", s.members, s.rmse_sd, s.distance_sd),
                format!(" {}: {:.4}, {:.1} |", s.members, s.rmse_sd, s.distance_sd),
            ),
            (true, None) => (",,,".to_owned(), "  |".to_owned()),
        };
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{}{spread_csv}\n",
            r.method,
            r.kind.name(),
            r.rmse,
            r.rmse_se,
            r.distance,
            r.distance_se,
            r.p_vs_reference,
            r.frontier_rmse,
            r.p_vs_frontier
        ));
        md.push_str(&format!(
            "| {} | {} | {:.4} ({:.4}) | {:.1} ({:.1}) | {:.3} | {:.4} | {:.3} |{spread_md}\n",
            r.method,
            r.kind.name(),
            r.rmse,
            r.rmse_se,
            r.distance,
            r.distance_se,
            r.p_vs_reference,
            r.frontier_rmse,
            r.p_vs_frontier
        ));
    }
    ipp_eval::report::write(out, "headroom.csv", &csv)?;
    ipp_eval::report::write(out, "headroom.md", &md)?;
    figure(out, rows, hidden)
}

/// `fig_headroom.png`: the frontier as a line, every row not `hidden` as a
/// point with its standard errors (bounds open, adaptive filled).
fn figure(out: &Path, rows: &[HeadroomRow], hidden: &[&str]) -> Result<()> {
    let mut line: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.kind == RowKind::Frontier)
        .map(|r| (r.distance, r.rmse))
        .collect();
    line.sort_by(|a, b| a.0.total_cmp(&b.0));
    let points: Vec<FrontierPoint> = rows
        .iter()
        .filter(|r| !hidden.contains(&r.method.as_str()))
        .map(|r| FrontierPoint {
            label: r.method.clone(),
            distance: r.distance,
            distance_se: r.distance_se,
            rmse: r.rmse,
            rmse_se: r.rmse_se,
            style: match r.kind {
                RowKind::Bound => PointStyle::Bound,
                RowKind::Policy | RowKind::Adaptive | RowKind::Group => PointStyle::Adaptive,
                RowKind::Fixed | RowKind::Mixture | RowKind::Frontier => PointStyle::Fixed,
            },
        })
        .collect();
    ipp_eval::plots::frontier(
        &out.join("fig_headroom.png"),
        "Final RMSE against distance: CF frontier (line), bounds (open), adaptive (filled)",
        &line,
        &points,
    )?;
    Ok(())
}
