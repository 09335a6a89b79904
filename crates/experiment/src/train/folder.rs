//! The training run folder: its files, and the CSV logs as typed rows
//! written and read through one definition.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{ExperimentError, Result};

/// A row of one of the run's CSV files: the header, the line and its
/// parse are defined together, so what is written is what is read back.
pub trait CsvRow: Sized {
    /// The header line (no newline).
    const HEADER: &'static str;
    /// The row as a line (no newline).
    fn line(&self) -> String;
    /// A line back into a row; `None` if it is not one.
    fn parse(line: &str) -> Option<Self>;
}

/// `train.csv`: one row per training episode.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainRow {
    /// Episode number, from 0.
    pub episode: u64,
    /// Environment steps after it.
    pub timesteps: u64,
    /// Sum of rewards.
    pub reward: f64,
    /// RMSE after its last sample.
    pub final_rmse: f64,
    /// Distance travelled.
    pub final_distance: f64,
    /// Epsilon at its last step.
    pub epsilon: f64,
    /// Mean loss of its gradient steps (NaN if none).
    pub loss: f64,
}

/// `validation.csv`: one row per validation.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ValidationRow {
    /// Environment steps at the validation.
    pub timesteps: u64,
    /// Training episodes by then.
    pub episodes: u64,
    /// Mean episode reward over the validation episodes.
    pub mean_reward: f64,
    /// Mean final RMSE.
    pub mean_final_rmse: f64,
    /// Mean final distance.
    pub mean_final_distance: f64,
}

/// `validation_baselines.csv`: one action's LS planner alone on the
/// validation episodes.
#[derive(Clone, Debug, PartialEq)]
pub struct BaselineRow {
    /// `LS-<R>`.
    pub planner: String,
    /// Mean final RMSE.
    pub mean_final_rmse: f64,
    /// Mean final distance.
    pub mean_final_distance: f64,
}

fn fields<const N: usize>(line: &str) -> Option<[&str; N]> {
    let v: Vec<&str> = line.split(',').collect();
    v.try_into().ok()
}

impl CsvRow for TrainRow {
    const HEADER: &'static str = "episode,timesteps,reward,final_rmse,final_distance,epsilon,loss";
    fn line(&self) -> String {
        format!(
            "{},{},{},{},{},{},{}",
            self.episode,
            self.timesteps,
            self.reward,
            self.final_rmse,
            self.final_distance,
            self.epsilon,
            self.loss
        )
    }
    fn parse(line: &str) -> Option<Self> {
        let [e, t, r, rmse, d, eps, l] = fields(line)?;
        Some(TrainRow {
            episode: e.parse().ok()?,
            timesteps: t.parse().ok()?,
            reward: r.parse().ok()?,
            final_rmse: rmse.parse().ok()?,
            final_distance: d.parse().ok()?,
            epsilon: eps.parse().ok()?,
            loss: l.parse().ok()?,
        })
    }
}

impl CsvRow for ValidationRow {
    const HEADER: &'static str =
        "timesteps,episodes,mean_reward,mean_final_rmse,mean_final_distance";
    fn line(&self) -> String {
        format!(
            "{},{},{},{},{}",
            self.timesteps,
            self.episodes,
            self.mean_reward,
            self.mean_final_rmse,
            self.mean_final_distance
        )
    }
    fn parse(line: &str) -> Option<Self> {
        let [t, e, r, rmse, d] = fields(line)?;
        Some(ValidationRow {
            timesteps: t.parse().ok()?,
            episodes: e.parse().ok()?,
            mean_reward: r.parse().ok()?,
            mean_final_rmse: rmse.parse().ok()?,
            mean_final_distance: d.parse().ok()?,
        })
    }
}

impl CsvRow for BaselineRow {
    const HEADER: &'static str = "planner,mean_final_rmse,mean_final_distance";
    fn line(&self) -> String {
        format!(
            "{},{},{}",
            self.planner, self.mean_final_rmse, self.mean_final_distance
        )
    }
    fn parse(line: &str) -> Option<Self> {
        let [p, rmse, d] = fields(line)?;
        Some(BaselineRow {
            planner: p.to_string(),
            mean_final_rmse: rmse.parse().ok()?,
            mean_final_distance: d.parse().ok()?,
        })
    }
}

/// The stem of the best validation's weights and card in a run folder.
pub const BEST: &str = "best_model";

/// A run folder (see the crate docs for its files).
#[derive(Clone, Debug)]
pub struct RunFolder {
    dir: PathBuf,
}

impl RunFolder {
    /// The run folder at `dir` (nothing is read or made).
    pub fn new(dir: &Path) -> Self {
        RunFolder {
            dir: dir.to_path_buf(),
        }
    }

