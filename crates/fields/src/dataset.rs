//! A dataset of fields and its on-disk format.
//!
//! A dataset folder holds
//!
//! * `temperature.npy` and, when present, `humidity.npy`: little-endian
//!   float64 arrays of shape `[n, ny, nx]` in C order, so that
//!   `np.load("temperature.npy")[k, y, x]` is cell `(x, y)` of instance `k`;
//! * `meta.json`: [`Meta`], the splits, where the data came from, how it
//!   was made, and the SHA-256 of each array file.
//!
//! [`Dataset::save`] writes every file to a temporary name first and renames
//! them into place only when all are written, so an interrupted or failed
//! build never leaves a mixture of old and new files.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::error::FieldsError;
use crate::split::{Split, SplitKind};

/// The attributes a dataset can hold, in file order (their names).
pub const ATTRIBUTES: [&str; 2] = [Attribute::Temperature.name(), Attribute::Humidity.name()];

/// An attribute a dataset can hold: the field an evaluation maps. In
/// configs and `meta.json` its lowercase name (`"temperature"`, the
/// default, or `"humidity"`).
///
/// ```
/// use ipp_fields::Attribute;
/// assert_eq!("humidity".parse::<Attribute>().unwrap(), Attribute::Humidity);
/// assert_eq!(Attribute::default().name(), "temperature");
/// assert_eq!(
///     "pressure".parse::<Attribute>().unwrap_err().to_string(),
///     "attribute = \"pressure\", expected one of temperature, humidity"
/// );
/// ```
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Attribute {
    /// Temperature (C), the paper's.
    #[default]
    Temperature,
    /// Relative humidity (%).
    Humidity,
}

impl Attribute {
    /// Every attribute, in file order.
    pub const ALL: [Attribute; 2] = [Attribute::Temperature, Attribute::Humidity];

    /// Its name in a dataset (`temperature.npy`, ...) and in configs.
    pub const fn name(self) -> &'static str {
        match self {
            Attribute::Temperature => "temperature",
            Attribute::Humidity => "humidity",
        }
    }
}

impl std::str::FromStr for Attribute {
    type Err = FieldsError;
    fn from_str(s: &str) -> Result<Self, FieldsError> {
        Attribute::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .ok_or_else(|| {
                FieldsError::Setting(format!(
                    "attribute = {s:?}, expected one of {}",
                    ATTRIBUTES.join(", ")
                ))
            })
    }
}

impl std::fmt::Display for Attribute {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The keys of `meta.json`'s `source` (what the Intel Lab builder and the
/// synthetic generator record).
const SOURCE_KEYS: [&str; 4] = ["dataset", "kind", "files", "config"];

/// The most bytes an `.npy` file of a dataset may hold beyond its values
/// (the format's header).
const NPY_HEADER_MAX: u64 = 1 << 16;

/// `meta.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Meta {
    /// Format tag, `"ipp-fields/1"`.
    pub format: String,
    /// Number of instances.
    pub n_instances: usize,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Attribute files present (`"temperature"`, `"humidity"`).
    pub attributes: Vec<String>,
    /// Which split `train`/`test` are.
    pub split: SplitKind,
    /// Training instances of the default split.
    pub train: Vec<usize>,
    /// Test instances of the default split.
    pub test: Vec<usize>,
    /// The seeded random split and its seed.
    pub random_split: RandomSplit,
    /// The time-blocked split (first instances train).
    pub blocked_split: Split,
    /// Where the data came from (files and their SHA-256, ...).
    pub source: serde_json::Value,
    /// How rows were matched to sensors, when that applies.
    pub mapping: serde_json::Value,
    /// How the fields were made.
    pub method: serde_json::Value,
    /// Sensor positions in cell coordinates (x, y), when the fields come
    /// from sensors; drawn by `ipp dataset show`.
    pub sensors: Vec<[f64; 2]>,
    /// SHA-256 (hex) of each array file.
    pub checksums: BTreeMap<String, String>,
    /// Sensors held out of the grids, whose readings score maps
    /// (`holdout_<attribute>.npy`); absent for a dataset built from every
    /// sensor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub holdout: Option<Holdout>,
}

