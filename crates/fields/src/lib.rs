//! `ipp-fields`: the spatial fields ipp plans over, and where they come
//! from.
//!
//! This crate's one job is field datasets: a [`Dataset`] of `n` fields on an
//! `nx x ny` cell grid (the paper's 32 x 32), its on-disk format (`.npy`
//! arrays indexed `[k, y, x]` plus `meta.json`), and the builders that make
//! one:
//!
//! * [`intel`]: the Intel Berkeley Research Lab temperatures and humidities,
//!   from the pre-processed 50-sensor CSV files or from the raw `data.txt`
//!   log, kriged (spherical Ordinary Kriging, `ipp-geostat`) onto the cell
//!   grid over the motes' bounding box;
//! * [`synth`]: seeded Gaussian random fields with a chosen variogram.
//!
//! Splits (seeded random, or time-blocked) are in [`split`]. Nothing here
//! reads a config file or prints: the runner does that.
//!
//! ```
//! use ipp_fields::{Dataset, split::Split};
//! let ds = Dataset::new(4, 3, 2, vec![1.0; 24], None).unwrap();
//! assert_eq!(ds.field(1).unwrap().len(), 6); // nx * ny
//! let s = Split::blocked(10, 6).unwrap();
//! assert_eq!(s.train, vec![0, 1, 2, 3, 4, 5]);
//! ```

pub mod dataset;
pub mod error;
pub mod intel;
pub mod split;
pub mod synth;

pub use dataset::{Attribute, Dataset, FieldStats, write_atomic};
pub use error::FieldsError;
