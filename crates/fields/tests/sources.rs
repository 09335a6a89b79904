//! Readers, mapping, the dataset format and the synthetic generator.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ipp_fields::dataset::{Meta, RandomSplit};
use ipp_fields::intel::{self, Mapping};
use ipp_fields::split::{Split, SplitKind};
use ipp_fields::synth::{SynthSpec, generate};
use ipp_fields::{Dataset, FieldStats, FieldsError};
use ipp_geostat::Variogram;

/// A scratch folder `ipp-fields-<name>-*` in the temp folder, removed when
/// dropped (also when the test fails).
fn tmp(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("ipp-fields-{name}-"))
        .tempdir()
        .unwrap()
}

const LOCS: &str = "1 0.5 1\n2 10.5 1\n3 0.5 11\n4 10.5 11\n";

/// A small log in the raw Intel Lab format, with its known dirt.
fn raw_log() -> String {
    let mut s = String::new();
    // Four 30-minute windows from 2004-03-01 00:00. Motes 1..3 read in
    // every window but mote 2 misses window 2; mote 4 reads only in window 0.
    for (w, minute) in [(0, 5), (1, 35), (2, 65), (3, 95)] {
        let (h, m) = (minute / 60, minute % 60);
        for mote in 1..=3 {
            if mote == 2 && w == 2 {
                continue;
            }
            for rep in 0..2 {
                let t = 20.0 + mote as f64 + w as f64 * 0.5 + rep as f64 * 0.2;
                let hum = 40.0 - mote as f64;
                s += &format!(
                    "2004-03-01 {h:02}:{m:02}:{:02}.123 {} {mote} {t} {hum} 97.52 2.69\n",
                    10 + rep,
                    w * 10 + rep
                );
            }
        }
    }
    s += "2004-03-01 00:10:00.5 3 4 19.5 41.0 97.52 2.69\n";
    // Dirt: missing fields, a mote id above 54, a reading above 100 C, a
    // negative humidity.
    s += "2004-03-01 00:12:00.0 7 1\n";
    s += "2004-03-01 00:13:00.0 7\n";
    s += "2004-03-01 00:14:00.0 8 65 21.0 40.0 97.0 2.6\n";
    s += "2004-03-01 00:15:00.0 9 1 122.153 -3.91901 11.04 2.03397\n";
    s += "2004-03-01 00:16:00.0 9 3 21.0 -4.0 11.04 2.03397\n";
    s
}

#[test]
fn raw_log_is_cleaned_averaged_and_windowed() {
    let dir_guard = tmp("raw");
    let dir = dir_guard.path();
    std::fs::write(dir.join("mote_locs.txt"), LOCS).unwrap();
    std::fs::write(dir.join("data.txt"), raw_log()).unwrap();
    let locs = intel::read_mote_locations(&dir.join("mote_locs.txt")).unwrap();
    let raw = intel::read_raw_log(&dir.join("data.txt"), &locs, &[], 0.5).unwrap();
    assert_eq!(raw.kept_motes, vec![1, 2, 3]);
    assert_eq!(raw.dropped_motes, vec![4]);
    assert_eq!(raw.skipped_lines, 5);
    assert_eq!(raw.windows_seen, 4);
    assert_eq!(
        raw.snapshots.labels,
        vec!["2004-03-01 00:00", "2004-03-01 00:30", "2004-03-01 01:30"]
    );
    // Window 0, mote 1: mean of 21.0 and 21.2.
    assert!((raw.snapshots.temperature[0][0] - 21.1).abs() < 1e-12);
    assert!((raw.snapshots.temperature[2][2] - (23.0 + 1.5 + 0.1)).abs() < 1e-12);
    assert!((raw.snapshots.humidity[1][1] - 38.0).abs() < 1e-12);
    // A dropped-by-setting mote goes too.
    let raw = intel::read_raw_log(&dir.join("data.txt"), &locs, &[2], 0.5).unwrap();
    assert_eq!(raw.kept_motes, vec![1, 3]);
    assert_eq!(raw.snapshots.labels.len(), 4);
}

