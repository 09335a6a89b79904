//! The Intel Berkeley Research Lab data: readers and the field builder.
//!
//! Two sources give the same thing, a sequence of snapshots (one value per
//! kept mote per half hour):
//!
//! * [`read_processed`]: the pre-processed 50-sensor files (rows = sensors,
//!   columns = consecutive half-hour steps, train file then test file).
//!   Which row is which mote is not recorded by that source; the
//!   [`Mapping`] infers it (rows in mote-id order without the dropped motes,
//!   default 16, 17, 21, 44; see the dataset's provenance note).
//! * [`read_raw_log`]: the raw `data.txt` log (`date time epoch moteid
//!   temperature humidity light voltage`). Lines with missing fields, mote
//!   ids absent from the location file and readings outside the sensors'
//!   plausible range ([`TEMPERATURE_RANGE_C`], [`HUMIDITY_RANGE_PCT`]: 122 C
//!   is the log's known failure value) are the log's known dirt and are
//!   skipped; each mote's
//!   valid readings are averaged per 30-minute window; motes with readings in
//!   fewer than `min_coverage` of the windows are dropped as faulty; windows
//!   where every kept mote has a reading are kept, in time order.
//!
//! [`krige_snapshots`] then fits spherical Ordinary Kriging (`ipp-geostat`,
//! PyKrige's fit) to each snapshot and evaluates it on the cell grid over
//! a bounding box (the runner uses every mote of the location file, so the
//! grid does not move with the drop set): cell `(x, y)` is the lab point
//! `(xmin + x (xmax - xmin) / (nx - 1), ymin + y (ymax - ymin) / (ny - 1))`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ipp_geostat::{FitOptions, Grid, ModelKind, OrdinaryKriging, Variogram};

use crate::error::FieldsError;

/// Mote id -> position in metres, from `mote_locs.txt` (`moteid x y` per
/// line, whitespace-separated).
pub fn read_mote_locations(path: &Path) -> Result<BTreeMap<u32, [f64; 2]>, FieldsError> {
    let text = ipp_atomic::read_text(path, ipp_atomic::MAX_SMALL_FILE)
        .map_err(|e| FieldsError::io(path, e))?;
    let mut out = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.is_empty() {
            continue;
        }
        if t.len() != 3 {
            return Err(FieldsError::parse(
                path,
                line_no,
                format!("expected 3 fields `moteid x y`, found {}", t.len()),
            ));
        }
        let id = mote_id(path, line_no, t[0])?;
        let x = finite(path, line_no, "x", t[1])?;
        let y = finite(path, line_no, "y", t[2])?;
        if out.insert(id, [x, y]).is_some() {
            return Err(FieldsError::parse(
                path,
                line_no,
                format!("mote {id} listed twice"),
            ));
        }
    }
    if out.is_empty() {
        return Err(FieldsError::invalid(path, "no mote locations"));
    }
    Ok(out)
}

fn mote_id(path: &Path, line: usize, tok: &str) -> Result<u32, FieldsError> {
    tok.parse().map_err(|_| {
        FieldsError::parse(
            path,
            line,
            format!("mote id {tok:?} is not a positive integer"),
        )
    })
}

fn finite(path: &Path, line: usize, what: &str, tok: &str) -> Result<f64, FieldsError> {
    match tok.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(FieldsError::parse(
            path,
            line,
            format!("{what} is {v}, expected a finite number"),
        )),
        Err(_) => Err(FieldsError::parse(
            path,
            line,
            format!("{what} {tok:?} is not a number"),
        )),
    }
}

/// The temperatures (C) a reading may have: the lab's SHT11 sensors
/// measure from -40 C, and readings above 100 C are failures (the log's
/// 122.153 C of dying batteries). Raw-log readings outside are skipped;
/// a value outside in the processed files is an error.
pub const TEMPERATURE_RANGE_C: (f64, f64) = (-40.0, 100.0);

/// The relative humidities (%) a reading may have.
pub const HUMIDITY_RANGE_PCT: (f64, f64) = (0.0, 100.0);

