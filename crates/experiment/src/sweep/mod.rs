//! Sweeps: one base train config and a grid of overrides, expanded to one
//! training run per point (`ipp sweep`), run on this machine or as a Slurm
//! array, and reported over the points (`ipp sweep report`).
//!
//! A sweep file:
//!
//! ```toml
//! base = "configs/rl/rl21.toml"     # a train config
//! out = "runs/sweeps/rl21-seeds"    # the sweep folder (default runs/sweeps/<file stem>)
//! [grid]                            # train-config keys by dotted path, each a list of values
//! "dqn.seed" = [0, 1, 2]
//! "reward.lambda" = [0.0, 0.002]
//! [slurm]                           # #SBATCH options of `--engine slurm` (optional)
//! time = "02:00:00"
//! cpus-per-task = 4
//! ```
//!
//! Points are the grid's Cartesian product, keys in alphabetical order
//! (the last varying fastest); a point is named by the values of the keys
//! that vary, `lambda-0.002_seed-1` (each key by its last segment, or the
//! whole dotted path where two keys share one; keys with one value apply
//! to every point and stay out of names). The sweep folder holds
//! `sweep.toml` (the sweep file as expanded), `configs/<point>.toml` (the
//! base config with the point's overrides, checked as a train config) and
//! the run folder `<point>/` of each point (`ipp train`'s). Preparing the
//! folder again is idempotent: the same points are kept, and a sweep file
//! or base config edited since is refused rather than mixed in.
//!
//! A point is *finished* when its run's `train.log` records `finished at`;
//! it *resumes* when its run folder holds a checkpoint, and starts (again,
//! in place) otherwise.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{ExperimentError, Result, as_input};
use crate::train::{RunFolder, ValidationRow};

pub mod pool;

/// The most points a sweep expands to.
pub const MAX_POINTS: usize = 10_000;

/// The longest point name (it names a folder and a config file).
pub const MAX_POINT_NAME: usize = 200;

/// Refuses text with control characters (a newline would start a line of
/// its own in a generated script or config).
fn no_control(path: &Path, what: &str, text: &str) -> Result<()> {
    if text.chars().any(char::is_control) {
        return Err(ExperimentError::input(
            path,
            format!("{what} {text:?}: control characters (a newline, a tab) are not allowed"),
        ));
    }
    Ok(())
}

/// A grid key: train-config keys (letters, digits, `_` and `-`) joined by
/// dots.
fn check_grid_key(path: &Path, key: &str) -> Result<()> {
    let ok = key.split('.').all(|seg| {
        !seg.is_empty()
            && seg
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
    });
    if !ok {
        return Err(ExperimentError::input(
            path,
            format!(
                "grid key {key:?}: expected a dotted train-config key (letters, digits, '_' and '-' between dots)"
            ),
        ));
    }
    Ok(())
}

/// A point name: one path component (no separator, not `.` or `..`), at
/// most [`MAX_POINT_NAME`] bytes.
fn check_point_name(path: &Path, name: &str) -> Result<()> {
    let one = Path::new(name).components().count() == 1
        && matches!(
            Path::new(name).components().next(),
            Some(std::path::Component::Normal(_))
        )
        && !name.contains(['/', '\\']);
    if !one || name.len() > MAX_POINT_NAME || name.chars().any(char::is_control) {
        return Err(ExperimentError::input(
            path,
            format!(
                "grid: the point name {name:?} is not a plain file name of at most {MAX_POINT_NAME} bytes; use fewer or shorter keys and values"
            ),
        ));
    }
    Ok(())
}

/// A `[slurm]` option: a key of letters, digits and `-` (an `sbatch` long
/// option), a string, integer, float or boolean value without control
/// characters.
fn check_slurm_option(path: &Path, key: &str, value: &toml::Value) -> Result<()> {
    let key_ok = key.starts_with(|c: char| c.is_ascii_alphabetic())
        && key.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-');
    if !key_ok {
        return Err(ExperimentError::input(
            path,
            format!("slurm key {key:?}: expected an sbatch option name (letters, digits and '-')"),
        ));
    }
    match value {
        toml::Value::String(v) => no_control(path, &format!("slurm.{key}"), v),
        toml::Value::Integer(_) | toml::Value::Float(_) | toml::Value::Boolean(_) => Ok(()),
        other => Err(ExperimentError::input(
            path,
            format!(
                "slurm.{key}: expected a string, number or boolean, got a {}",
                other.type_str()
            ),
        )),
    }
}