#[test]
fn malformed_inputs_name_file_and_line() {
    let dir_guard = tmp("bad");
    let dir = dir_guard.path();
    let locs_path = dir.join("mote_locs.txt");
    std::fs::write(&locs_path, LOCS).unwrap();
    let locs = intel::read_mote_locations(&locs_path).unwrap();
    let cases: &[(&str, &str, usize)] = &[
        (
            "log1.txt",
            "2004-03-01 00:10:00.5 3 1 abc 41.0 97.5 2.6\n",
            1,
        ),
        (
            "log2.txt",
            "2004-03-01 00:10:00.5 3 1 20.0 41.0 97.5 2.6\n2004-13-01 00:10:00 3 1 20.0 41.0\n",
            2,
        ),
        (
            "log3.txt",
            "2004-03-01 00:10:00.5 3 1 NaN 41.0 97.5 2.6\n",
            1,
        ),
        (
            "log4.txt",
            "2004-03-01 00:10:00.5 3 1 20 41 97 2.6 1 2\n",
            1,
        ),
    ];
    for (name, text, line) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        match intel::read_raw_log(&p, &locs, &[], 0.5) {
            Err(FieldsError::Parse { path, line: l, .. }) => {
                assert_eq!(path, p);
                assert_eq!(l, *line, "{name}");
            }
            other => panic!("{name}: {other:?}"),
        }
    }
    for (name, text, line) in [
        ("nan.csv", "1.0,2.0\n3.0,NaN\n", 2),
        ("cols.csv", "1.0,2.0\n3.0\n", 2),
        ("text.csv", "1.0,x\n", 1),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let e = intel::read_matrix_csv(&p).unwrap_err();
        assert!(
            matches!(e, FieldsError::Parse { line: l, .. } if l == line),
            "{name}: {e}"
        );
        assert!(
            e.to_string()
                .starts_with(&format!("{}:{line}:", p.display())),
            "{e}"
        );
    }
    let p = dir.join("locs_bad.txt");
    std::fs::write(&p, "1 0.5 1\n2 x 1\n").unwrap();
    assert!(matches!(
        intel::read_mote_locations(&p),
        Err(FieldsError::Parse { line: 2, .. })
    ));
    // A mapping that does not match the number of rows, an unknown mote.
    let rows = dir.join("rows.csv");
    let e = Mapping::in_id_order(&locs, &locs_path, &[1], 2, &rows).unwrap_err();
    assert!(e.to_string().contains("2 data rows"), "{e}");
    let e = Mapping::in_id_order(&locs, &locs_path, &[9], 3, &rows).unwrap_err();
    assert!(e.to_string().contains("dropped mote 9"), "{e}");
}

#[test]
fn dataset_round_trips_and_detects_tampering() {
    let dir_guard = tmp("ds");
    let dir = dir_guard.path();
    let n = 5;
    let t: Vec<f64> = (0..n * 12).map(|i| 20.0 + i as f64 * 0.01).collect();
    let h: Vec<f64> = (0..n * 12).map(|i| 40.0 - i as f64 * 0.01).collect();
    let ds = Dataset::new(n, 4, 3, t, Some(h)).unwrap();
    let random = Split::random(n, 3, 1).unwrap();
    let mut meta = Meta::new(
        SplitKind::Blocked,
        RandomSplit {
            seed: 1,
            train: random.train,
            test: random.test,
        },
        Split::blocked(n, 3).unwrap(),
    );
    ds.save(dir, &mut meta).unwrap();
    let (back, meta2) = Dataset::load(dir).unwrap();
    assert_eq!(back, ds);
    assert_eq!(meta2, meta);
    assert_eq!(meta2.train, vec![0, 1, 2]);
    // numpy's header: magic, little-endian float64, C order, [n, ny, nx].
    let bytes = std::fs::read(dir.join("temperature.npy")).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let header = String::from_utf8_lossy(&bytes[10..80]);
    assert!(
        header.contains("'descr': '<f8'") && header.contains("'fortran_order': False"),
        "{header}"
    );
    assert!(header.contains("'shape': (5, 3, 4"), "{header}");
    // No temporary files left behind.
    let names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
    // A changed array no longer matches its checksum.
    let mut bad = bytes.clone();
    let last = bad.len() - 1;
    bad[last] ^= 1;
    std::fs::write(dir.join("temperature.npy"), bad).unwrap();
    assert!(
        Dataset::load(dir)
            .unwrap_err()
            .to_string()
            .contains("SHA-256")
    );
}