/// [`read_matrix_csv`] of sensor readings: every value must lie in
/// `range` (inclusive), else the error names the line, the column, the
/// value and the range of `what` (e.g. `"temperature (C)"`).
pub fn read_readings_csv(
    path: &Path,
    what: &str,
    range: (f64, f64),
) -> Result<Vec<Vec<f64>>, FieldsError> {
    let rows = read_matrix_csv(path)?;
    // Line numbers: read_matrix_csv skips blank lines.
    let text = ipp_atomic::read_text(path, ipp_atomic::MAX_DATA_FILE)
        .map_err(|e| FieldsError::io(path, e))?;
    let lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, _)| i + 1);
    for (row, line_no) in rows.iter().zip(lines) {
        if let Some((c, v)) = row
            .iter()
            .enumerate()
            .find(|(_, v)| !(range.0..=range.1).contains(*v))
        {
            return Err(FieldsError::parse(
                path,
                line_no,
                format!(
                    "column {}: {what} {} is outside the plausible {}..{} of the lab's sensors",
                    c + 1,
                    if v.abs() < 1e15 {
                        format!("{v}")
                    } else {
                        format!("{v:e}")
                    },
                    range.0,
                    range.1
                ),
            ));
        }
    }
    Ok(rows)
}

/// A comma-separated matrix without header (rows = sensors, columns =
/// time steps); every row must have the same number of finite values.
pub fn read_matrix_csv(path: &Path) -> Result<Vec<Vec<f64>>, FieldsError> {
    let text = ipp_atomic::read_text(path, ipp_atomic::MAX_DATA_FILE)
        .map_err(|e| FieldsError::io(path, e))?;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let row = line
            .split(',')
            .enumerate()
            .map(|(c, tok)| finite(path, line_no, &format!("column {}", c + 1), tok.trim()))
            .collect::<Result<Vec<f64>, _>>()?;
        if let Some(first) = rows.first()
            && row.len() != first.len()
        {
            return Err(FieldsError::parse(
                path,
                line_no,
                format!("{} columns, the first row has {}", row.len(), first.len()),
            ));
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(FieldsError::invalid(path, "no data rows"));
    }
    Ok(rows)
}

/// Which mote each data row is.
#[derive(Clone, Debug, PartialEq)]
pub struct Mapping {
    /// Motes left out.
    pub dropped: Vec<u32>,
    /// Mote id of each row, in row order.
    pub mote_ids: Vec<u32>,
    /// Position (metres) of each row's mote.
    pub positions: Vec<[f64; 2]>,
    /// True when the mapping is inferred rather than recorded by the source.
    pub inferred: bool,
}

/// The pre-processed source's default dropped motes (see the dataset's
/// provenance note for how they were inferred).
pub const DEFAULT_DROPPED: [u32; 4] = [16, 17, 21, 44];

impl Mapping {
    /// Rows in ascending mote-id order, without `dropped`; `rows` must equal
    /// the number of motes left.
    pub fn in_id_order(
        locations: &BTreeMap<u32, [f64; 2]>,
        locations_path: &Path,
        dropped: &[u32],
        rows: usize,
        rows_path: &Path,
    ) -> Result<Self, FieldsError> {
        for d in dropped {
            if !locations.contains_key(d) {
                return Err(FieldsError::invalid(
                    locations_path,
                    format!("dropped mote {d} is not a mote id of this file"),
                ));
            }
        }
        let mote_ids: Vec<u32> = locations
            .keys()
            .copied()
            .filter(|id| !dropped.contains(id))
            .collect();
        if mote_ids.len() != rows {
            return Err(FieldsError::invalid(
                rows_path,
                format!(
                    "{rows} data rows, but the mapping ({} motes less {} dropped) gives {} motes",
                    locations.len(),
                    dropped.len(),
                    mote_ids.len()
                ),
            ));
        }
        Ok(Mapping {
            dropped: dropped.to_vec(),
            positions: mote_ids.iter().map(|id| locations[id]).collect(),
            mote_ids,
            inferred: true,
        })
    }
}

/// Snapshots: `values[k][row]` for each attribute, with labels.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshots {
    /// Temperature per snapshot and row (C).
    pub temperature: Vec<Vec<f64>>,
    /// Humidity per snapshot and row (% RH).
    pub humidity: Vec<Vec<f64>>,
    /// A label per snapshot (file and column, or window start time).
    pub labels: Vec<String>,
}

