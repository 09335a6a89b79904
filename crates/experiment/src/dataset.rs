//! Dataset builds from configs (`configs/dataset/`): the Intel Lab fields
//! and synthetic fields in, dataset folders out; and a field's summary.
//!
//! Paths in configs are relative to the current directory (run from the
//! repository root, as the README does). Unknown config keys are errors.

use std::path::{Path, PathBuf};

use ipp_fields::dataset::{Meta, RandomSplit};
use ipp_fields::intel::{self, LabGrid, Mapping, ProcessedFiles};
use ipp_fields::split::{Split, SplitKind};
use ipp_fields::synth::{self, SynthSpec};
use ipp_fields::{Dataset, FieldStats, FieldsError};
use ipp_geostat::{ModelKind, Variogram};
use serde::Deserialize;
use serde_json::json;

use crate::error::{ExperimentError, Result};

fn input(e: FieldsError) -> ExperimentError {
    match e {
        FieldsError::Kriging { .. } => ExperimentError::Fields(e),
        other => ExperimentError::Input(other.to_string()),
    }
}

/// `[split]` of a config.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitConfig {
    /// `"random"` (default, as the paper) or `"blocked"`.
    #[serde(default = "default_kind")]
    pub default: SplitKind,
    /// Seed of the random split.
    pub seed: u64,
    /// Training instances (default: half).
    pub n_train: Option<usize>,
}

fn default_kind() -> SplitKind {
    SplitKind::Random
}

impl SplitConfig {
    fn meta(&self, n: usize) -> Result<Meta> {
        let n_train = self.n_train.unwrap_or(n / 2);
        let random = Split::random(n, n_train, self.seed).map_err(input)?;
        let blocked = Split::blocked(n, n_train).map_err(input)?;
        Ok(Meta::new(
            self.default,
            RandomSplit {
                seed: self.seed,
                train: random.train,
                test: random.test,
            },
            blocked,
        ))
    }
}

/// `[grid]` of a config.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridConfig {
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
}

/// The most cells a dataset's grid may have (256 x 256).
pub const MAX_GRID_CELLS: usize = 1 << 16;

/// The most values (fields x cells) a synthetic dataset may hold (1 GB of
/// float64).
pub const MAX_VALUES: usize = 1 << 27;

impl GridConfig {
    /// Both sides positive and at most [`MAX_GRID_CELLS`] cells, checked
    /// without overflow.
    fn check(&self, config: &Path) -> Result<()> {
        let cells = self.nx.checked_mul(self.ny);
        if self.nx == 0 || self.ny == 0 || cells.is_none_or(|c| c > MAX_GRID_CELLS) {
            return Err(ExperimentError::input(
                config,
                format!(
                    "[grid] {} x {}: expected positive sides and at most {MAX_GRID_CELLS} cells",
                    self.nx, self.ny
                ),
            ));
        }
        Ok(())
    }
}

/// `configs/dataset/intel-lab.toml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntelConfig {
    /// Where the data comes from.
    pub source: SourceConfig,
    /// The cell grid.
    pub grid: GridConfig,
    /// Splits.
    pub split: SplitConfig,
    /// Motes held out of the grids, their readings kept to score maps.
    pub holdout: Option<HoldoutConfig>,
}

/// `holdout = { motes = K, seed = S }` (K of the kept motes drawn by
/// `StdRng(S)`) or `holdout = { ids = [..] }` (those motes).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HoldoutConfig {
    /// How many motes to draw.
    pub motes: Option<usize>,
    /// The draw's seed (with `motes`).
    pub seed: Option<u64>,
    /// The motes, by id (instead of `motes` and `seed`).
    pub ids: Option<Vec<u32>>,
}

/// The fewest motes a holdout leaves to krige the grids from.
pub const MIN_KEPT_MOTES: usize = 10;