/// Sensors held out of a dataset's grids: the grids are kriged from the
/// other sensors, and each held-out sensor's reading per instance and
/// attribute is kept in `holdout_<attribute>.npy` (shape `[n, k]`,
/// column `j` the sensor `ids[j]`), to score maps at real readings no
/// grid has seen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Holdout {
    /// The held-out sensors' ids, ascending.
    pub ids: Vec<u32>,
    /// How they were chosen (`{"motes": K, "seed": S}`: K drawn at random
    /// from the kept sensors by `StdRng(S)`; `{"given": true}`: listed).
    pub chosen: serde_json::Value,
    /// Their positions in cell coordinates (x, y), in the order of `ids`.
    pub positions: Vec<[f64; 2]>,
}

/// The file of the held-out readings of `attribute`.
pub fn holdout_file(attribute: &str) -> String {
    format!("holdout_{attribute}.npy")
}

/// A random split with the seed that made it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RandomSplit {
    /// Seed of the `StdRng` that shuffled the instances.
    pub seed: u64,
    /// Training instances.
    pub train: Vec<usize>,
    /// Test instances.
    pub test: Vec<usize>,
}

/// `n` fields of `ny x nx` cells, one or two attributes.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    n: usize,
    nx: usize,
    ny: usize,
    temperature: Vec<f64>,
    humidity: Option<Vec<f64>>,
    holdout: Option<HeldOut>,
}

/// The held-out sensors' readings, row-major `[instance][sensor]`.
#[derive(Clone, Debug, PartialEq)]
struct HeldOut {
    k: usize,
    temperature: Vec<f64>,
    humidity: Option<Vec<f64>>,
}

/// Summary statistics of one field (population standard deviation).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct FieldStats {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Mean.
    pub mean: f64,
    /// Standard deviation (divisor n).
    pub std: f64,
}

impl FieldStats {
    /// Statistics of `values` (non-empty).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len().max(1) as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        FieldStats {
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            mean,
            std: var.sqrt(),
        }
    }
}

impl Dataset {
    /// A dataset from row-major data `[k][y][x]` (length `n * ny * nx`
    /// each); every value must be finite.
    pub fn new(
        n: usize,
        nx: usize,
        ny: usize,
        temperature: Vec<f64>,
        humidity: Option<Vec<f64>>,
    ) -> Result<Self, FieldsError> {
        let len = n
            .checked_mul(nx)
            .and_then(|v| v.checked_mul(ny))
            .ok_or_else(|| FieldsError::Setting("dataset shape overflows".into()))?;
        for (name, data) in [
            ("temperature", Some(&temperature)),
            ("humidity", humidity.as_ref()),
        ] {
            if let Some(d) = data {
                check_values(name, d, Some(len), &format!("shape [{n}, {ny}, {nx}]"))?;
            }
        }
        Ok(Dataset {
            n,
            nx,
            ny,
            temperature,
            humidity,
            holdout: None,
        })
    }

    /// This dataset with the readings of `k` held-out sensors, row-major
    /// `[instance][sensor]` (`n * k` finite values each; humidity exactly
    /// when the dataset has it). Their ids and positions go in
    /// [`Meta::holdout`].
    ///
    /// ```
    /// use ipp_fields::{Attribute, Dataset};
    /// let ds = Dataset::new(2, 2, 1, vec![20.0, 21.0, 22.0, 23.0], None)?
    ///     .with_holdout(1, vec![20.4, 22.6], None)?;
    /// assert_eq!(ds.holdout_readings(Attribute::Temperature, 1), Some(&[22.6][..]));
    /// # Ok::<(), ipp_fields::FieldsError>(())
    /// ```
    pub fn with_holdout(
        mut self,
        k: usize,
        temperature: Vec<f64>,
        humidity: Option<Vec<f64>>,
    ) -> Result<Self, FieldsError> {
        if k == 0 {
            return Err(FieldsError::Setting("holdout: no sensors".into()));
        }
        if humidity.is_some() != self.humidity.is_some() {
            return Err(FieldsError::Setting(
                "holdout: humidity readings exactly when the dataset has humidity".into(),
            ));
        }
        for (name, data) in [
            ("temperature", Some(&temperature)),
            ("humidity", humidity.as_ref()),
        ] {
            if let Some(d) = data {
                let shape = format!("{} instances x {k} sensors", self.n);
                check_values(&format!("holdout {name}"), d, self.n.checked_mul(k), &shape)?;
            }
        }
        self.holdout = Some(HeldOut {
            k,
            temperature,
            humidity,
        });
        Ok(self)
    }

