//! `ipp compare`: one method of one evaluation against one method of
//! another, paired over the same (field, run) episodes: the comparison of
//! two settings that no single config holds (kriging with and without a
//! prior, say).

use std::collections::BTreeMap;

use crate::error::{ExperimentError, Result};

/// A method of an evaluation folder, `DIR:METHOD`.
#[derive(Clone, Debug, PartialEq)]
pub struct Side {
    /// The results folder (`ipp eval --out`).
    pub dir: std::path::PathBuf,
    /// The method's name in it.
    pub method: String,
}

impl std::str::FromStr for Side {
    type Err = String;
    /// `DIR:METHOD`: the first `:` after which the text before is a
    /// results folder (it holds `steps.csv`) splits, so that method names
    /// (and folder names) may hold `:`; where no prefix is such a folder,
    /// the last `:` splits (and reading it says what is missing).
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let splits = || {
            s.match_indices(':')
                .map(|(i, _)| (&s[..i], &s[i + 1..]))
                .filter(|(d, m)| !d.is_empty() && !m.is_empty())
        };
        let (d, m) = splits()
            .find(|(d, _)| std::path::Path::new(d).join("steps.csv").is_file())
            .or_else(|| splits().next_back())
            .ok_or_else(|| {
                format!("expected DIR:METHOD (e.g. results/prior/blocked-p3:LS-2), got {s:?}")
            })?;
        Ok(Side {
            dir: d.into(),
            method: m.into(),
        })
    }
}

/// The paired comparison.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// Episodes paired.
    pub pairs: usize,
    /// Mean final RMSE of each side.
    pub rmse: [f64; 2],
    /// Mean final distance of each side.
    pub distance: [f64; 2],
    /// Paired two-sided p-values of the final RMSE and distance.
    pub p_rmse: f64,
    /// See `p_rmse`.
    pub p_distance: f64,
    /// With held-out sensors in both (`motes_episodes.csv`): the mean final
    /// RMSE at their readings of each side and its paired p-value.
    pub motes: Option<([f64; 2], f64)>,
}

/// The final RMSE at the held-out sensors per (field, run) of `side`, from
/// `motes_episodes.csv` (`None` when the folder has none).
fn mote_finals(side: &Side) -> Result<Option<BTreeMap<(usize, usize), f64>>> {
    let path = side.dir.join("motes_episodes.csv");
    if !path.is_file() {
        return Ok(None);
    }
    let text = ipp_atomic::read_text(&path, ipp_atomic::MAX_DATA_FILE)
        .map_err(|e| ExperimentError::input(&path, format!("cannot read: {e}")))?;
    let mut out = BTreeMap::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 4 || f[0] != side.method {
            continue;
        }
        let bad = || {
            ExperimentError::input(
                &path,
                format!("line {}: expected method,field,run,mote_rmse", i + 1),
            )
        };
        let field: usize = f[1].parse().map_err(|_| bad())?;
        let run: usize = f[2].parse().map_err(|_| bad())?;
        let v: f64 = f[3]
            .parse()
            .ok()
            .filter(|x: &f64| x.is_finite())
            .ok_or_else(bad)?;
        out.insert((field, run), v);
    }
    Ok(Some(out))
}

/// (last step, its RMSE, its distance) per (field, run).
type Finals = BTreeMap<(usize, usize), (usize, f64, f64)>;

/// Final (rmse, distance) per (field, run) of `method` in `dir/steps.csv`.
fn finals(side: &Side) -> Result<Finals> {
    let path = side.dir.join("steps.csv");
    let text = ipp_atomic::read_text(&path, ipp_atomic::MAX_DATA_FILE)
        .map_err(|e| ExperimentError::input(&path, format!("cannot read: {e}")))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        header.iter().position(|h| *h == name).ok_or_else(|| {
            ExperimentError::input(
                &path,
                format!("no column `{name}` (not an ipp eval steps.csv)"),
            )
        })
    };
    let (cm, cf, cr, cs, ce, cd) = (
        col("method")?,
        col("field")?,
        col("run")?,
        col("step")?,
        col("rmse")?,
        col("distance")?,
    );
    let mut out = Finals::new();
    for (i, line) in lines.enumerate() {
        // Method names may hold commas only in quotes; ipp writes none.
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != header.len() || f[cm] != side.method {
            continue;
        }
        let bad = |what: &str| {
            ExperimentError::input(
                &path,
                format!("line {}: `{what}` is not a finite number", i + 2),
            )
        };
        let field: usize = f[cf].parse().map_err(|_| bad("field"))?;
        let run: usize = f[cr].parse().map_err(|_| bad("run"))?;
        let step: usize = f[cs].parse().map_err(|_| bad("step"))?;
        let finite = |x: f64| Some(x).filter(|x| x.is_finite());
        let rmse: f64 = f[ce]
            .parse()
            .ok()
            .and_then(finite)
            .ok_or_else(|| bad("rmse"))?;
        let dist: f64 = f[cd]
            .parse()
            .ok()
            .and_then(finite)
            .ok_or_else(|| bad("distance"))?;
        let e = out.entry((field, run)).or_insert((0, f64::NAN, f64::NAN));
        if step >= e.0 {
            *e = (step, rmse, dist);
        }
    }
    if out.is_empty() {
        return Err(ExperimentError::input(
            &path,
            format!("no episodes of method {:?}", side.method),
        ));
    }
    Ok(out)
}