    /// Its path.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// A file in it.
    pub fn file(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// `config.toml`, the config copied at the start.
    pub fn config(&self) -> PathBuf {
        self.file("config.toml")
    }

    /// True if `ipp train` made this folder: it holds the marker
    /// [`RUN_MARKER`] (written before anything else), or, for runs made
    /// before the marker, a `config.toml` beside a `train.csv` that starts
    /// with ipp's header. Only such a folder is ever written into again
    /// (restarted, resumed, its checkpoints replaced).
    pub fn is_ipp_run(&self) -> bool {
        use std::io::Read as _;
        if std::fs::symlink_metadata(self.file(RUN_MARKER)).is_ok_and(|m| m.is_file()) {
            return true;
        }
        let want = format!("{}\n", TrainRow::HEADER);
        let mut head = Vec::new();
        self.config().is_file()
            && ipp_atomic::open_regular(&self.file("train.csv"), ipp_atomic::MAX_DATA_FILE)
                .and_then(|f| f.take(want.len() as u64).read_to_end(&mut head))
                .is_ok()
            && head == want.as_bytes()
    }

    /// True if it already holds a run (a checkpoint or a training log).
    pub fn holds_run(&self) -> bool {
        self.file("latest").exists() || self.file("train.csv").exists()
    }

    /// Reads every row of the CSV `name` (rows that do not parse are
    /// skipped); an error names the file.
    pub fn read_rows<R: CsvRow>(&self, name: &str) -> Result<Vec<R>> {
        let p = self.file(name);
        let text = ipp_atomic::read_text(&p, ipp_atomic::MAX_DATA_FILE)
            .map_err(|e| ExperimentError::input(&p, format!("cannot read: {e}")))?;
        Ok(text.lines().skip(1).filter_map(R::parse).collect())
    }

    /// Writes the CSV `name` with `rows` (atomically).
    pub fn write_rows<R: CsvRow>(&self, name: &str, rows: &[R]) -> Result<()> {
        let mut text = format!("{}\n", R::HEADER);
        for r in rows {
            text.push_str(&r.line());
            text.push('\n');
        }
        ipp_atomic::write(&self.file(name), text.as_bytes())?;
        Ok(())
    }

    /// Makes `name` a CSV with its header and the existing rows that
    /// `keep` accepts (none on a fresh run), atomically.
    pub fn cut_rows<R: CsvRow>(&self, name: &str, keep: impl Fn(&R) -> bool) -> Result<()> {
        let rows: Vec<R> = if self.file(name).is_file() {
            self.read_rows(name)?
        } else {
            Vec::new()
        };
        let kept: Vec<R> = rows.into_iter().filter(|r| keep(r)).collect();
        self.write_rows(name, &kept)
    }

    /// A log to append rows or lines to.
    pub fn append(&self, name: &str) -> Result<Appender> {
        let path = self.file(name);
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| ExperimentError::io(&path, e))?;
        Ok(Appender {
            path,
            w: std::io::BufWriter::new(f),
        })
    }

    /// Copies the best model (weights, then card) from this folder into
    /// `to`, each file atomically; whether there was one.
    pub fn copy_best(&self, to: &Path) -> Result<bool> {
        let mut any = false;
        for ext in ["bpk", "json"] {
            let src = self.file(&format!("{BEST}.{ext}"));
            if src.is_file() {
                let bytes = ipp_atomic::read_bytes(&src, u64::MAX)
                    .map_err(|e| ExperimentError::io(&src, e))?;
                ipp_atomic::write(&to.join(format!("{BEST}.{ext}")), &bytes)?;
                any = true;
            }
        }
        Ok(any)
    }

    /// Removes the best model's files.
    pub fn remove_best(&self) -> Result<()> {
        for ext in ["bpk", "json"] {
            let f = self.file(&format!("{BEST}.{ext}"));
            if f.is_file() {
                std::fs::remove_file(&f).map_err(|e| ExperimentError::io(&f, e))?;
            }
        }
        Ok(())
    }
}

/// The marker file of a run folder made by `ipp train`.
pub const RUN_MARKER: &str = ".ipp-run";

/// An append-only log of a run folder, flushed after every write (so that
/// `tail -f` follows a run).
pub struct Appender {
    path: PathBuf,
    w: std::io::BufWriter<std::fs::File>,
}

impl Appender {
    /// Appends a row.
    pub fn row<R: CsvRow>(&mut self, row: &R) -> Result<()> {
        self.line(&row.line())
    }

    /// Appends a line.
    pub fn line(&mut self, line: &str) -> Result<()> {
        writeln!(self.w, "{line}")
            .and_then(|()| self.w.flush())
            .map_err(|e| ExperimentError::io(&self.path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_read_back_as_written() {
        let t = TrainRow {
            episode: 3,
            timesteps: 48,
            reward: -1.25e-4,
            final_rmse: 0.1 + 0.2,
            final_distance: 171.5,
            epsilon: 0.05,
            loss: f64::NAN,
        };
        let line = t.line();
        assert_eq!(line, "3,48,-0.000125,0.30000000000000004,171.5,0.05,NaN");
        let back = TrainRow::parse(&line).unwrap();
        assert_eq!(back.line(), line);
        let v = ValidationRow {
            timesteps: 5000,
            episodes: 417,
            mean_reward: f64::INFINITY,
            mean_final_rmse: 0.572,
            mean_final_distance: 176.7,
        };
        assert_eq!(ValidationRow::parse(&v.line()), Some(v));
        assert_eq!(ValidationRow::HEADER.split(',').count(), 5);
        assert!(ValidationRow::parse("1,2,3").is_none());
        assert!(TrainRow::parse(TrainRow::HEADER).is_none());
    }

    #[test]
    fn cut_rows_keeps_what_the_checkpoint_covers() {
        let dir = std::env::temp_dir().join(format!("ipp-exp-rows-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let f = RunFolder::new(&dir);
        let rows: Vec<BaselineRow> = (1..=3)
            .map(|r| BaselineRow {
                planner: format!("LS-{r}"),
                mean_final_rmse: 0.5,
                mean_final_distance: f64::from(r),
            })
            .collect();
        f.write_rows("b.csv", &rows).unwrap();
        f.cut_rows::<BaselineRow>("b.csv", |r| r.mean_final_distance < 2.5)
            .unwrap();
        assert_eq!(f.read_rows::<BaselineRow>("b.csv").unwrap(), rows[..2]);
        // A missing file becomes its header alone.
        f.cut_rows::<TrainRow>("train.csv", |_| true).unwrap();
        assert_eq!(
            std::fs::read_to_string(dir.join("train.csv")).unwrap(),
            format!("{}\n", TrainRow::HEADER)
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
