//! Evaluation shards: `ipp eval --config C --shard K/N --out DIR_K` runs
//! the K-th of N disjoint parts of an evaluation's episodes and writes them
//! to `DIR_K/shard.json`; `ipp eval merge --out DIR DIR_1 ... DIR_N` checks
//! that the shards are the N parts of one config, puts their episodes
//! together and finishes the evaluation (the context-free baselines, which
//! need every episode of their policy, then the tables and figures), so
//! that `DIR` is byte-identical to `ipp eval --config C --out DIR`.
//!
//! Which episodes a shard runs: job `j` (the `j`-th (method, field, run) of
//! the methods that do not depend on other methods' results, in config
//! order) belongs to shard `j mod N + 1`, so every shard gets a share of
//! every method. Each episode's RNG is its own (seed, method, field, run),
//! so an episode gives the same result in any shard.
//!
//! `shard.json` records the config's path and SHA-256; merging re-reads the
//! config from that path (relative to the working folder, as `ipp eval`
//! read it) and refuses it if it changed. Episode values (RMSE, distance,
//! GS-TSP's rank percentile) are written as their IEEE-754 bit patterns
//! (`f64::to_bits`, a JSON integer), so they read back to the bit.

use std::path::{Path, PathBuf};

use ipp_eval::EpisodeResult;
use ipp_planners::{StepRecord, VisitOrigin};
use serde_json::{Value, json};

use super::plan::EvalPlan;
use crate::error::{ExperimentError, Result, as_input};

/// The file a shard folder holds.
pub const SHARD_FILE: &str = "shard.json";

/// The format tag of [`SHARD_FILE`].
pub const SHARD_FORMAT: &str = "ipp-eval-shard/1";

/// The most shards an evaluation is split into.
pub const MAX_SHARDS: usize = 10_000;