/// Pairs `a` and `b` by (field, run); both must hold the same episodes.
pub fn compare(a: &Side, b: &Side) -> Result<Comparison> {
    let (fa, fb) = (finals(a)?, finals(b)?);
    if fa.keys().ne(fb.keys()) {
        return Err(ExperimentError::Input(format!(
            "{}:{} and {}:{} hold different (field, run) episodes ({} and {}): compare evaluations of the same fields and runs",
            a.dir.display(),
            a.method,
            b.dir.display(),
            b.method,
            fa.len(),
            fb.len()
        )));
    }
    let pick = |m: &Finals, k: usize| -> Vec<f64> {
        m.values().map(|v| if k == 0 { v.1 } else { v.2 }).collect()
    };
    let (ra, rb, da, db) = (pick(&fa, 0), pick(&fb, 0), pick(&fa, 1), pick(&fb, 1));
    use ipp_eval::stats::{TTest, mean, p_value};
    let motes = match (mote_finals(a)?, mote_finals(b)?) {
        (Some(ma), Some(mb)) if ma.keys().eq(fa.keys()) && mb.keys().eq(fb.keys()) => {
            let (xa, xb): (Vec<f64>, Vec<f64>) =
                (ma.into_values().collect(), mb.into_values().collect());
            Some(([mean(&xa), mean(&xb)], p_value(&xa, &xb, TTest::Paired)))
        }
        _ => None,
    };
    Ok(Comparison {
        pairs: ra.len(),
        rmse: [mean(&ra), mean(&rb)],
        distance: [mean(&da), mean(&db)],
        p_rmse: p_value(&ra, &rb, TTest::Paired),
        p_distance: p_value(&da, &db, TTest::Paired),
        motes,
    })
}

/// `ipp compare A B`'s lines: a sentence and a JSON last line.
pub fn run(a: &Side, b: &Side) -> Result<Vec<String>> {
    let c = compare(a, b)?;
    let name = |s: &Side| format!("{}:{}", s.dir.display(), s.method);
    // The t distribution's tail underflows to 0 far out.
    let p = |v: f64| {
        if v < 1e-16 {
            "< 1e-16".to_string()
        } else {
            format!("{v:.2e}")
        }
    };
    let pf = |v: f64| {
        if v < 1e-16 {
            p(v)
        } else {
            format!("= {}", p(v))
        }
    };
    let motes = c.motes.map_or(String::new(), |(m, pm)| {
        format!(
            "; at the held-out motes {:.4} vs {:.4} ({:+.1}%, paired p {})",
            m[0],
            m[1],
            100.0 * (m[0] / m[1] - 1.0),
            pf(pm)
        )
    });
    let mut json = serde_json::json!({
        "a": name(a), "b": name(b), "pairs": c.pairs,
        "rmse_a": c.rmse[0], "rmse_b": c.rmse[1], "p_rmse": c.p_rmse,
        "distance_a": c.distance[0], "distance_b": c.distance[1], "p_distance": c.p_distance,
    });
    if let Some((m, pm)) = c.motes {
        json["mote_rmse_a"] = m[0].into();
        json["mote_rmse_b"] = m[1].into();
        json["p_mote_rmse"] = pm.into();
    }
    Ok(vec![
        format!(
            "{} vs {}, {} paired episodes: final RMSE {:.4} vs {:.4} ({:+.1}%, paired p {}), distance {:.1} vs {:.1} (p {}){motes}",
            name(a),
            name(b),
            c.pairs,
            c.rmse[0],
            c.rmse[1],
            100.0 * (c.rmse[0] / c.rmse[1] - 1.0),
            if c.p_rmse < 1e-16 {
                p(c.p_rmse)
            } else {
                format!("= {}", p(c.p_rmse))
            },
            c.distance[0],
            c.distance[1],
            if c.p_distance < 1e-16 {
                p(c.p_distance)
            } else {
                format!("= {}", p(c.p_distance))
            }
        ),
        json.to_string(),
    ])
}