impl HoldoutConfig {
    /// The held-out rows of `ids` (the source's motes, in row order),
    /// ascending, and how they were chosen; errors name the key.
    fn rows(&self, ids: &[u32], config: &Path) -> Result<(Vec<usize>, serde_json::Value)> {
        let bad = |m: String| ExperimentError::input(config, format!("holdout: {m}"));
        let most = ids.len().saturating_sub(MIN_KEPT_MOTES);
        let (mut rows, chosen) = match (self.motes, self.seed, &self.ids) {
            (Some(k), Some(seed), None) => {
                if k == 0 || k > most {
                    return Err(bad(format!(
                        "motes = {k}: expected 1 to {most} (the source has {} motes; at least {MIN_KEPT_MOTES} stay for the grids)",
                        ids.len()
                    )));
                }
                use rand::SeedableRng as _;
                let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
                let rows = rand::seq::index::sample(&mut rng, ids.len(), k).into_vec();
                (
                    rows,
                    json!({"motes": k, "seed": seed, "how": "k of the source's motes (in row order) drawn by rand::seq::index::sample with StdRng(seed)"}),
                )
            }
            (None, None, Some(list)) => {
                let mut rows = Vec::with_capacity(list.len());
                for id in list {
                    let r = ids.iter().position(|m| m == id).ok_or_else(|| {
                        bad(format!("ids: mote {id} is not among the source's motes"))
                    })?;
                    if rows.contains(&r) {
                        return Err(bad(format!("ids: mote {id} is listed twice")));
                    }
                    rows.push(r);
                }
                if rows.is_empty() || rows.len() > most {
                    return Err(bad(format!(
                        "ids: {} motes, expected 1 to {most} (at least {MIN_KEPT_MOTES} stay for the grids)",
                        rows.len()
                    )));
                }
                (rows, json!({"given": true}))
            }
            _ => {
                return Err(bad(
                    "expected { motes = K, seed = S } or { ids = [..] }".to_string()
                ));
            }
        };
        rows.sort_unstable();
        Ok((rows, chosen))
    }
}

/// `[source]` of the Intel Lab config.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SourceConfig {
    /// `"processed"` (the 50-sensor CSV files) or `"raw"` (a `data.txt` log).
    pub kind: SourceKind,
    /// `mote_locs.txt`.
    pub mote_locations: PathBuf,
    /// Folder of the four processed CSV files (kind = "processed").
    pub dir: Option<PathBuf>,
    /// The raw log (kind = "raw").
    pub log: Option<PathBuf>,
    /// Motes left out (default 16, 17, 21, 44 for the processed files).
    pub dropped_motes: Option<Vec<u32>>,
    /// Raw logs: drop motes with readings in fewer than this fraction of
    /// the 30-minute windows (default 0.5).
    pub min_coverage: Option<f64>,
}

/// The two sources.
#[derive(Copy, Clone, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SourceKind {
    /// The pre-processed 50-sensor files.
    Processed,
    /// The raw per-reading log.
    Raw,
}

fn file_entry(path: &Path) -> Result<serde_json::Value> {
    let bytes = ipp_atomic::read_bytes(path, ipp_atomic::MAX_DATA_FILE)
        .map_err(|e| ExperimentError::Input(format!("{}: cannot read: {e}", path.display())))?;
    Ok(json!({
        "path": path.to_string_lossy(),
        "bytes": bytes.len(),
        "sha256": ipp_fields::dataset::sha256_hex(&bytes),
    }))
}

/// What a source gives: the snapshots, the row-to-mote mapping (for
/// `meta.json`), the sensors' positions and the files read (with their
/// checksums).
struct Source {
    snapshots: intel::Snapshots,
    mapping: serde_json::Value,
    /// The motes' ids, in row order.
    ids: Vec<u32>,
    positions: Vec<[f64; 2]>,
    files: Vec<serde_json::Value>,
}