/// The four pre-processed files (temperature and humidity, train then test).
#[derive(Clone, Debug)]
pub struct ProcessedFiles {
    /// `intelTemperatureTrain.csv`.
    pub temperature_train: PathBuf,
    /// `intelTemperatureTest.csv`.
    pub temperature_test: PathBuf,
    /// `intelHumidityTrain.csv`.
    pub humidity_train: PathBuf,
    /// `intelHumidityTest.csv`.
    pub humidity_test: PathBuf,
}

impl ProcessedFiles {
    /// The files under `dir` with their original names.
    pub fn in_dir(dir: &Path) -> Self {
        ProcessedFiles {
            temperature_train: dir.join("intelTemperatureTrain.csv"),
            temperature_test: dir.join("intelTemperatureTest.csv"),
            humidity_train: dir.join("intelHumidityTrain.csv"),
            humidity_test: dir.join("intelHumidityTest.csv"),
        }
    }

    /// Every file, for checksums.
    pub fn all(&self) -> [&Path; 4] {
        [
            &self.temperature_train,
            &self.temperature_test,
            &self.humidity_train,
            &self.humidity_test,
        ]
    }
}

/// Reads the pre-processed files: snapshot k is column k of the train
/// files, then of the test files. Returns the snapshots and the number of
/// rows (sensors).
pub fn read_processed(files: &ProcessedFiles) -> Result<(Snapshots, usize), FieldsError> {
    let t = |p| read_readings_csv(p, "temperature (C)", TEMPERATURE_RANGE_C);
    let h = |p| read_readings_csv(p, "humidity (%)", HUMIDITY_RANGE_PCT);
    let tt = t(&files.temperature_train)?;
    let te = t(&files.temperature_test)?;
    let ht = h(&files.humidity_train)?;
    let he = h(&files.humidity_test)?;
    let rows = tt.len();
    for (m, p) in [
        (&te, &files.temperature_test),
        (&ht, &files.humidity_train),
        (&he, &files.humidity_test),
    ] {
        if m.len() != rows {
            return Err(FieldsError::invalid(
                p,
                format!(
                    "{} rows, {} has {rows}",
                    m.len(),
                    files.temperature_train.display()
                ),
            ));
        }
    }
    for (a, b, pa, pb) in [
        (&tt, &ht, &files.temperature_train, &files.humidity_train),
        (&te, &he, &files.temperature_test, &files.humidity_test),
    ] {
        if a[0].len() != b[0].len() {
            return Err(FieldsError::invalid(
                pb,
                format!(
                    "{} columns, {} has {}",
                    b[0].len(),
                    pa.display(),
                    a[0].len()
                ),
            ));
        }
    }
    let mut snaps = Snapshots {
        temperature: Vec::new(),
        humidity: Vec::new(),
        labels: Vec::new(),
    };
    for (t, h, name) in [(&tt, &ht, "train"), (&te, &he, "test")] {
        for c in 0..t[0].len() {
            snaps.temperature.push(t.iter().map(|r| r[c]).collect());
            snaps.humidity.push(h.iter().map(|r| r[c]).collect());
            snaps.labels.push(format!("{name} column {}", c + 1));
        }
    }
    Ok((snaps, rows))
}

/// Result of reading a raw log.
#[derive(Clone, Debug, PartialEq)]
pub struct RawLog {
    /// The kept windows' snapshots (rows = kept motes in id order).
    pub snapshots: Snapshots,
    /// Mote ids kept, ascending (the rows of the snapshots).
    pub kept_motes: Vec<u32>,
    /// Motes dropped as faulty (coverage below the threshold) or by setting.
    pub dropped_motes: Vec<u32>,
    /// Lines skipped as known dirt: missing fields, unknown mote ids,
    /// out-of-range readings.
    pub skipped_lines: usize,
    /// Windows seen in all.
    pub windows_seen: usize,
}

/// Days since 1970-01-01 of a proleptic Gregorian date.
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

fn parse_minutes(date: &str, time: &str) -> Option<f64> {
    let mut d = date.split('-');
    let (y, m, dd) = (
        d.next()?.parse().ok()?,
        d.next()?.parse().ok()?,
        d.next()?.parse().ok()?,
    );
    if d.next().is_some() || !(1..=12).contains(&m) || !(1..=31).contains(&dd) {
        return None;
    }
    let mut t = time.split(':');
    let (h, mi): (i64, i64) = (t.next()?.parse().ok()?, t.next()?.parse().ok()?);
    let s: f64 = t.next()?.parse().ok()?;
    if t.next().is_some()
        || !(0..24).contains(&h)
        || !(0..60).contains(&mi)
        || !(0.0..61.0).contains(&s)
    {
        return None;
    }
    Some(days_from_civil(y, m, dd) as f64 * 1440.0 + (h * 60 + mi) as f64 + s / 60.0)
}