    /// Number of held-out sensors (0 without a holdout).
    pub fn holdout_len(&self) -> usize {
        self.holdout.as_ref().map_or(0, |h| h.k)
    }

    /// The held-out sensors' readings of `attribute` at instance `k`, in
    /// the order of [`Holdout::ids`] (`None` without a holdout, past the
    /// end, or for an attribute the dataset does not hold).
    pub fn holdout_readings(&self, attribute: Attribute, k: usize) -> Option<&[f64]> {
        let h = self.holdout.as_ref()?;
        let data = match attribute {
            Attribute::Temperature => &h.temperature,
            Attribute::Humidity => h.humidity.as_ref()?,
        };
        (k < self.n).then(|| &data[k * h.k..(k + 1) * h.k])
    }

    /// Number of instances.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True when there are no instances.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Cells along x.
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// Cells along y.
    pub fn ny(&self) -> usize {
        self.ny
    }

    /// Temperature field `k`, row-major (`y * nx + x`).
    pub fn field(&self, k: usize) -> Option<&[f64]> {
        self.attribute_field(Attribute::Temperature, k)
    }

    /// Field `k` of `attribute` (`None` past the end or where the dataset
    /// does not hold it).
    pub fn attribute_field(&self, attribute: Attribute, k: usize) -> Option<&[f64]> {
        let data = match attribute {
            Attribute::Temperature => &self.temperature,
            Attribute::Humidity => self.humidity.as_ref()?,
        };
        let cells = self.nx * self.ny;
        (k < self.n).then(|| &data[k * cells..(k + 1) * cells])
    }

    /// This dataset with `attribute` as its only attribute, so that
    /// [`Dataset::field`] gives its fields: how an evaluation runs on
    /// another attribute (temperature: the dataset itself). An attribute
    /// the dataset does not have is an error naming it.
    ///
    /// ```
    /// use ipp_fields::{Attribute, Dataset};
    /// let ds = Dataset::new(1, 2, 1, vec![20.0, 21.0], Some(vec![40.0, 41.0])).unwrap();
    /// let humidity = ds.select(Attribute::Humidity).unwrap();
    /// assert_eq!(humidity.field(0), Some(&[40.0, 41.0][..]));
    /// let dry = Dataset::new(1, 2, 1, vec![20.0, 21.0], None).unwrap();
    /// assert!(dry.select(Attribute::Humidity).is_err());
    /// ```
    pub fn select(self, attribute: Attribute) -> Result<Dataset, FieldsError> {
        match attribute {
            Attribute::Temperature => Ok(self),
            Attribute::Humidity => {
                let data = self.humidity.ok_or_else(|| {
                    FieldsError::Setting(
                        "attribute = \"humidity\": the dataset has no humidity.npy".into(),
                    )
                })?;
                let ds = Dataset::new(self.n, self.nx, self.ny, data, None)?;
                match self.holdout {
                    Some(HeldOut {
                        k,
                        humidity: Some(h),
                        ..
                    }) => ds.with_holdout(k, h, None),
                    _ => Ok(ds),
                }
            }
        }
    }

    /// All values of the temperature attribute.
    pub fn temperature(&self) -> &[f64] {
        &self.temperature
    }

    /// All values of the humidity attribute, if present.
    pub fn humidity(&self) -> Option<&[f64]> {
        self.humidity.as_deref()
    }