/// Reads the config's `[source]`.
fn read_source(
    src: &SourceConfig,
    config: &Path,
    locations: &std::collections::BTreeMap<u32, [f64; 2]>,
) -> Result<Source> {
    match src.kind {
        SourceKind::Processed => read_processed_source(src, config, locations),
        SourceKind::Raw => read_raw_source(src, config, locations),
    }
}

/// The `[source]` key `key` missing for its kind.
fn missing(src: &SourceConfig, config: &Path, key: &str) -> ExperimentError {
    ExperimentError::Input(format!(
        "{}: [source] {key} is required for kind = {:?}",
        config.display(),
        src.kind
    ))
}

/// A `kind = "processed"` source: the processed CSVs of `dir`, their rows
/// mapped to motes by spatial consistency.
fn read_processed_source(
    src: &SourceConfig,
    config: &Path,
    locations: &std::collections::BTreeMap<u32, [f64; 2]>,
) -> Result<Source> {
    if src.log.is_some() || src.min_coverage.is_some() {
        return Err(ExperimentError::Input(format!(
            "{}: [source] log and min_coverage apply to kind = \"raw\" only",
            config.display()
        )));
    }
    let dir = src
        .dir
        .as_ref()
        .ok_or_else(|| missing(src, config, "dir"))?;
    let files = ProcessedFiles::in_dir(dir);
    let (snaps, rows) = intel::read_processed(&files).map_err(input)?;
    let dropped = src
        .dropped_motes
        .clone()
        .unwrap_or(intel::DEFAULT_DROPPED.to_vec());
    let mapping = Mapping::in_id_order(
        locations,
        &src.mote_locations,
        &dropped,
        rows,
        &files.temperature_train,
    )
    .map_err(input)?;
    let m = json!({
        "rows": "data row i is the i-th mote id in ascending order, leaving out the dropped motes",
        "inferred": true,
        "note": "the source does not record which row is which mote; inferred from spatial consistency (see datasets/intel-lab/raw/PROVENANCE.md)",
        "dropped_motes": mapping.dropped,
        "mote_ids": mapping.mote_ids,
    });
    let entries = files
        .all()
        .iter()
        .map(|p| file_entry(p))
        .collect::<Result<Vec<_>>>()?;
    Ok(Source {
        snapshots: snaps,
        mapping: m,
        ids: mapping.mote_ids,
        positions: mapping.positions,
        files: entries,
    })
}

/// A `kind = "raw"` source: the raw log, averaged per 30-minute window.
fn read_raw_source(
    src: &SourceConfig,
    config: &Path,
    locations: &std::collections::BTreeMap<u32, [f64; 2]>,
) -> Result<Source> {
    if src.dir.is_some() {
        return Err(ExperimentError::Input(format!(
            "{}: [source] dir applies to kind = \"processed\" only",
            config.display()
        )));
    }
    let log = src
        .log
        .as_ref()
        .ok_or_else(|| missing(src, config, "log"))?;
    let dropped = src.dropped_motes.clone().unwrap_or_default();
    let raw = intel::read_raw_log(log, locations, &dropped, src.min_coverage.unwrap_or(0.5))
        .map_err(input)?;
    let m = json!({
        "rows": "data row i is the i-th kept mote id in ascending order",
        "inferred": false,
        "kept_motes": raw.kept_motes,
        "dropped_motes": raw.dropped_motes,
        "skipped_lines": raw.skipped_lines,
        "windows_seen": raw.windows_seen,
        "windows_kept": raw.snapshots.labels.len(),
    });
    let positions = raw.kept_motes.iter().map(|id| locations[id]).collect();
    Ok(Source {
        snapshots: raw.snapshots,
        mapping: m,
        ids: raw.kept_motes,
        positions,
        files: vec![file_entry(log)?],
    })
}

