//! `ipp sweep report`: the sweep folder's points (their state and last
//! validation) as `report.csv`, `report_settings.csv` and `report.md` with
//! a learning-curve figure per setting, and with `--test` the test-split
//! evaluation of every finished point's model.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{PointState, point_state};
use crate::error::{ExperimentError, Result, as_input};
use crate::train::{RunFolder, ValidationRow};

/// `s` as one CSV field: quoted, with its quotes doubled (RFC 4180).
fn csv_field(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

/// One row of a sweep report: a point's final validation.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportRow {
    /// The point.
    pub point: String,
    /// Its setting: the overrides but the seeds (`key = value, ...`).
    pub setting: String,
    /// Where it stands.
    pub state: PointState,
    /// Steps of its last validation.
    pub timesteps: u64,
    /// Its last validation's mean final RMSE.
    pub final_rmse: f64,
    /// Its last validation's mean final distance.
    pub final_distance: f64,
}

/// The points of the sweep folder `dir` (its `points.txt`): name and
/// setting of each, in order.
fn read_points(dir: &Path) -> Result<Vec<(String, String)>> {
    let stamp = dir.join("points.txt");
    let listing = ipp_atomic::read_text(&stamp, 64 << 20).map_err(|e| {
        ExperimentError::input(
            &stamp,
            format!("cannot read ({e}); is this a sweep folder?"),
        )
    })?;
    Ok(listing
        .lines()
        .map(|l| {
            let (n, s) = l.split_once('\t').unwrap_or((l, ""));
            (n.to_string(), s.to_string())
        })
        .collect())
}

/// Validation curves per setting: each point's (timesteps, validation
/// final RMSE).
type Curves = BTreeMap<String, Vec<Vec<(f64, f64)>>>;

/// The report's row of every point of the sweep folder `dir` (its state
/// and last validation), and the validation curves per setting.
fn report_rows(dir: &Path) -> Result<(Vec<ReportRow>, Curves)> {
    let points = read_points(dir)?;
    let mut rows = Vec::new();
    let mut curves = Curves::new();
    for (name, setting) in &points {
        let run = dir.join(name);
        let state = point_state(&run);
        let folder = RunFolder::new(&run);
        let validation = if state == PointState::New || !run.join("validation.csv").is_file() {
            Vec::new()
        } else {
            folder.read_rows::<ValidationRow>("validation.csv")?
        };
        if !validation.is_empty() {
            curves.entry(setting.to_string()).or_default().push(
                validation
                    .iter()
                    .map(|v| (v.timesteps as f64, v.mean_final_rmse))
                    .collect(),
            );
        }
        let last = validation.last().copied();
        rows.push(ReportRow {
            point: name.to_string(),
            setting: setting.to_string(),
            state,
            timesteps: last.as_ref().map_or(0, |r| r.timesteps),
            final_rmse: last.as_ref().map_or(f64::NAN, |r| r.mean_final_rmse),
            final_distance: last.as_ref().map_or(f64::NAN, |r| r.mean_final_distance),
        });
    }
    Ok((rows, curves))
}