    /// Writes the arrays and `meta` into `dir`, filling `meta.checksums`
    /// and the shape fields. The folder is replaced as a whole: the files
    /// are written into a sibling temporary folder, the entries of an old
    /// `dir` that a dataset does not own (a `raw/` folder of sources, a
    /// README) are carried into it (hard links), and it is swapped in
    /// ([`ipp_atomic::replace_dir`]). Readers see the old dataset or the new
    /// one, never a mix; on any error the old one stays. An existing `dir`
    /// must be a folder that is empty or holds a dataset (`meta.json`).
    pub fn save(&self, dir: &Path, meta: &mut Meta) -> Result<(), FieldsError> {
        check_dataset_target(dir)?;
        let up = match dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        std::fs::create_dir_all(up).map_err(|e| FieldsError::io(up, e))?;
        // Temporaries and swap backups a killed earlier save of this very
        // folder left behind (provably ours; nothing else in `up`).
        ipp_atomic::remove_stale_swaps(dir).map_err(|e| FieldsError::io(e.path, e.source))?;
        meta.n_instances = self.n;
        meta.nx = self.nx;
        meta.ny = self.ny;
        meta.attributes = ATTRIBUTES
            .iter()
            .filter(|a| **a == "temperature" || self.humidity.is_some())
            .map(|a| a.to_string())
            .collect();
        let mut files: Vec<(String, Vec<u8>)> = Vec::new();
        meta.checksums.clear();
        for (name, data) in [
            ("temperature", Some(&self.temperature)),
            ("humidity", self.humidity.as_ref()),
        ] {
            let Some(data) = data else { continue };
            let shape = [self.n as u64, self.ny as u64, self.nx as u64];
            files.push(encode(dir, format!("{name}.npy"), data, &shape, meta)?);
        }
        files.extend(self.holdout_files(dir, meta)?);
        let mut json = serde_json::to_vec_pretty(meta)
            .map_err(|e| FieldsError::invalid(dir.join("meta.json"), e.to_string()))?;
        json.push(b'\n');
        files.push(("meta.json".into(), json));
        meta.check()
            .map_err(|msg| FieldsError::invalid(dir.join("meta.json"), msg))?;
        let tmp = ipp_atomic::tmp_dir(dir).map_err(|e| FieldsError::io(e.path, e.source))?;
        let filled = (|| {
            for (name, bytes) in &files {
                let p = tmp.join(name);
                std::fs::write(&p, bytes).map_err(|e| FieldsError::io(dir.join(name), e))?;
            }
            // Every file a dataset writes is rewritten or dropped (an old
            // humidity.npy of a dataset that no longer has one); any other
            // file (a user's my_mask.npy, raw/ sources) is carried over.
            let owned = |n: &str| {
                n == "meta.json"
                    || ATTRIBUTES
                        .iter()
                        .any(|a| n == format!("{a}.npy") || n == holdout_file(a))
            };
            ipp_atomic::carry_over(dir, &tmp, &owned).map_err(|e| FieldsError::io(e.path, e.source))
        })();
        // On error the temporary folder goes when `tmp` is dropped.
        filled?;
        ipp_atomic::replace_dir(tmp, dir).map_err(|e| FieldsError::io(e.path, e.source))
    }

    /// The held-out readings' files (`holdout_<attribute>.npy`), their
    /// checksums put in `meta`; none without a holdout. The readings and
    /// `meta.holdout` must come together.
    fn holdout_files(
        &self,
        dir: &Path,
        meta: &mut Meta,
    ) -> Result<Vec<(String, Vec<u8>)>, FieldsError> {
        let Some(h) = &self.holdout else {
            if meta.holdout.is_some() {
                return Err(FieldsError::invalid(
                    dir.join("meta.json"),
                    "holdout: ids without readings",
                ));
            }
            return Ok(Vec::new());
        };
        if meta.holdout.as_ref().map(|m| m.ids.len()) != Some(h.k) {
            return Err(FieldsError::invalid(
                dir.join("meta.json"),
                format!(
                    "holdout: {} sensors' readings but not their ids and positions",
                    h.k
                ),
            ));
        }
        let mut files = Vec::new();
        for (name, data) in [
            ("temperature", Some(&h.temperature)),
            ("humidity", h.humidity.as_ref()),
        ] {
            let Some(data) = data else { continue };
            let shape = [self.n as u64, h.k as u64];
            files.push(encode(dir, holdout_file(name), data, &shape, meta)?);
        }
        Ok(files)
    }

