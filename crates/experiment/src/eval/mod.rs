//! The evaluation plan: methods x fields x runs, the two-phase build of
//! context-free baselines, the figures' episodes and the RL-vs-CF
//! comparison.
//!
//! [`EvalPlan::load`] reads and checks a config (every error before any
//! episode runs), [`EvalPlan::run`] runs every episode, and
//! [`Evaluation::write`] writes the tables and figures. [`Shard`]s split
//! the episodes over machines; [`read_shards`] and [`EvalPlan::merged`] put
//! them back together, byte-identically.

mod cf;
mod config;
pub mod headroom;
mod method;
mod plan;
mod shard;

pub use cf::{CfReport, CfRow};
pub use config::{
    BeliefRolloutConfig, CfComparisonConfig, CfConfig, CfFrontierConfig, EvalConfig, FieldSet,
    Figure1Config, GsTspConfig, HeadroomConfig, HeadroomGroup, LsConfig, MethodConfig, Named,
    OracleConfig, PriorConfig, RlConfig, SolverName, TestKind,
};
pub use method::Role;
pub use plan::{EvalPlan, Evaluation, MAX_FRONTIER_POINTS, MAX_METHOD_NAME, MAX_METHODS, MAX_RUNS};
pub use shard::{MAX_SHARDS, SHARD_FILE, SHARD_FORMAT, Shard, read_shards};