/// Part `index` (1-based) of `count`: `--shard K/N`.
///
/// ```
/// use ipp_experiment::eval::Shard;
/// let s: Shard = "2/3".parse().unwrap();
/// assert_eq!((s.index, s.count), (2, 3));
/// assert!("0/3".parse::<Shard>().is_err() && "4/3".parse::<Shard>().is_err());
/// ```
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Shard {
    /// K, from 1.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let bad = || format!("--shard {s:?}: expected K/N with 1 <= K <= N <= {MAX_SHARDS}");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index == 0 || index > count || count > MAX_SHARDS {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

fn sha_of(path: &Path) -> Result<String> {
    let bytes = ipp_atomic::read_bytes(path, ipp_atomic::MAX_SMALL_FILE)
        .map_err(|e| ExperimentError::input(path, format!("cannot read: {e}")))?;
    Ok(ipp_fields::dataset::sha256_hex(&bytes))
}

fn origin_json(o: &VisitOrigin) -> Value {
    match o {
        VisitOrigin::Seed => json!("seed"),
        VisitOrigin::Planned => json!("planned"),
        VisitOrigin::InitialRandom => json!("initial_random"),
        VisitOrigin::MaxKv { rank_percentile } => json!(["max_kv", rank_percentile.to_bits()]),
    }
}

/// An episode's calibration as shard JSON: every float as its bits.
fn calibration_json(c: &ipp_eval::Calibration) -> Value {
    json!({
        "z2": c.z2.iter().map(|z| z.to_bits()).collect::<Vec<_>>(),
        "z2_sum": c.z2_sum.to_bits(),
        "inside90": c.inside90,
        "sums": c.sums.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
    })
}

fn record_json(r: &StepRecord) -> Value {
    json!([
        r.step,
        r.cell.0,
        r.cell.1,
        r.rmse.to_bits(),
        r.distance.to_bits(),
        origin_json(&r.origin)
    ])
}

impl EvalPlan {
    /// Episodes shard `shard` runs.
    pub fn shard_episodes(&self, shard: Shard) -> usize {
        let jobs = self.phase1_jobs();
        (0..jobs)
            .filter(|j| j % shard.count + 1 == shard.index)
            .count()
    }

    /// Phase-1 jobs of the whole evaluation.
    fn phase1_jobs(&self) -> usize {
        self.phase1().len() * self.field_ids().len() * self.config().runs
    }

    /// Runs shard `shard`'s episodes (`progress` once per episode) and
    /// writes `out/shard.json` (the folder made if missing; it must be
    /// missing, empty or an earlier shard's; the file replaced
    /// atomically).
    pub fn run_shard(&self, shard: Shard, out: &Path, progress: &(dyn Fn() + Sync)) -> Result<()> {
        check_shard_folder(out)?;
        std::fs::create_dir_all(out).map_err(|e| ExperimentError::io(out, e))?;
        let _lock = ipp_atomic::FolderLock::acquire(out, "ipp eval --shard").map_err(as_input)?;
        ipp_atomic::check_target(&out.join(SHARD_FILE)).map_err(as_input)?;
        let n = shard.count;
        let results = self.run_phase1(progress, &|j| j % n + 1 == shard.index)?;
        let (fields, runs) = (self.field_ids().len(), self.config().runs);
        let episodes: Vec<Value> = results
            .iter()
            .map(|r| {
                json!({
                    "job": (r.method * fields + r.field) * runs + r.run,
                    "records": r.records.iter().map(record_json).collect::<Vec<_>>(),
                    "choices": r.choices,
                    "calibration": r.calibration.as_ref().map(calibration_json),
                    "mote_rmse": r.mote_rmse.map(f64::to_bits),
                })
            })
            .collect();
        let doc = json!({
            "format": SHARD_FORMAT,
            "config": self.path().to_string_lossy(),
            "config_sha256": sha_of(self.path())?,
            "shard": shard.index,
            "shards": shard.count,
            "jobs": self.phase1_jobs(),
            "methods": self.phase1().iter().map(|m| m.name.clone()).collect::<Vec<_>>(),
            "episodes": episodes,
        });
        std::fs::create_dir_all(out).map_err(|e| ExperimentError::io(out, e))?;
        let bytes = serde_json::to_vec(&doc).map_err(|e| ExperimentError::Input(e.to_string()))?;
        ipp_atomic::write(&out.join(SHARD_FILE), &bytes).map_err(as_input)?;
        Ok(())
    }
}

/// A shard folder may be written: missing, empty, or an earlier shard's
/// (it holds `shard.json`), as ipp_atomic decides for every output folder.
fn check_shard_folder(out: &Path) -> Result<()> {
    ipp_atomic::check_replaceable(out, SHARD_FILE)
        .map_err(|e| ExperimentError::Input(format!("--out {e}")))
}

/// One shard's file, read and checked.
struct ShardFile {
    path: PathBuf,
    doc: Value,
}

impl ShardFile {
    fn read(dir: &Path) -> Result<Self> {
        let path = dir.join(SHARD_FILE);
        let text = ipp_atomic::read_text(&path, ipp_atomic::MAX_DATA_FILE)
            .map_err(|e| ExperimentError::input(&path, format!("cannot read: {e}")))?;
        let doc: Value = serde_json::from_str(&text)
            .map_err(|e| ExperimentError::input(&path, format!("not JSON: {e}")))?;
        let f = ShardFile { path, doc };
        if f.doc["format"] != SHARD_FORMAT {
            return Err(f.bad("format", format!("expected {SHARD_FORMAT:?}")));
        }
        Ok(f)
    }

    fn bad(&self, field: &str, msg: impl std::fmt::Display) -> ExperimentError {
        ExperimentError::input(&self.path, format!("{field}: {msg}"))
    }

    fn str(&self, field: &str) -> Result<&str> {
        self.doc[field]
            .as_str()
            .ok_or_else(|| self.bad(field, "expected a string"))
    }

    fn uint(&self, v: &Value, field: &str) -> Result<usize> {
        v.as_u64()
            .and_then(|u| usize::try_from(u).ok())
            .ok_or_else(|| self.bad(field, "expected a non-negative integer"))
    }

    /// A float from its bit pattern.
    fn float(&self, v: &Value, field: &str) -> Result<f64> {
        v.as_u64()
            .map(f64::from_bits)
            .filter(|x| x.is_finite())
            .ok_or_else(|| self.bad(field, "expected the bits of a finite float (an integer)"))
    }

    /// An episode's calibration (absent or null: not kept, as in shards
    /// written before ipp kept it).
    fn calibration(&self, v: &Value) -> Result<Option<ipp_eval::Calibration>> {
        if v.is_null() {
            return Ok(None);
        }
        let field = "episodes[].calibration";
        let bits = |key: &str| -> Result<Vec<u64>> {
            v[key]
                .as_array()
                .ok_or_else(|| self.bad(field, format!("{key}: expected an array")))?
                .iter()
                .map(|x| {
                    x.as_u64()
                        .ok_or_else(|| self.bad(field, format!("{key}: expected integers")))
                })
                .collect()
        };
        let z2 = bits("z2")?
            .into_iter()
            .map(|b| {
                u32::try_from(b)
                    .map(f32::from_bits)
                    .map_err(|_| self.bad(field, "z2: expected the bits of f32s"))
            })
            .collect::<Result<Vec<f32>>>()?;
        let sums: [f64; 6] = bits("sums")?
            .into_iter()
            .map(f64::from_bits)
            .collect::<Vec<_>>()
            .try_into()
            .map_err(|_| self.bad(field, "sums: expected 6 numbers"))?;
        Ok(Some(ipp_eval::Calibration {
            z2,
            z2_sum: f64::from_bits(
                v["z2_sum"]
                    .as_u64()
                    .ok_or_else(|| self.bad(field, "z2_sum: expected the bits of a float"))?,
            ),
            inside90: self.uint(&v["inside90"], field)?,
            sums,
        }))
    }

    fn record(&self, v: &Value) -> Result<StepRecord> {
        let field = "episodes[].records[]";
        let a = v
            .as_array()
            .filter(|a| a.len() == 6)
            .ok_or_else(|| self.bad(field, "expected [step, x, y, rmse, distance, origin]"))?;
        let origin = match &a[5] {
            Value::String(s) if s == "seed" => VisitOrigin::Seed,
            Value::String(s) if s == "planned" => VisitOrigin::Planned,
            Value::String(s) if s == "initial_random" => VisitOrigin::InitialRandom,
            Value::Array(m) if m.len() == 2 && m[0] == "max_kv" => VisitOrigin::MaxKv {
                rank_percentile: self.float(&m[1], field)?,
            },
            _ => return Err(self.bad(field, "unknown origin")),
        };
        Ok(StepRecord {
            step: self.uint(&a[0], field)?,
            cell: (self.uint(&a[1], field)?, self.uint(&a[2], field)?),
            rmse: self.float(&a[3], field)?,
            distance: self.float(&a[4], field)?,
            origin,
        })
    }
}

/// Reads the shard folders `dirs`, checks that they are the N parts of one
/// evaluation (same config, unchanged since; every part once; every
/// episode once), and returns its plan and phase-1 episodes in job order,
/// for [`EvalPlan::merged`].
pub fn read_shards(dirs: &[PathBuf]) -> Result<(EvalPlan, Vec<EpisodeResult>)> {
    let files = dirs
        .iter()
        .map(|d| ShardFile::read(d))
        .collect::<Result<Vec<_>>>()?;
    let (config, count) = check_parts(&files)?;
    let plan = EvalPlan::load(&config)?;
    let names: Vec<String> = plan.phase1().iter().map(|m| m.name.clone()).collect();
    let (fields, runs) = (plan.field_ids().len(), plan.config().runs);
    let jobs = names.len() * fields * runs;
    let mut results: Vec<Option<EpisodeResult>> = (0..jobs).map(|_| None).collect();
    for f in &files {
        let theirs: Vec<&str> = f.doc["methods"]
            .as_array()
            .map(|a| a.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        if theirs != names || f.uint(&f.doc["jobs"], "jobs")? != jobs {
            return Err(f.bad("methods", "differ from the config's"));
        }
        let k = f.uint(&f.doc["shard"], "shard")?;
        let episodes = f.doc["episodes"]
            .as_array()
            .ok_or_else(|| f.bad("episodes", "expected an array"))?;
        for e in episodes {
            let j = f.uint(&e["job"], "episodes[].job")?;
            if j >= jobs || j % count + 1 != k {
                return Err(f.bad("episodes[].job", format!("{j} is not one of shard {k}'s")));
            }
            if results[j].is_some() {
                return Err(f.bad("episodes[].job", format!("{j} appears twice")));
            }
            let (records, choices) = f.episode(e, j, &plan)?;
            let calibration = f.calibration(&e["calibration"])?;
            let mote_rmse = match &e["mote_rmse"] {
                Value::Null => None,
                v => Some(f.float(v, "episodes[].mote_rmse")?),
            };
            results[j] = Some(EpisodeResult {
                method: j / (fields * runs),
                field: (j / runs) % fields,
                run: j % runs,
                records,
                choices,
                calibration,
                mote_rmse,
            });
        }
    }
    let results = results
        .into_iter()
        .enumerate()
        .map(|(j, r)| {
            r.ok_or_else(|| {
                ExperimentError::Input(format!(
                    "ipp eval merge: episode {j} (shard {}/{count}) is missing",
                    j % count + 1
                ))
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((plan, results))
}

/// Checks that `files` are the parts of one evaluation: the same config,
/// unchanged since (its SHA-256), the same count, every part once. Gives
/// the config's path and the count.
fn check_parts(files: &[ShardFile]) -> Result<(PathBuf, usize)> {
    let Some(first) = files.first() else {
        return Err(ExperimentError::Input(
            "ipp eval merge: no shard folders given".into(),
        ));
    };
    let config = PathBuf::from(first.str("config")?);
    let sha = first.str("config_sha256")?.to_string();
    let count = first.uint(&first.doc["shards"], "shards")?;
    // Every part must be given, so a count above the folders given is
    // refused before anything is allocated for it.
    if count == 0 {
        return Err(first.bad("shards", "expected at least 1"));
    }
    if count > files.len() {
        let given: std::collections::BTreeSet<usize> = files
            .iter()
            .filter_map(|f| f.doc["shard"].as_u64())
            .filter_map(|k| usize::try_from(k).ok())
            .collect();
        let k = (1..).find(|k| !given.contains(k)).unwrap_or(1);
        return Err(ExperimentError::Input(format!(
            "ipp eval merge: shard {k}/{count} is missing ({} shard folder(s) given)",
            files.len()
        )));
    }
    let mut seen = vec![None; count];
    for f in files {
        if f.str("config")? != first.str("config")? || f.str("config_sha256")? != sha {
            return Err(f.bad(
                "config",
                format!("another config than {}'s", first.path.display()),
            ));
        }
        if f.uint(&f.doc["shards"], "shards")? != count {
            return Err(f.bad(
                "shards",
                format!("expected {count}, as {}", first.path.display()),
            ));
        }
        let k = f.uint(&f.doc["shard"], "shard")?;
        match seen.get_mut(k.wrapping_sub(1)) {
            None => return Err(f.bad("shard", format!("{k} is not in 1..={count}"))),
            Some(Some(other)) => {
                return Err(f.bad("shard", format!("{k} is also {}", other)));
            }
            Some(slot) => *slot = Some(f.path.display().to_string()),
        }
    }
    if let Some(k) = seen.iter().position(Option::is_none) {
        return Err(ExperimentError::Input(format!(
            "ipp eval merge: shard {}/{count} is missing",
            k + 1
        )));
    }
    if sha_of(&config)? != sha {
        return Err(ExperimentError::input(
            &config,
            "changed since the shards ran (its SHA-256 differs); run them again",
        ));
    }
    Ok((config, count))
}

impl ShardFile {
    /// Episode `e` (job `j`) of this shard: its records (one per budget
    /// step, on the plan's grid) and the planner's choices.
    fn episode(
        &self,
        e: &Value,
        j: usize,
        plan: &EvalPlan,
    ) -> Result<(Vec<StepRecord>, Vec<usize>)> {
        let records = e["records"]
            .as_array()
            .ok_or_else(|| self.bad("episodes[].records", "expected an array"))?
            .iter()
            .map(|r| self.record(r))
            .collect::<Result<Vec<_>>>()?;
        let (nx, ny) = plan.grid_shape();
        let budget = plan.config().budget;
        if records.len() != budget {
            return Err(self.bad(
                "episodes[].records",
                format!(
                    "job {j}: {} records, expected the budget's {budget}",
                    records.len()
                ),
            ));
        }
        if let Some(r) = records.iter().find(|r| r.cell.0 >= nx || r.cell.1 >= ny) {
            return Err(self.bad(
                "episodes[].records",
                format!(
                    "job {j}: cell ({}, {}) is off the {nx} x {ny} grid",
                    r.cell.0, r.cell.1
                ),
            ));
        }
        let choices = e["choices"]
            .as_array()
            .ok_or_else(|| self.bad("episodes[].choices", "expected an array"))?
            .iter()
            .map(|c| self.uint(c, "episodes[].choices"))
            .collect::<Result<Vec<_>>>()?;
        Ok((records, choices))
    }
}

impl EvalPlan {
    /// The evaluation from phase 1's episodes read from shards (see
    /// [`read_shards`]): phase 2 runs here (`progress` once per episode),
    /// as in [`EvalPlan::run`].
    pub fn merged(
        &self,
        first: Vec<EpisodeResult>,
        progress: &(dyn Fn() + Sync),
    ) -> Result<super::Evaluation<'_>> {
        self.complete(first, progress)
    }

    /// Episodes [`EvalPlan::merged`] runs itself (the CF baselines').
    pub fn merge_episodes(&self) -> usize {
        self.episodes() - self.phase1_jobs()
    }
}