/// A sweep file (see the module docs).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepConfig {
    /// The base train config.
    pub base: PathBuf,
    /// The sweep folder.
    #[serde(default)]
    pub out: Option<PathBuf>,
    /// Dotted train-config key -> values.
    pub grid: BTreeMap<String, Vec<toml::Value>>,
    /// `#SBATCH` options (`--key=value`) of the Slurm engine.
    #[serde(default)]
    pub slurm: BTreeMap<String, toml::Value>,
}

/// One point of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// Its name (and folder name).
    pub name: String,
    /// Its overrides, in key order.
    pub overrides: Vec<(String, toml::Value)>,
    /// Its full train config (TOML).
    pub config: String,
}

impl Point {
    /// Its setting: the overrides but those of keys ending in `seed`
    /// (`key = value, ...`; empty when only seeds vary).
    pub fn setting(&self) -> String {
        self.overrides
            .iter()
            .filter(|(k, _)| !k.ends_with("seed"))
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// Where a point stands.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum PointState {
    /// Its run reached its total steps.
    Finished,
    /// Its run folder holds a checkpoint to resume from.
    Resume,
    /// Not started, or stopped before its first checkpoint.
    New,
}

impl PointState {
    /// Its name in the report (`finished`, `resume`, `new`).
    pub fn name(self) -> &'static str {
        match self {
            PointState::Finished => "finished",
            PointState::Resume => "resume",
            PointState::New => "new",
        }
    }
}

/// An expanded sweep.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The sweep file.
    pub path: PathBuf,
    /// Its contents.
    pub config: SweepConfig,
    /// Its points, in order.
    pub points: Vec<Point>,
}

fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Integer(i) => i.to_string(),
        toml::Value::Float(f) => format!("{f}"),
        toml::Value::Boolean(b) => b.to_string(),
        other => other.to_string(),
    }
}

fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '+') {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// Sets `value` at the dotted `key` of `table`, making missing tables.
fn set_path(
    table: &mut toml::Table,
    key: &str,
    value: toml::Value,
) -> std::result::Result<(), String> {
    let mut parts = key.split('.').peekable();
    let mut t = table;
    while let Some(part) = parts.next() {
        if part.is_empty() {
            return Err(format!("grid key {key:?}: empty segment"));
        }
        if parts.peek().is_none() {
            t.insert(part.to_string(), value);
            return Ok(());
        }
        let next = t
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = match next {
            toml::Value::Table(inner) => inner,
            _ => return Err(format!("grid key {key:?}: {part:?} is not a table")),
        };
    }
    Ok(())
}

/// Checks a sweep file's paths, `[slurm]` options and grid (dotted
/// train-config keys, each with values); gives its number of points, at
/// most [`MAX_POINTS`].
fn check_config(path: &Path, config: &SweepConfig) -> Result<usize> {
    no_control(path, "base", &config.base.to_string_lossy())?;
    if let Some(out) = &config.out {
        no_control(path, "out", &out.to_string_lossy())?;
    }
    for (k, v) in &config.slurm {
        check_slurm_option(path, k, v)?;
    }
    for k in config.grid.keys() {
        check_grid_key(path, k)?;
    }
    if config.grid.is_empty() {
        return Err(ExperimentError::input(
            path,
            "grid: expected at least one key",
        ));
    }
    let mut n = 1usize;
    for (k, vs) in &config.grid {
        if vs.is_empty() {
            return Err(ExperimentError::input(
                path,
                format!("grid.{k:?}: no values"),
            ));
        }
        n = n.saturating_mul(vs.len());
    }
    if n > MAX_POINTS {
        return Err(ExperimentError::input(
            path,
            format!("grid: {n} points, at most {MAX_POINTS}"),
        ));
    }
    Ok(n)
}

/// Point `i` of the grid (keys in order, the last varying fastest): the
/// base config with its overrides, named by the values of the keys that
/// vary (`shorts`: each key's name there).
fn expand_point(
    path: &Path,
    config: &SweepConfig,
    base: &toml::Table,
    shorts: &[String],
    i: usize,
) -> Result<Point> {
    let keys: Vec<&String> = config.grid.keys().collect();
    let mut rest = i;
    let mut picks = vec![0; keys.len()];
    for (j, k) in keys.iter().enumerate().rev() {
        let m = config.grid[*k].len();
        picks[j] = rest % m;
        rest /= m;
    }
    let mut table = base.clone();
    let mut overrides = Vec::new();
    let mut name = Vec::new();
    for (j, k) in keys.iter().enumerate() {
        let v = config.grid[*k][picks[j]].clone();
        set_path(&mut table, k, v.clone()).map_err(|e| ExperimentError::input(path, e))?;
        // Keys with one value are the same for every point: not in names.
        if config.grid[*k].len() > 1 {
            name.push(format!("{}-{}", shorts[j], sanitize(&value_text(&v))));
        }
        overrides.push(((*k).clone(), v));
    }
    let text = toml::to_string(&table).map_err(|e| ExperimentError::input(path, e))?;
    let header = format!(
        "# Point {i} of the sweep {} (base {}); overrides: {}\n",
        path.display(),
        config.base.display(),
        overrides
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let name = if name.is_empty() {
        format!("point-{i}")
    } else {
        name.join("_")
    };
    check_point_name(path, &name)?;
    Ok(Point {
        name,
        overrides,
        config: header + &text,
    })
}

impl Sweep {
    /// Reads and expands the sweep file at `path`; every point's config is
    /// checked as a train config (its dataset included). Errors name the
    /// file and the key.
    pub fn load(path: &Path) -> Result<Self> {
        no_control(path, "the sweep file's path", &path.to_string_lossy())?;
        let config: SweepConfig = crate::read_toml(path)?;
        let n = check_config(path, &config)?;
        let base_text =
            ipp_atomic::read_text(&config.base, ipp_atomic::MAX_SMALL_FILE).map_err(|e| {
                ExperimentError::input(path, format!("base {}: {e}", config.base.display()))
            })?;
        let base: toml::Table = crate::parse_toml(&base_text, &config.base)?;
        // Each key's name in point names: its last segment, or the whole
        // dotted path where two keys share one.
        let keys: Vec<&String> = config.grid.keys().collect();
        let short = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
        let shorts: Vec<String> = keys
            .iter()
            .map(|k| {
                let s = short(k);
                if keys.iter().filter(|o| short(o) == s).count() > 1 {
                    k.replace('.', "-")
                } else {
                    s
                }
            })
            .collect();
        let points = (0..n)
            .map(|i| expand_point(path, &config, &base, &shorts, i))
            .collect::<Result<Vec<_>>>()?;
        let mut names: Vec<&str> = points.iter().map(|p| p.name.as_str()).collect();
        names.sort_unstable();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(ExperimentError::input(
                path,
                format!(
                    "grid: two points are both named {:?}; give distinct values",
                    w[0]
                ),
            ));
        }
        Ok(Sweep {
            path: path.to_path_buf(),
            config,
            points,
        })
    }

    /// The sweep folder: `out` if given, else the file's `out`, else
    /// `runs/sweeps/<file stem>`.
    pub fn folder(&self, out: Option<&Path>) -> PathBuf {
        out.map(Path::to_path_buf)
            .or_else(|| self.config.out.clone())
            .unwrap_or_else(|| {
                PathBuf::from("runs/sweeps").join(
                    self.path
                        .file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_else(|| "sweep".into()),
                )
            })
    }

    /// The config file of point `i` in the sweep folder `dir`.
    pub fn point_config(dir: &Path, point: &Point) -> PathBuf {
        dir.join("configs").join(format!("{}.toml", point.name))
    }

    /// Writes the sweep folder `dir` (`sweep.toml`, every point's config;
    /// each config is checked as a train config) or checks that an earlier
    /// one holds this very sweep; returns where each point stands.
    pub fn prepare(&self, dir: &Path) -> Result<Vec<PointState>> {
        let configs = dir.join("configs");
        std::fs::create_dir_all(&configs).map_err(|e| ExperimentError::io(&configs, e))?;
        let listing: String = self
            .points
            .iter()
            .map(|p| format!("{}\t{}\n", p.name, p.setting()))
            .collect();
        let stamp = dir.join("points.txt");
        match ipp_atomic::read_text(&stamp, ipp_atomic::MAX_SMALL_FILE) {
            Ok(old) if old != listing => {
                return Err(ExperimentError::input(
                    &stamp,
                    "another sweep's points: this folder holds a different sweep; give another --out",
                ));
            }
            Ok(_) => {}
            Err(_) => ipp_atomic::write(&stamp, listing.as_bytes()).map_err(as_input)?,
        }
        for p in &self.points {
            let file = Self::point_config(dir, p);
            match ipp_atomic::read_text(&file, ipp_atomic::MAX_SMALL_FILE) {
                Ok(old) if old == p.config => {}
                Ok(_) => {
                    return Err(ExperimentError::input(
                        &file,
                        "differs from what the sweep (or its base config) gives now; \
                         the sweep file or base was edited since the folder was made",
                    ));
                }
                Err(_) => ipp_atomic::write(&file, p.config.as_bytes()).map_err(as_input)?,
            }
            crate::train::check(&file)?;
        }
        Ok(self
            .points
            .iter()
            .map(|p| point_state(&dir.join(&p.name)))
            .collect())
    }

    /// The `sbatch` script of the Slurm engine: one array task per point,
    /// each `ipp sweep point` (start or resume, checkpoint on SIGTERM),
    /// requeued on preemption; `exe` is the `ipp` binary, `root` the folder
    /// the tasks run in.
    pub fn slurm_script(&self, dir: &Path, exe: &Path, root: &Path) -> String {
        let mut s = String::from("#!/bin/bash\n");
        let name = self
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "sweep".into());
        s += &format!("#SBATCH --job-name=ipp-{}\n", sanitize(&name));
        s += &format!(
            "#SBATCH --array=0-{}\n",
            self.points.len().saturating_sub(1)
        );
        let abs = if dir.is_absolute() {
            dir.to_path_buf()
        } else {
            root.join(dir)
        };
        s += &format!("#SBATCH --output={}/logs/%A_%a.out\n", abs.display());
        s += "#SBATCH --open-mode=append\n#SBATCH --requeue\n#SBATCH --signal=B:TERM@120\n";
        for (k, v) in &self.config.slurm {
            s += &format!("#SBATCH --{k}={}\n", value_text(v));
        }
        s += &format!(
            "# Generated by `ipp sweep --engine slurm` from {}: task i trains point i\n\
             # (start or resume); on SIGTERM (preemption, --signal) it checkpoints\n\
             # and exits, and the requeued task resumes it.\n\
             set -euo pipefail\ncd {}\nexec {} sweep point --config {} --out {} --index \"$SLURM_ARRAY_TASK_ID\"\n",
            self.path.display(),
            shell_quote(root),
            shell_quote(exe),
            shell_quote(&self.path),
            shell_quote(dir),
        );
        s
    }
}