/// `ipp dataset build`: the Intel Lab fields of the config at `config`
/// into the dataset folder `out`; returns the line to print.
pub fn build(config: &Path, out: &Path) -> Result<String> {
    let cfg: IntelConfig = crate::read_toml(config)?;
    cfg.grid.check(config)?;
    let src = &cfg.source;
    let locations = intel::read_mote_locations(&src.mote_locations).map_err(input)?;
    let Source {
        snapshots,
        mapping: mapping_json,
        ids,
        positions,
        mut files,
    } = read_source(src, config, &locations)?;
    let (positions, snapshots, held) =
        hold_out(cfg.holdout.as_ref(), &ids, positions, snapshots, config)?;
    files.push(file_entry(&src.mote_locations)?);
    // The grid spans every mote of the location file, so it does not move
    // with the drop set (1.29 m x 0.97 m cells for the lab's 54 motes).
    let all_motes: Vec<[f64; 2]> = locations.values().copied().collect();
    let lab = LabGrid::over(&all_motes, cfg.grid.nx, cfg.grid.ny).map_err(input)?;
    let n = snapshots.temperature.len();
    let (temperature, tv) =
        intel::krige_snapshots(&positions, &snapshots.temperature, &lab.grid, "temperature")
            .map_err(input)?;
    let (humidity, hv) =
        intel::krige_snapshots(&positions, &snapshots.humidity, &lab.grid, "humidity")
            .map_err(input)?;
    let mut ds =
        Dataset::new(n, cfg.grid.nx, cfg.grid.ny, temperature, Some(humidity)).map_err(input)?;
    let mut meta = cfg.split.meta(n)?;
    if let Some((h, chosen)) = held {
        ds = ds
            .with_holdout(h.ids.len(), h.temperature, Some(h.humidity))
            .map_err(input)?;
        meta.holdout = Some(ipp_fields::dataset::Holdout {
            ids: h.ids,
            chosen,
            positions: h.positions.iter().map(|p| lab.to_cell(*p)).collect(),
        });
    }
    let params = |v: &[Variogram]| v.iter().map(|v| v.params().0).collect::<Vec<_>>();
    meta.source = json!({
        "dataset": "Intel Berkeley Research Lab, 54 motes, 28 Feb - 5 Apr 2004",
        "kind": match src.kind { SourceKind::Processed => "processed 50-sensor x 30-minute files", SourceKind::Raw => "raw data.txt log" },
        "files": files,
    });
    meta.mapping = mapping_json;
    meta.method = json!({
        "kriging": "Ordinary Kriging (ipp-geostat), spherical variogram fitted per snapshot and attribute as PyKrige 1.7.3 fits it (6 lags, soft-L1)",
        "instances": "instance k is snapshot k in time order (processed: the train-file columns, then the test-file columns)",
        "grid": {
            "cell": "cell (x, y) is the lab point (xmin + x dx, ymin + y dy), metres, over the bounding box of every mote in the location file",
            "bbox_m": {"xmin": lab.bbox[0], "xmax": lab.bbox[1], "ymin": lab.bbox[2], "ymax": lab.bbox[3]},
            "cell_m": {"dx": lab.cell[0], "dy": lab.cell[1]},
        },
        "labels": snapshots.labels,
        "variograms": {"model": "spherical", "params": "[psill, range (m), nugget]", "temperature": params(&tv), "humidity": params(&hv)},
    });
    meta.sensors = positions.iter().map(|p| lab.to_cell(*p)).collect();
    ds.save(out, &mut meta).map_err(input)?;
    let t = FieldStats::of(ds.temperature());
    Ok(format!(
        "{}: {n} instances of {} x {} cells, temperature {:.2}..{:.2} C, split {:?} ({} train / {} test)",
        out.display(),
        cfg.grid.nx,
        cfg.grid.ny,
        t.min,
        t.max,
        meta.split,
        meta.train.len(),
        meta.test.len()
    ))
}

