//! Training runs: the config, the run folder, validation with its
//! reference baselines, the best model kept in the checkpoint state, and
//! the loop that ties them to the DQN agent.
//!
//! A run folder (default `runs/<config name>/`) holds:
//! * `config.toml`: the config, copied at the start (a resume reads it);
//! * `train.csv`: one [`TrainRow`] per training episode;
//! * `validation.csv`: every `validate_every` steps, a [`ValidationRow`]:
//!   the greedy policy on each validation field (`validation_runs` noise
//!   seeds each);
//! * `validation_baselines.csv`: each action's LS planner alone on the
//!   validation episodes ([`BaselineRow`]), for reference;
//! * `train.log`: events with wall-clock times (start, validation,
//!   checkpoints, resumes and whether the replay buffer was restored);
//! * `ckpt-<timesteps>/` and `latest`: the newest checkpoint (with a copy
//!   of the best model and, in its state, the best validation's RMSE);
//! * `model.bpk` + `model.json`: the final weights and their
//!   [`ModelCard`](crate::ModelCard), what `ipp eval` loads;
//! * `best_model.bpk` + `best_model.json`: the weights of the validation
//!   with the lowest final RMSE so far (stable-baselines3's best model);
//! * `learning_curve.png`: episode rewards with their rolling mean, and
//!   final RMSE of training and validation.
//!
//! The CSVs are a function of the config (same config and seed, same
//! rows); `train.log` is not (it has times). A resume cuts both CSVs to
//! the checkpoint, so a resumed run's files equal an uninterrupted one's
//! when the replay buffer was saved.

mod config;
mod folder;
mod run;
mod validation;

pub use config::{TrainConfig, TrainPlan};
pub use folder::{
    Appender, BEST, BaselineRow, CsvRow, RUN_MARKER, RunFolder, TrainRow, ValidationRow,
};
pub use run::{
    CheckReport, Outcome, Progress, Start, TrainObserver, check, plot_learning_curve, train,
};
pub use validation::{Validation, validation_seed};