#[test]
fn synthetic_fields_are_seeded_and_have_the_model_variance() {
    let spec = SynthSpec {
        n: 60,
        nx: 16,
        ny: 16,
        mean: 20.0,
        variogram: Variogram::Spherical {
            psill: 2.0,
            range: 6.0,
            nugget: 0.0,
        },
        seed: 3,
    };
    let a = generate(&spec).unwrap();
    assert_eq!(a, generate(&spec).unwrap());
    let b = generate(&SynthSpec {
        seed: 4,
        ..spec.clone()
    })
    .unwrap();
    assert_ne!(a, b);
    let s = FieldStats::of(&a);
    assert!((s.mean - 20.0).abs() < 0.3, "{s:?}");
    assert!((s.std * s.std - 2.0).abs() < 0.5, "{s:?}");
    // Neighbouring cells are correlated, cells beyond the range are not.
    let corr = |dx: usize| {
        let (mut sxy, mut n) = (0.0, 0.0);
        for k in 0..60 {
            for y in 0..16 {
                for x in 0..16 - dx {
                    let i = k * 256 + y * 16 + x;
                    sxy += (a[i] - 20.0) * (a[i + dx] - 20.0);
                    n += 1.0;
                }
            }
        }
        sxy / n / 2.0
    };
    assert!(corr(1) > 0.6, "{}", corr(1));
    assert!(corr(8).abs() < 0.2, "{}", corr(8));
    let linear = SynthSpec {
        variogram: Variogram::Linear {
            slope: 1.0,
            nugget: 0.0,
        },
        ..spec
    };
    assert!(generate(&linear).is_err());
}

fn small_dataset(humidity: bool) -> (Dataset, Meta) {
    let n = 5;
    let t: Vec<f64> = (0..n * 12).map(|i| 20.0 + i as f64 * 0.01).collect();
    let h: Vec<f64> = (0..n * 12).map(|i| 40.0 - i as f64 * 0.01).collect();
    let ds = Dataset::new(n, 4, 3, t, humidity.then_some(h)).unwrap();
    let random = Split::random(n, 3, 1).unwrap();
    let meta = Meta::new(
        SplitKind::Random,
        RandomSplit {
            seed: 1,
            train: random.train,
            test: random.test,
        },
        Split::blocked(n, 3).unwrap(),
    );
    (ds, meta)
}

/// Reliability, no integrity checks: meta.json with an unknown format
/// version, overlapping train/test, duplicate or out-of-range ids, an
/// attribute without its checksum: each refused naming the key.
#[test]
fn dataset_meta_integrity_is_checked_on_load() {
    let dir_guard = tmp("metacheck");
    let dir = dir_guard.path();
    let (ds, mut meta) = small_dataset(true);
    ds.save(dir, &mut meta).unwrap();
    let good: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("meta.json")).unwrap()).unwrap();
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let edits: Vec<(&str, Edit, &str)> = vec![
        (
            "format",
            Box::new(|m| m["format"] = "ipp-fields/9".into()),
            "format",
        ),
        (
            "overlap",
            Box::new(|m| {
                m["random_split"]["test"][0] = m["random_split"]["train"][0].clone();
                m["test"] = m["random_split"]["test"].clone();
            }),
            "appears twice",
        ),
        (
            "duplicate",
            Box::new(|m| m["blocked_split"]["train"][1] = 0.into()),
            "blocked_split: instance 0 appears twice",
        ),
        (
            "range",
            Box::new(|m| m["blocked_split"]["test"][0] = 99.into()),
            "expected below n_instances = 5",
        ),
        (
            "default_split",
            Box::new(|m| m["train"] = serde_json::json!([0])),
            "train/test differ",
        ),
        (
            "checksum",
            Box::new(|m| {
                m["checksums"]
                    .as_object_mut()
                    .unwrap()
                    .remove("humidity.npy");
            }),
            "no entry for humidity.npy",
        ),
        (
            "attribute",
            Box::new(|m| m["attributes"] = serde_json::json!(["temperature", "temperature"])),
            "listed twice",
        ),
        (
            "source",
            Box::new(|m| m["source"] = serde_json::json!({"dataset": "x", "sneaky": 1})),
            "unknown key \"sneaky\"",
        ),
    ];
    for (name, edit, needle) in edits {
        let mut m = good.clone();
        edit(&mut m);
        std::fs::write(dir.join("meta.json"), m.to_string()).unwrap();
        let e = Dataset::load(dir).unwrap_err().to_string();
        assert!(e.contains("meta.json") && e.contains(needle), "{name}: {e}");
    }
}