/// The motes the grids are kriged from (positions, snapshots) and, given a
/// `holdout`, the held-out ones and how they were chosen.
#[allow(clippy::type_complexity)]
fn hold_out(
    holdout: Option<&HoldoutConfig>,
    ids: &[u32],
    positions: Vec<[f64; 2]>,
    snapshots: intel::Snapshots,
    config: &Path,
) -> Result<(
    Vec<[f64; 2]>,
    intel::Snapshots,
    Option<(HeldOut, serde_json::Value)>,
)> {
    let Some(h) = holdout else {
        return Ok((positions, snapshots, None));
    };
    let (rows, chosen) = h.rows(ids, config)?;
    let kept = |i: usize| !rows.contains(&i);
    let keep = |v: &Vec<f64>| -> Vec<f64> {
        v.iter()
            .enumerate()
            .filter(|&(i, _)| kept(i))
            .map(|(_, x)| *x)
            .collect()
    };
    let held = |s: &[Vec<f64>]| -> Vec<f64> {
        s.iter().flat_map(|v| rows.iter().map(|&r| v[r])).collect()
    };
    let out = HeldOut {
        ids: rows.iter().map(|&r| ids[r]).collect(),
        positions: rows.iter().map(|&r| positions[r]).collect(),
        temperature: held(&snapshots.temperature),
        humidity: held(&snapshots.humidity),
    };
    let kept_snapshots = intel::Snapshots {
        temperature: snapshots.temperature.iter().map(keep).collect(),
        humidity: snapshots.humidity.iter().map(keep).collect(),
        labels: snapshots.labels,
    };
    let kept_positions = positions
        .into_iter()
        .enumerate()
        .filter(|&(i, _)| kept(i))
        .map(|(_, p)| p)
        .collect();
    Ok((kept_positions, kept_snapshots, Some((out, chosen))))
}

/// The held-out motes of a source: their ids, lab positions and readings,
/// row-major `[snapshot][held-out mote]`.
struct HeldOut {
    ids: Vec<u32>,
    positions: Vec<[f64; 2]>,
    temperature: Vec<f64>,
    humidity: Vec<f64>,
}

/// `configs/dataset/synth.toml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SynthConfig {
    /// Number of fields.
    pub n: usize,
    /// Cell grid.
    pub grid: GridConfig,
    /// Mean of every cell.
    pub mean: f64,
    /// Seed of the fields.
    pub seed: u64,
    /// The model, as `{ model = "spherical", psill = .., range = .., nugget = .. }`.
    pub variogram: toml::Table,
    /// Splits.
    pub split: SplitConfig,
}

fn variogram_from(table: &toml::Table, path: &Path) -> Result<Variogram> {
    let bad = |m: String| -> ExperimentError {
        ExperimentError::Input(format!("{}: [variogram] {m}", path.display()))
    };
    let model = table
        .get("model")
        .and_then(|v| v.as_str())
        .ok_or_else(|| bad("model: expected a string (spherical, exponential, gaussian)".into()))?;
    let kind: ModelKind = model.parse().map_err(|e| bad(format!("model: {e}")))?;
    let names: Vec<&str> = kind.params().iter().map(|p| p.name()).collect();
    if let Some(k) = table
        .keys()
        .find(|k| *k != "model" && !names.contains(&k.as_str()))
    {
        return Err(bad(format!(
            "unknown key `{k}`, the {kind} model takes {}",
            names.join(", ")
        )));
    }
    let mut p = Vec::new();
    for name in &names {
        let v = table
            .get(*name)
            .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
            .ok_or_else(|| bad(format!("{name}: expected a number")))?;
        p.push(v);
    }
    kind.with_params(&p).map_err(|e| bad(e.to_string()))
}

