//! Train/test splits of a dataset's instances.

use rand::{SeedableRng, rngs::StdRng, seq::SliceRandom};
use serde::{Deserialize, Serialize};

use crate::error::FieldsError;

/// Which split a dataset uses by default.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitKind {
    /// A seeded random split, as the paper made (consecutive snapshots are
    /// near-duplicates, so it leaks between train and test).
    Random,
    /// The first instances train, the rest test (no leak in time).
    Blocked,
}

impl SplitKind {
    /// Its name in configs and `meta.json`: `"random"` or `"blocked"`.
    pub fn name(self) -> &'static str {
        match self {
            SplitKind::Random => "random",
            SplitKind::Blocked => "blocked",
        }
    }
}

impl std::str::FromStr for SplitKind {
    type Err = String;
    /// `"random"` or `"blocked"`, as configs and Python name them; any
    /// other name is refused with the message a config's `split` gets.
    ///
    /// ```
    /// use ipp_fields::split::SplitKind;
    /// assert_eq!("blocked".parse::<SplitKind>(), Ok(SplitKind::Blocked));
    /// assert_eq!(
    ///     "other".parse::<SplitKind>().unwrap_err(),
    ///     "unknown variant `other`, expected `random` or `blocked`"
    /// );
    /// ```
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "random" => Ok(SplitKind::Random),
            "blocked" => Ok(SplitKind::Blocked),
            other => Err(format!(
                "unknown variant `{other}`, expected `random` or `blocked`"
            )),
        }
    }
}

/// Sorted train and test instance indices.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Split {
    /// Training instances, ascending.
    pub train: Vec<usize>,
    /// Test instances, ascending.
    pub test: Vec<usize>,
}

impl Split {
    fn check(n: usize, n_train: usize) -> Result<(), FieldsError> {
        if n_train > n {
            return Err(FieldsError::Setting(format!(
                "split: n_train = {n_train} is more than the {n} instances"
            )));
        }
        Ok(())
    }

    /// `n_train` instances drawn uniformly without replacement with a
    /// `StdRng` seeded by `seed`; the rest test.
    ///
    /// ```
    /// use ipp_fields::split::Split;
    /// let a = Split::random(240, 120, 7).unwrap();
    /// assert_eq!(a, Split::random(240, 120, 7).unwrap());
    /// assert_eq!(a.train.len() + a.test.len(), 240);
    /// ```
    pub fn random(n: usize, n_train: usize, seed: u64) -> Result<Self, FieldsError> {
        Self::check(n, n_train)?;
        let mut idx: Vec<usize> = (0..n).collect();
        idx.shuffle(&mut StdRng::seed_from_u64(seed));
        let mut train = idx[..n_train].to_vec();
        let mut test = idx[n_train..].to_vec();
        train.sort_unstable();
        test.sort_unstable();
        Ok(Split { train, test })
    }

    /// The first `n_train` instances train, the others test.
    pub fn blocked(n: usize, n_train: usize) -> Result<Self, FieldsError> {
        Self::check(n, n_train)?;
        Ok(Split {
            train: (0..n_train).collect(),
            test: (n_train..n).collect(),
        })
    }
}
