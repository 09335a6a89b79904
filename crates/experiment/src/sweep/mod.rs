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
use crate::train::RunFolder;

pub mod pool;
mod report;

pub use report::{ReportRow, report, report_with_test, write_test_config};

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