    /// Reads a dataset folder written by [`Dataset::save`], checking shapes
    /// and checksums against `meta.json`.
    pub fn load(dir: &Path) -> Result<(Self, Meta), FieldsError> {
        let meta_path = dir.join("meta.json");
        let text = ipp_atomic::read_text(&meta_path, ipp_atomic::MAX_SMALL_FILE)
            .map_err(|e| FieldsError::io(&meta_path, e))?;
        let meta: Meta = serde_json::from_str(&text).map_err(|e| FieldsError::Parse {
            path: meta_path.clone(),
            line: e.line(),
            msg: e.to_string().replace(char::is_control, " "),
        })?;
        meta.check()
            .map_err(|msg| FieldsError::invalid(&meta_path, msg))?;
        let shape = [meta.n_instances as u64, meta.ny as u64, meta.nx as u64];
        let mut arrays: Vec<Option<Vec<f64>>> = Vec::new();
        for name in ATTRIBUTES {
            if !meta.attributes.iter().any(|a| a == name) {
                arrays.push(None);
                continue;
            }
            arrays.push(Some(read_array(
                dir,
                &format!("{name}.npy"),
                &shape,
                &meta,
            )?));
        }
        let humidity = arrays.pop().flatten();
        let temperature = arrays.pop().flatten().ok_or_else(|| {
            FieldsError::invalid(&meta_path, "attributes: temperature is missing")
        })?;
        let mut ds = Dataset::new(meta.n_instances, meta.nx, meta.ny, temperature, humidity)
            .map_err(|e| FieldsError::invalid(dir, e.to_string()))?;
        if let Some(h) = &meta.holdout {
            // Meta::check requires a holdout file per attribute.
            let shape = [meta.n_instances as u64, h.ids.len() as u64];
            let read = |name: &str| read_array(dir, &holdout_file(name), &shape, &meta);
            let humidity = ds
                .humidity
                .is_some()
                .then(|| read("humidity"))
                .transpose()?;
            ds = ds
                .with_holdout(h.ids.len(), read("temperature")?, humidity)
                .map_err(|e| FieldsError::invalid(&meta_path, e.to_string()))?;
        }
        Ok((ds, meta))
    }
}

/// The format tag [`Dataset::save`] writes and [`Dataset::load`] reads.
pub const FORMAT: &str = "ipp-fields/1";

impl Meta {
    /// The train and test instances of the split `kind` (`None`: the
    /// dataset's default split, `train` and `test`): the one place a split
    /// is chosen, for configs and Python alike.
    pub fn split_ids(&self, kind: Option<SplitKind>) -> (&[usize], &[usize]) {
        match kind {
            None => (&self.train, &self.test),
            Some(SplitKind::Random) => (&self.random_split.train, &self.random_split.test),
            Some(SplitKind::Blocked) => (&self.blocked_split.train, &self.blocked_split.test),
        }
    }