/// The report of the sweep folder `dir`: each point's last validation (the
/// final weights', the shipped policies' selection rule), and per setting
/// (the overrides but the keys ending in `seed`) the mean and standard
/// deviation (n - 1) across seeds. Writes `dir/report.csv`,
/// `dir/report_settings.csv`, `dir/report.md` and a learning-curve band
/// figure per setting (`dir/report_curve_<k>.png`, k in setting order);
/// returns the Markdown.
pub fn report(dir: &Path) -> Result<String> {
    let (rows, curves) = report_rows(dir)?;
    let mut csv = String::from("point,setting,state,timesteps,final_rmse,final_distance\n");
    let mut md = format!(
        "# Sweep {}\n\n| point | state | steps | validation final RMSE | distance |\n| --- | --- | --- | --- | --- |\n",
        dir.display()
    );
    for r in &rows {
        let state = r.state.name();
        csv += &format!(
            "{},{},{state},{},{},{}\n",
            r.point,
            csv_field(&r.setting),
            r.timesteps,
            r.final_rmse,
            r.final_distance
        );
        md += &format!(
            "| {} | {state} | {} | {:.4} | {:.1} |\n",
            r.point, r.timesteps, r.final_rmse, r.final_distance
        );
    }
    md += "\nPer setting, across seeds (mean +- standard deviation; finished points only):\n\n\
           | setting | seeds | validation final RMSE | distance |\n| --- | --- | --- | --- |\n";
    let mut settings: Vec<&str> = rows.iter().map(|r| r.setting.as_str()).collect();
    settings.dedup();
    settings.sort_unstable();
    settings.dedup();
    let mut summary = String::from("setting,seeds,rmse_mean,rmse_std,distance_mean,distance_std\n");
    for s in settings {
        let done: Vec<&ReportRow> = rows
            .iter()
            .filter(|r| r.setting == s && r.state == PointState::Finished)
            .collect();
        let (rm, rs) = mean_std(done.iter().map(|r| r.final_rmse));
        let (dm, ds) = mean_std(done.iter().map(|r| r.final_distance));
        let label = if s.is_empty() { "(all)" } else { s };
        md += &format!(
            "| {label} | {} | {rm:.4} +- {rs:.4} | {dm:.1} +- {ds:.1} |\n",
            done.len()
        );
        summary += &format!("{},{},{rm},{rs},{dm},{ds}\n", csv_field(label), done.len());
    }
    md += "\nLearning curves per setting (validation final RMSE, mean +- sd across seeds):\n\n";
    for (i, (setting, seeds)) in curves.iter().enumerate() {
        let file = format!("report_curve_{i}.png");
        let label = if setting.is_empty() { "(all)" } else { setting };
        ipp_eval::plots::seed_band(&dir.join(&file), label, seeds)?;
        md += &format!("- {label}: `{file}`\n");
    }
    ipp_atomic::write(&dir.join("report.csv"), csv.as_bytes()).map_err(as_input)?;
    ipp_atomic::write(&dir.join("report_settings.csv"), summary.as_bytes()).map_err(as_input)?;
    ipp_atomic::write(&dir.join("report.md"), md.as_bytes()).map_err(as_input)?;
    Ok(md)
}