/// Sums of a raw log's readings per (30-minute window, mote): `(sum T,
/// sum H, count)`, and the lines skipped as known dirt (short lines,
/// unknown motes, implausible values); readings of `dropped` motes are
/// left out.
#[allow(clippy::type_complexity)]
fn window_sums(
    path: &Path,
    text: &str,
    locations: &BTreeMap<u32, [f64; 2]>,
    dropped: &[u32],
) -> Result<(BTreeMap<(i64, u32), (f64, f64, usize)>, usize), FieldsError> {
    let mut acc: BTreeMap<(i64, u32), (f64, f64, usize)> = BTreeMap::new();
    let mut skipped = 0;
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.is_empty() {
            continue;
        }
        // Known dirt: lines that stop before the humidity field.
        if t.len() < 6 {
            skipped += 1;
            continue;
        }
        if t.len() > 8 {
            return Err(FieldsError::parse(
                path,
                line_no,
                format!("{} fields, expected at most 8", t.len()),
            ));
        }
        let minutes = parse_minutes(t[0], t[1]).ok_or_else(|| {
            FieldsError::parse(
                path,
                line_no,
                format!(
                    "date/time {:?} {:?}, expected YYYY-MM-DD HH:MM:SS",
                    t[0], t[1]
                ),
            )
        })?;
        let mote = mote_id(path, line_no, t[3])?;
        let temp = finite(path, line_no, "temperature", t[4])?;
        let hum = finite(path, line_no, "humidity", t[5])?;
        let plausible = |v: f64, r: (f64, f64)| (r.0..=r.1).contains(&v);
        if !locations.contains_key(&mote)
            || !plausible(temp, TEMPERATURE_RANGE_C)
            || !plausible(hum, HUMIDITY_RANGE_PCT)
        {
            skipped += 1;
            continue;
        }
        if dropped.contains(&mote) {
            continue;
        }
        let window = (minutes / 30.0).floor() as i64;
        let e = acc.entry((window, mote)).or_insert((0.0, 0.0, 0));
        e.0 += temp;
        e.1 += hum;
        e.2 += 1;
    }
    Ok((acc, skipped))
}

/// Reads a raw Intel Lab log (see the [module docs](self) for the rules).
/// Motes are those of `locations` less `dropped`.
pub fn read_raw_log(
    path: &Path,
    locations: &BTreeMap<u32, [f64; 2]>,
    dropped: &[u32],
    min_coverage: f64,
) -> Result<RawLog, FieldsError> {
    if !(0.0..=1.0).contains(&min_coverage) {
        return Err(FieldsError::Setting(format!(
            "min_coverage = {min_coverage}, expected a fraction in [0, 1]"
        )));
    }
    let text = ipp_atomic::read_text(path, ipp_atomic::MAX_DATA_FILE)
        .map_err(|e| FieldsError::io(path, e))?;
    let (acc, skipped) = window_sums(path, &text, locations, dropped)?;
    let windows: std::collections::BTreeSet<i64> = acc.keys().map(|(w, _)| *w).collect();
    let mut coverage: BTreeMap<u32, usize> = BTreeMap::new();
    for (_, m) in acc.keys() {
        *coverage.entry(*m).or_insert(0) += 1;
    }
    let need = (min_coverage * windows.len() as f64).ceil() as usize;
    let kept: Vec<u32> = locations
        .keys()
        .copied()
        .filter(|m| !dropped.contains(m) && coverage.get(m).copied().unwrap_or(0) >= need.max(1))
        .collect();
    let mut all_dropped: Vec<u32> = locations
        .keys()
        .copied()
        .filter(|m| !kept.contains(m))
        .collect();
    all_dropped.sort_unstable();
    let mut snaps = Snapshots {
        temperature: Vec::new(),
        humidity: Vec::new(),
        labels: Vec::new(),
    };
    for &w in &windows {
        let cells: Option<Vec<(f64, f64, usize)>> =
            kept.iter().map(|m| acc.get(&(w, *m)).copied()).collect();
        let Some(cells) = cells else { continue };
        snaps
            .temperature
            .push(cells.iter().map(|c| c.0 / c.2 as f64).collect());
        snaps
            .humidity
            .push(cells.iter().map(|c| c.1 / c.2 as f64).collect());
        snaps.labels.push(window_label(w));
    }
    if kept.len() < 2 || snaps.temperature.is_empty() {
        return Err(FieldsError::invalid(
            path,
            format!(
                "{} motes kept and {} complete 30-minute windows: nothing to build",
                kept.len(),
                snaps.temperature.len()
            ),
        ));
    }
    Ok(RawLog {
        snapshots: snaps,
        kept_motes: kept,
        dropped_motes: all_dropped,
        skipped_lines: skipped,
        windows_seen: windows.len(),
    })
}