    /// Checks what serde cannot: the format tag, known attributes (each
    /// once, temperature among them) with a checksum each, and splits of
    /// distinct instance ids below `n_instances` whose train and test do
    /// not overlap, the default one equal to the split it names. The
    /// message names the key.
    pub fn check(&self) -> Result<(), String> {
        if self.format != FORMAT {
            return Err(format!(
                "format {:?}: expected {FORMAT:?} (a dataset of another ipp version?)",
                self.format
            ));
        }
        // The provenance record the builders write: an object of known keys
        // (or null, for datasets made in code).
        match &self.source {
            serde_json::Value::Null => {}
            serde_json::Value::Object(m) => {
                if let Some(k) = m.keys().find(|k| !SOURCE_KEYS.contains(&k.as_str())) {
                    return Err(format!(
                        "source: unknown key {k:?}, expected {}",
                        SOURCE_KEYS.join(", ")
                    ));
                }
            }
            _ => return Err("source: expected an object".into()),
        }
        self.check_attributes()?;
        let n = self.n_instances;
        for (key, train, test) in [
            ("train/test", &self.train, &self.test),
            (
                "random_split",
                &self.random_split.train,
                &self.random_split.test,
            ),
            (
                "blocked_split",
                &self.blocked_split.train,
                &self.blocked_split.test,
            ),
        ] {
            let mut ids = std::collections::BTreeSet::new();
            for (part, list) in [("train", train), ("test", test)] {
                for &k in list {
                    if k >= n {
                        return Err(format!(
                            "{key}: {part} instance {k}, expected below n_instances = {n}"
                        ));
                    }
                    if !ids.insert(k) {
                        return Err(format!(
                            "{key}: instance {k} appears twice (train and test must not overlap)"
                        ));
                    }
                }
            }
        }
        let named = match self.split {
            SplitKind::Random => (&self.random_split.train, &self.random_split.test),
            SplitKind::Blocked => (&self.blocked_split.train, &self.blocked_split.test),
        };
        if (&self.train, &self.test) != named {
            return Err(format!(
                "train/test differ from the {:?} split that `split` names",
                self.split
            ));
        }
        Ok(())
    }

    /// The attributes: known, each once with a checksum, temperature
    /// among them.
    fn check_attributes(&self) -> Result<(), String> {
        let mut seen = std::collections::BTreeSet::new();
        for a in &self.attributes {
            if !ATTRIBUTES.contains(&a.as_str()) {
                return Err(format!(
                    "attributes: {a:?}, expected {}",
                    ATTRIBUTES.join(" or ")
                ));
            }
            if !seen.insert(a) {
                return Err(format!("attributes: {a:?} is listed twice"));
            }
            if !self.checksums.contains_key(&format!("{a}.npy")) {
                return Err(format!("checksums: no entry for {a}.npy"));
            }
        }
        if !seen.contains(&"temperature".to_string()) {
            return Err("attributes: temperature is missing".into());
        }
        if let Some(h) = &self.holdout {
            if h.ids.is_empty() || h.ids.windows(2).any(|w| w[0] >= w[1]) {
                return Err("holdout: ids must be distinct, ascending and at least one".into());
            }
            if h.positions.len() != h.ids.len()
                || h.positions.iter().flatten().any(|v| !v.is_finite())
            {
                return Err(format!(
                    "holdout: {} positions for {} ids, expected one finite (x, y) each",
                    h.positions.len(),
                    h.ids.len()
                ));
            }
            for a in &self.attributes {
                if !self.checksums.contains_key(&holdout_file(a)) {
                    return Err(format!("checksums: no entry for {}", holdout_file(a)));
                }
            }
        }
        Ok(())
    }

    /// A meta record with the splits filled in and everything else empty.
    pub fn new(default: SplitKind, random: RandomSplit, blocked: Split) -> Self {
        let (train, test) = match default {
            SplitKind::Random => (random.train.clone(), random.test.clone()),
            SplitKind::Blocked => (blocked.train.clone(), blocked.test.clone()),
        };
        Meta {
            format: FORMAT.into(),
            n_instances: 0,
            nx: 0,
            ny: 0,
            attributes: Vec::new(),
            split: default,
            train,
            test,
            random_split: random,
            blocked_split: blocked,
            source: serde_json::Value::Null,
            mapping: serde_json::Value::Null,
            method: serde_json::Value::Null,
            sensors: Vec::new(),
            checksums: BTreeMap::new(),
            holdout: None,
        }
    }
}