fn mean_std(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = v.collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let s = if v.len() > 1 {
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (m, s)
}

/// The test-split evaluation of a sweep folder's finished points
/// (`ipp sweep report DIR --test`): writes `dir/test.toml`, an eval config
/// over the base config's dataset, split, budget, seeds and prior, with the
/// LS planner of each action and every finished point's final weights
/// (`kind = "rl"`, named by the point), 3 runs per test field; the caller
/// runs it into `dir/test/` ([`crate::eval::EvalPlan`]) before
/// [`report_with_test`].
pub fn write_test_config(dir: &Path) -> Result<PathBuf> {
    let points = read_points(dir)?;
    let names: Vec<&str> = points.iter().map(|(n, _)| n.as_str()).collect();
    let Some(first) = names.first() else {
        return Err(ExperimentError::input(&dir.join("points.txt"), "no points"));
    };
    let cfg_path = dir.join("configs").join(format!("{first}.toml"));
    let text = ipp_atomic::read_text(&cfg_path, ipp_atomic::MAX_SMALL_FILE)
        .map_err(|e| ExperimentError::io(&cfg_path, e))?;
    let base: toml::Table = crate::parse_toml(&text, &cfg_path)?;
    let mut eval = toml::Table::new();
    for key in ["dataset", "split", "budget", "seeds", "prior"] {
        if let Some(v) = base.get(key) {
            eval.insert(key.into(), v.clone());
        }
    }
    eval.insert("fields".into(), "test".into());
    eval.insert("runs".into(), 3.into());
    eval.insert("seed".into(), 0.into());
    let mut methods = Vec::new();
    let mut references = Vec::new();
    for a in base
        .get("actions")
        .and_then(|a| a.as_array())
        .cloned()
        .unwrap_or_default()
    {
        let r = a
            .as_float()
            .or_else(|| a.as_integer().map(|i| i as f64))
            .unwrap_or(1.0);
        let mut m = toml::Table::new();
        m.insert("name".into(), format!("LS-{r}").into());
        references.push(toml::Value::from(format!("LS-{r}")));
        m.insert("kind".into(), "ls".into());
        m.insert("r".into(), r.into());
        methods.push(toml::Value::Table(m));
    }
    let mut any = false;
    for n in &names {
        if point_state(&dir.join(n)) != PointState::Finished {
            continue;
        }
        any = true;
        let mut m = toml::Table::new();
        m.insert("name".into(), (*n).into());
        m.insert("kind".into(), "rl".into());
        m.insert(
            "weights".into(),
            dir.join(n)
                .join("model.bpk")
                .to_string_lossy()
                .into_owned()
                .into(),
        );
        methods.push(toml::Value::Table(m));
    }
    if !any {
        return Err(ExperimentError::input(dir, "no finished point to test"));
    }
    eval.insert("references".into(), toml::Value::Array(references));
    eval.insert("method".into(), toml::Value::Array(methods));
    let out = dir.join("test.toml");
    let text = toml::to_string(&eval).map_err(|e| ExperimentError::input(&out, e))?;
    let text = format!(
        "# The test split of the sweep's finished points (ipp sweep report --test): final weights.\n{text}"
    );
    ipp_atomic::write(&out, text.as_bytes()).map_err(as_input)?;
    Ok(out)
}

/// [`report`], then the test results (`dir/test/summary.csv`, written by
/// the evaluation of [`write_test_config`]): per point and per setting
/// (mean +- sd across seeds), appended to `report.md` and written to
/// `report_test.csv`.
pub fn report_with_test(dir: &Path) -> Result<String> {
    let mut md = report(dir)?;
    let summary_path = dir.join("test").join("summary.csv");
    let summary = ipp_atomic::read_text(&summary_path, ipp_atomic::MAX_DATA_FILE)
        .map_err(|e| ExperimentError::io(&summary_path, e))?;
    let mut by_method: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    for line in summary.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        if let (Some(name), Some(r), Some(d)) = (f.first(), f.get(3), f.get(5)) {
            by_method.insert(
                (*name).to_string(),
                (r.parse().unwrap_or(f64::NAN), d.parse().unwrap_or(f64::NAN)),
            );
        }
    }
    let points = read_points(dir)?;
    let mut settings: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    let mut csv = String::from("point,setting,test_rmse,test_distance\n");
    md += "\nTest split (3 runs per field; final weights):\n\n| point or planner | test final RMSE | distance |\n| --- | --- | --- |\n";
    for (name, (r, d)) in &by_method {
        if !points.iter().any(|(n, _)| n == name) {
            md += &format!("| {name} | {r:.4} | {d:.1} |\n");
        }
    }
    for (name, setting) in &points {
        if let Some(&(r, d)) = by_method.get(name) {
            md += &format!("| {name} | {r:.4} | {d:.1} |\n");
            csv += &format!("{name},{},{r},{d}\n", csv_field(setting));
            settings
                .entry(setting.to_string())
                .or_default()
                .push((r, d));
        }
    }
    md += "\n| setting | seeds | test final RMSE | distance |\n| --- | --- | --- | --- |\n";
    for (setting, v) in &settings {
        let (rm, rs) = mean_std(v.iter().map(|x| x.0));
        let (dm, ds) = mean_std(v.iter().map(|x| x.1));
        let label = if setting.is_empty() { "(all)" } else { setting };
        md += &format!(
            "| {label} | {} | {rm:.4} +- {rs:.4} | {dm:.1} +- {ds:.1} |\n",
            v.len()
        );
    }
    ipp_atomic::write(&dir.join("report_test.csv"), csv.as_bytes()).map_err(as_input)?;
    ipp_atomic::write(&dir.join("report.md"), md.as_bytes()).map_err(as_input)?;
    Ok(md)
}