/// `ipp dataset synth`: seeded Gaussian random fields of the config at
/// `config` into `out`; returns the line to print.
pub fn synth(config: &Path, out: &Path) -> Result<String> {
    let cfg: SynthConfig = crate::read_toml(config)?;
    cfg.grid.check(config)?;
    let values = cfg.n.checked_mul(cfg.grid.nx * cfg.grid.ny);
    if cfg.n == 0 || values.is_none_or(|v| v > MAX_VALUES) {
        return Err(ExperimentError::input(
            config,
            format!(
                "n = {}: expected 1 or more fields of at most {MAX_VALUES} values in all",
                cfg.n
            ),
        ));
    }
    let variogram = variogram_from(&cfg.variogram, config)?;
    let spec = SynthSpec {
        n: cfg.n,
        nx: cfg.grid.nx,
        ny: cfg.grid.ny,
        mean: cfg.mean,
        variogram,
        seed: cfg.seed,
    };
    let data = synth::generate(&spec)
        .map_err(|e| ExperimentError::Input(format!("{}: {e}", config.display())))?;
    let ds = Dataset::new(cfg.n, cfg.grid.nx, cfg.grid.ny, data, None).map_err(input)?;
    let mut meta = cfg.split.meta(cfg.n)?;
    meta.source =
        json!({"dataset": "synthetic Gaussian random fields", "config": config.to_string_lossy()});
    meta.mapping = serde_json::Value::Null;
    meta.method = json!({
        "generator": "mean + L e, L L^T the cell covariance (psill + nugget - gamma(h)), e standard normal from StdRng(seed); cells 1 apart",
        "mean": cfg.mean,
        "seed": cfg.seed,
        "variogram": {"model": variogram.kind().name(), "params": variogram.params().0[..variogram.kind().params().len()].to_vec()},
    });
    ds.save(out, &mut meta).map_err(input)?;
    let s = FieldStats::of(ds.temperature());
    Ok(format!(
        "{}: {} synthetic fields of {} x {} cells, values {:.3}..{:.3}",
        out.display(),
        cfg.n,
        cfg.grid.nx,
        cfg.grid.ny,
        s.min,
        s.max
    ))
}

/// Checks a `--png` path before any work: a `.png` name in a folder that
/// exists, not a device or a symlink.
fn check_png(png: &Path) -> Result<()> {
    if !png
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        return Err(ExperimentError::input(
            png,
            "--png: expected a file name ending in .png",
        ));
    }
    let parent = match png.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(ExperimentError::input(
            png,
            format!("--png: the folder {} does not exist", parent.display()),
        ));
    }
    ipp_atomic::check_target(png).map_err(|e| ExperimentError::Input(e.to_string()))
}

/// `ipp dataset show`: a field's statistics (the lines to print), and its
/// heatmap drawn to `png` when given.
pub fn show(dir: &Path, instance: usize, png: Option<&Path>) -> Result<Vec<String>> {
    if let Some(png) = png {
        check_png(png)?;
    }
    let mut lines = Vec::new();
    let (ds, meta) = Dataset::load(dir).map_err(input)?;
    if instance >= ds.len() {
        return Err(ExperimentError::Input(format!(
            "--instance {instance}: {} has instances 0..{}",
            dir.display(),
            ds.len().saturating_sub(1)
        )));
    }
    let split = if meta.train.contains(&instance) {
        "train"
    } else {
        "test"
    };
    lines.push(format!(
        "{} instance {instance} ({split} in the {:?} split)",
        dir.display(),
        meta.split
    ));
    for attr in ipp_fields::Attribute::ALL {
        if let Some(f) = ds.attribute_field(attr, instance) {
            let s = FieldStats::of(f);
            lines.push(format!(
                "  {attr}: min {:.3}, max {:.3}, mean {:.3}, std {:.3} over {} x {} cells",
                s.min,
                s.max,
                s.mean,
                s.std,
                ds.nx(),
                ds.ny()
            ));
        }
    }
    if let Some(png) = png {
        let field = ds.field(instance).unwrap_or_default();
        let s = FieldStats::of(field);
        let title = format!(
            "{} instance {instance}: temperature, mean {:.2}, std {:.2} (dots: sensors)",
            dir.display(),
            s.mean,
            s.std
        );
        ipp_eval::plots::field_heatmap(png, field, ds.nx(), ds.ny(), &meta.sensors, &title, "")?;
        lines.push(format!("  heatmap: {}", png.display()));
    }
    Ok(lines)
}