fn window_label(w: i64) -> String {
    let minutes = w * 30;
    let days = minutes.div_euclid(1440);
    let rem = minutes.rem_euclid(1440);
    // civil_from_days
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02} {:02}:{:02}", rem / 60, rem % 60)
}

/// The cell grid over the sensors' bounding box.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct LabGrid {
    /// The kriging grid in lab coordinates (metres).
    pub grid: Grid,
    /// Bounding box `[xmin, xmax, ymin, ymax]` (metres).
    pub bbox: [f64; 4],
    /// Cell size `[dx, dy]` (metres).
    pub cell: [f64; 2],
}

impl LabGrid {
    /// `nx x ny` nodes spanning the bounding box of `positions`.
    pub fn over(positions: &[[f64; 2]], nx: usize, ny: usize) -> Result<Self, FieldsError> {
        if nx < 2 || ny < 2 {
            return Err(FieldsError::Setting(format!(
                "grid {nx} x {ny}: expected at least 2 x 2"
            )));
        }
        let xmin = positions.iter().map(|p| p[0]).fold(f64::INFINITY, f64::min);
        let xmax = positions
            .iter()
            .map(|p| p[0])
            .fold(f64::NEG_INFINITY, f64::max);
        let ymin = positions.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
        let ymax = positions
            .iter()
            .map(|p| p[1])
            .fold(f64::NEG_INFINITY, f64::max);
        let dx = (xmax - xmin) / (nx - 1) as f64;
        let dy = (ymax - ymin) / (ny - 1) as f64;
        let grid = Grid::new(xmin, dx, nx, ymin, dy, ny)
            .map_err(|e| FieldsError::Setting(format!("sensor bounding box: {e}")))?;
        Ok(LabGrid {
            grid,
            bbox: [xmin, xmax, ymin, ymax],
            cell: [dx, dy],
        })
    }

    /// A lab position in cell coordinates.
    pub fn to_cell(&self, p: [f64; 2]) -> [f64; 2] {
        [
            (p[0] - self.bbox[0]) / self.cell[0],
            (p[1] - self.bbox[2]) / self.cell[1],
        ]
    }
}

/// Kriges every snapshot (spherical, fitted as PyKrige fits it) onto
/// `grid`; returns the fields `[k][y][x]` and each fitted variogram.
pub fn krige_snapshots(
    positions: &[[f64; 2]],
    snapshots: &[Vec<f64>],
    grid: &Grid,
    attribute: &'static str,
) -> Result<(Vec<f64>, Vec<Variogram>), FieldsError> {
    let xs: Vec<f64> = positions.iter().map(|p| p[0]).collect();
    let ys: Vec<f64> = positions.iter().map(|p| p[1]).collect();
    let mut out = Vec::with_capacity(snapshots.len() * grid.len());
    let mut variograms = Vec::with_capacity(snapshots.len());
    let mut pred = ipp_geostat::GridPrediction::default();
    for (k, zs) in snapshots.iter().enumerate() {
        let ok = OrdinaryKriging::new(&xs, &ys, zs, FitOptions::new(ModelKind::Spherical))
            .map_err(|source| FieldsError::Kriging {
                instance: k,
                attribute,
                source,
            })?;
        ok.predict_grid_into(grid, &mut pred);
        out.extend_from_slice(&pred.mean);
        variograms.push(*ok.variogram());
    }
    Ok((out, variograms))
}