/// Reliability, `dataset build` is not all-or-nothing: a save replaces the
/// folder as a whole (an old humidity.npy of a dataset that has none goes,
/// a raw/ folder of sources stays), leaves no temporary, clears what a
/// killed save left, and refuses a folder that holds no dataset.
#[test]
fn dataset_saves_replace_the_folder_whole() {
    let root_guard = tmp("swap");
    let root = root_guard.path();
    let dir = root.join("ds");
    let (ds, mut meta) = small_dataset(true);
    ds.save(&dir, &mut meta).unwrap();
    std::fs::create_dir_all(dir.join("raw")).unwrap();
    std::fs::write(dir.join("raw/source.csv"), "1,2\n").unwrap();
    // What a save killed mid-way left beside the folder.
    // (its owner marker, unlocked: the process that held it is gone).
    let stale = root.join(format!(".ds.tmp{}_0abc", u32::MAX));
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("meta.json"), "partial").unwrap();
    std::fs::write(
        stale.join(ipp_atomic::OWNER_FILE),
        format!("ipp {}_0abc\n", u32::MAX),
    )
    .unwrap();
    // A user's file in the dataset that the dataset does not write stays.
    std::fs::write(dir.join("my_mask.npy"), "mine").unwrap();
    let (ds2, mut meta2) = small_dataset(false);
    ds2.save(&dir, &mut meta2).unwrap();
    let (back, m) = Dataset::load(&dir).unwrap();
    assert_eq!(back, ds2);
    assert_eq!(m.attributes, vec!["temperature"]);
    assert!(!dir.join("humidity.npy").exists());
    assert_eq!(
        std::fs::read_to_string(dir.join("my_mask.npy")).unwrap(),
        "mine"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("raw/source.csv")).unwrap(),
        "1,2\n"
    );
    let names: Vec<String> = std::fs::read_dir(root)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["ds"]);
    // A folder of other files is not a dataset: refused, untouched.
    let home = root.join("home");
    std::fs::create_dir_all(&home).unwrap();
    std::fs::write(home.join("notes.txt"), "mine").unwrap();
    let e = ds.save(&home, &mut meta).unwrap_err().to_string();
    assert!(e.contains("no meta.json"), "{e}");
    assert_eq!(
        std::fs::read_to_string(home.join("notes.txt")).unwrap(),
        "mine"
    );
    assert_eq!(std::fs::read_dir(&home).unwrap().count(), 1);
}

/// Reliability, impossible sensor values built a dataset (1e300 C, -273 C,
/// a raw reading of -1e308 C): the processed files refuse them naming the
/// line and column; the raw log skips them as dirt.
#[test]
fn implausible_sensor_values_are_refused_or_skipped() {
    let dir_guard = tmp("plausible");
    let dir = dir_guard.path();
    for (name, text, needle) in [
        (
            "hot.csv",
            "20.0,21.0\n\n20.5,1e300\n",
            ":3: column 2: temperature (C) 1e300",
        ),
        (
            "cold.csv",
            "-273.15,21.0\n",
            ":1: column 1: temperature (C) -273.15",
        ),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let e = intel::read_readings_csv(&p, "temperature (C)", intel::TEMPERATURE_RANGE_C)
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle) && e.contains("plausible"), "{name}: {e}");
    }
    let p = dir.join("wet.csv");
    std::fs::write(&p, "50,101\n").unwrap();
    assert!(intel::read_readings_csv(&p, "humidity (%)", intel::HUMIDITY_RANGE_PCT).is_err());
    std::fs::write(dir.join("mote_locs.txt"), LOCS).unwrap();
    let locs = intel::read_mote_locations(&dir.join("mote_locs.txt")).unwrap();
    let mut log = raw_log();
    log += "2004-03-01 00:17:00.0 9 3 -273.15 40.0 11.04 2.03397\n";
    log += "2004-03-01 00:18:00.0 9 3 -1e308 40.0 11.04 2.03397\n";
    std::fs::write(dir.join("data.txt"), log).unwrap();
    let raw = intel::read_raw_log(&dir.join("data.txt"), &locs, &[], 0.5).unwrap();
    assert_eq!(raw.skipped_lines, 7);
    assert!(
        raw.snapshots
            .temperature
            .iter()
            .flatten()
            .all(|t| (-40.0..=100.0).contains(t))
    );
}