impl Sweep {
    /// Writes [`Sweep::slurm_script`] to `dir/sweep.sbatch` (and makes
    /// `dir/logs/`); returns the script's path.
    pub fn write_slurm_script(&self, dir: &Path, exe: &Path, root: &Path) -> Result<PathBuf> {
        // Every path the script names, on a line of its own or quoted.
        for (what, p) in [
            ("--out", dir),
            ("the ipp binary", exe),
            ("the working folder", root),
        ] {
            no_control(&self.path, what, &p.to_string_lossy())?;
        }
        let logs = dir.join("logs");
        std::fs::create_dir_all(&logs).map_err(|e| ExperimentError::io(&logs, e))?;
        let script = dir.join("sweep.sbatch");
        ipp_atomic::write(&script, self.slurm_script(dir, exe, root).as_bytes())
            .map_err(as_input)?;
        Ok(script)
    }
}

/// The steps the train config at `config` trains (`dqn.total_timesteps`;
/// 100 000 if it cannot be read), for a progress bar.
pub fn total_steps(config: &Path) -> u64 {
    ipp_atomic::read_text(config, ipp_atomic::MAX_SMALL_FILE)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .and_then(|t| t.get("dqn")?.get("total_timesteps")?.as_integer())
        .and_then(|v| u64::try_from(v).ok())
        .unwrap_or(100_000)
}

/// `s` as one CSV field: quoted, with its quotes doubled (RFC 4180).
fn csv_field(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

fn shell_quote(p: &Path) -> String {
    let s = p.to_string_lossy();
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// Where the run folder `run` stands.
pub fn point_state(run: &Path) -> PointState {
    let folder = RunFolder::new(run);
    if !folder.holds_run() {
        return PointState::New;
    }
    let log = ipp_atomic::read_text(&run.join("train.log"), ipp_atomic::MAX_DATA_FILE)
        .unwrap_or_default();
    if log.lines().any(|l| l.contains("] finished at ")) {
        PointState::Finished
    } else if run.join("latest").exists() {
        PointState::Resume
    } else {
        // Stopped before its first checkpoint: started again in place.
        PointState::New
    }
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