/// SHA-256 of `bytes` as lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn npy_bytes(data: &[f64], shape: &[u64]) -> std::io::Result<Vec<u8>> {
    use npyz::WriterBuilder;
    let mut out = Vec::with_capacity(data.len() * 8 + 128);
    {
        let mut w = npyz::WriteOptions::<f64>::new()
            .default_dtype()
            .shape(shape)
            .writer(&mut out)
            .begin_nd()?;
        w.extend(data.iter().copied())?;
        w.finish()?;
    }
    Ok(out)
}

/// `name: L values for SHAPE` unless `d` has `len` values (`None`: the
/// shape overflows), then `name: value i is v` at the first value that is
/// not finite.
fn check_values(name: &str, d: &[f64], len: Option<usize>, shape: &str) -> Result<(), FieldsError> {
    if Some(d.len()) != len {
        return Err(FieldsError::Setting(format!(
            "{name}: {} values for {shape}",
            d.len()
        )));
    }
    if let Some(i) = d.iter().position(|v| !v.is_finite()) {
        return Err(FieldsError::Setting(format!(
            "{name}: value {i} is {}, expected a finite number",
            d[i]
        )));
    }
    Ok(())
}

/// `data` of `shape` as the `.npy` file `file` of the folder `dir`, its
/// checksum put in `meta`.
fn encode(
    dir: &Path,
    file: String,
    data: &[f64],
    shape: &[u64],
    meta: &mut Meta,
) -> Result<(String, Vec<u8>), FieldsError> {
    let bytes = npy_bytes(data, shape).map_err(|e| FieldsError::io(dir.join(&file), e))?;
    meta.checksums.insert(file.clone(), sha256_hex(&bytes));
    Ok((file, bytes))
}

/// The `.npy` file `file` of `dir`, of `shape`: refused by its size before
/// it is read when larger than the array and a header, and when its
/// SHA-256 is not `meta`'s.
fn read_array(dir: &Path, file: &str, shape: &[u64], meta: &Meta) -> Result<Vec<f64>, FieldsError> {
    let path = dir.join(file);
    let max = shape
        .iter()
        .try_fold(8u64, |a, &d| a.checked_mul(d))
        .and_then(|b| b.checked_add(NPY_HEADER_MAX))
        .unwrap_or(u64::MAX);
    let bytes = ipp_atomic::read_bytes(&path, max).map_err(|e| FieldsError::io(&path, e))?;
    // Present: Meta::check requires a checksum per array file.
    if let Some(want) = meta.checksums.get(file) {
        let got = sha256_hex(&bytes);
        if &got != want {
            return Err(FieldsError::invalid(
                &path,
                format!("SHA-256 {got} does not match meta.json's {want}"),
            ));
        }
    }
    read_npy(&path, &bytes, shape)
}

fn read_npy(path: &Path, bytes: &[u8], shape: &[u64]) -> Result<Vec<f64>, FieldsError> {
    let npy = npyz::NpyFile::new(bytes)
        .map_err(|e| FieldsError::invalid(path, format!("not an .npy file: {e}")))?;
    if npy.shape() != shape {
        return Err(FieldsError::invalid(
            path,
            format!("shape {:?}, meta.json says {shape:?}", npy.shape()),
        ));
    }
    if npy.order() != npyz::Order::C {
        return Err(FieldsError::invalid(
            path,
            "Fortran order, expected C order",
        ));
    }
    npy.into_vec::<f64>()
        .map_err(|e| FieldsError::invalid(path, format!("expected float64 data: {e}")))
}

/// Writes `bytes` to `path` atomically and durably ([`ipp_atomic::write`]:
/// temporary file in the same folder, fsync, rename, fsync of the folder),
/// so readers never see a partial file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FieldsError> {
    ipp_atomic::write(path, bytes).map_err(|e| FieldsError::io(e.path, e.source))
}

/// Refuses a dataset target that [`Dataset::save`] must not replace:
/// anything but a folder, or a folder that holds files and no `meta.json`
/// (`--out ~` would otherwise be swapped away).
fn check_dataset_target(dir: &Path) -> Result<(), FieldsError> {
    ipp_atomic::check_replaceable(dir, "meta.json").map_err(|e| FieldsError::io(e.path, e.source))
}