/// Held-out sensors (the real-readings issue): their readings round-trip
/// with the dataset (checksummed, `select` keeps an attribute's), a
/// dataset without them writes no holdout file, and every inconsistency
/// is refused naming the key.
#[test]
fn held_out_readings_round_trip_and_are_checked() {
    use ipp_fields::Attribute;
    use ipp_fields::dataset::Holdout;
    let guard = tmp("holdout");
    let dir = guard.path().join("ds");
    let n = 4;
    let t: Vec<f64> = (0..n * 6).map(|i| 20.0 + i as f64 * 0.1).collect();
    let h: Vec<f64> = (0..n * 6).map(|i| 40.0 - i as f64 * 0.1).collect();
    let random = Split::random(n, 2, 1).unwrap();
    let meta = || {
        Meta::new(
            SplitKind::Random,
            RandomSplit {
                seed: 1,
                train: random.train.clone(),
                test: random.test.clone(),
            },
            Split::blocked(n, 2).unwrap(),
        )
    };
    let held_t: Vec<f64> = (0..n * 2).map(|i| 21.0 + i as f64).collect();
    let held_h: Vec<f64> = (0..n * 2).map(|i| 41.0 + i as f64).collect();
    let ds = Dataset::new(n, 3, 2, t.clone(), Some(h.clone()))
        .unwrap()
        .with_holdout(2, held_t.clone(), Some(held_h.clone()))
        .unwrap();
    let mut m = meta();
    m.holdout = Some(Holdout {
        ids: vec![3, 8],
        chosen: serde_json::json!({"given": true}),
        positions: vec![[0.5, 0.5], [1.5, 1.0]],
    });
    ds.save(&dir, &mut m).unwrap();
    assert!(m.checksums.contains_key("holdout_temperature.npy"));
    assert!(m.checksums.contains_key("holdout_humidity.npy"));
    let (back, m2) = Dataset::load(&dir).unwrap();
    assert_eq!(back, ds);
    assert_eq!(m2, m);
    assert_eq!(back.holdout_len(), 2);
    assert_eq!(
        back.holdout_readings(Attribute::Temperature, 1),
        Some(&held_t[2..4])
    );
    let hum = back.clone().select(Attribute::Humidity).unwrap();
    assert_eq!(
        hum.holdout_readings(Attribute::Temperature, 3),
        Some(&held_h[6..8])
    );
    assert_eq!(back.holdout_readings(Attribute::Temperature, n), None);
    // A tampered readings file is refused, naming it.
    let file = dir.join("holdout_humidity.npy");
    let mut bytes = std::fs::read(&file).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(&file, &bytes).unwrap();
    let e = Dataset::load(&dir).unwrap_err().to_string();
    assert!(
        e.contains("holdout_humidity.npy") && e.contains("SHA-256"),
        "{e}"
    );
    // Saved again without a holdout: the holdout files go.
    let plain = Dataset::new(n, 3, 2, t.clone(), Some(h.clone())).unwrap();
    plain.save(&dir, &mut meta()).unwrap();
    assert!(!dir.join("holdout_temperature.npy").exists());
    assert_eq!(Dataset::load(&dir).unwrap().0.holdout_len(), 0);
    // Readings without ids (or ids without readings) are refused.
    let e = ds.save(&guard.path().join("a"), &mut meta()).unwrap_err();
    assert!(e.to_string().contains("holdout"), "{e}");
    let mut m3 = m.clone();
    let e = plain.save(&guard.path().join("b"), &mut m3).unwrap_err();
    assert!(
        e.to_string().contains("holdout: ids without readings"),
        "{e}"
    );
    // Bad shapes and values.
    let base = || Dataset::new(n, 3, 2, t.clone(), Some(h.clone())).unwrap();
    for (k, tv, hv, want) in [
        (0, held_t.clone(), Some(held_h.clone()), "no sensors"),
        (
            2,
            held_t[..3].to_vec(),
            Some(held_h.clone()),
            "3 values for 4 instances x 2 sensors",
        ),
        (2, held_t.clone(), None, "humidity readings exactly when"),
        (2, vec![f64::NAN; 8], Some(held_h.clone()), "value 0 is NaN"),
    ] {
        let e = base().with_holdout(k, tv, hv).unwrap_err().to_string();
        assert!(e.contains(want), "{want}: {e}");
    }
    // meta.json's holdout is checked: ids ascending, one position each.
    let mut bad = m.clone();
    bad.holdout.as_mut().unwrap().ids = vec![8, 3];
    assert!(bad.check().unwrap_err().contains("ascending"));
    let mut bad = m.clone();
    bad.holdout.as_mut().unwrap().positions.pop();
    assert!(bad.check().unwrap_err().contains("1 positions for 2 ids"));
    let mut bad = m;
    bad.checksums.remove("holdout_temperature.npy");
    assert!(bad.check().unwrap_err().contains("holdout_temperature.npy"));
}
