//! Building a plan's methods from their configs: `cf-frontier`s expanded
//! into points, names checked, each method with its role.

use std::sync::Arc;

use ipp_eval::{Factory, Method, MethodKind};

use super::super::config::{EvalConfig, MethodConfig};
use super::{MAX_FRONTIER_POINTS, MAX_METHOD_NAME, MAX_METHODS, Role, file_stem};
use crate::policy::{Prototype, TrainedPolicy, ls_labels};

/// One method of the plan: a config entry, or one point of a
/// `cf-frontier` (its probability of the first action).
pub(super) struct Entry<'c> {
    pub(super) name: String,
    cfg: &'c MethodConfig,
    /// Its index in the config's methods.
    pub(super) origin: usize,
    p: Option<f64>,
}

/// The config's methods with every `cf-frontier` expanded: at least one,
/// each frontier of 1 to [`MAX_FRONTIER_POINTS`] points, at most
/// [`MAX_METHODS`] in all.
pub(super) fn expand(methods: &[MethodConfig]) -> Result<Vec<Entry<'_>>, String> {
    if methods.is_empty() {
        return Err("no [[method]]".into());
    }
    for m in methods {
        if let MethodConfig::CfFrontier(f) = m
            && !(1..=MAX_FRONTIER_POINTS).contains(&f.p.len())
        {
            return Err(format!(
                "method {:?}: p has {} points, expected 1 to {MAX_FRONTIER_POINTS}",
                f.name,
                f.p.len()
            ));
        }
    }
    let mut out = Vec::new();
    for (origin, m) in methods.iter().enumerate() {
        match m {
            MethodConfig::CfFrontier(f) => out.extend(f.p.iter().map(|&p| Entry {
                name: format!("{} p={p}", f.name),
                cfg: m,
                origin,
                p: Some(p),
            })),
            _ => out.push(Entry {
                name: m.name().to_string(),
                cfg: m,
                origin,
                p: None,
            }),
        }
    }
    if out.len() > MAX_METHODS {
        return Err(format!(
            "{} methods (cf-frontier points included), at most {MAX_METHODS}",
            out.len()
        ));
    }
    Ok(out)
}

/// Each method's name: non-empty, without commas, quotes, bars, slashes,
/// control characters or a leading dot, at most [`MAX_METHOD_NAME`] bytes,
/// distinct, and with a figure file name of its own.
pub(super) fn check_names(entries: &[Entry<'_>]) -> Result<(), String> {
    let names: Vec<&str> = entries.iter().map(|e| e.name.as_str()).collect();
    for (i, n) in names.iter().enumerate() {
        if n.is_empty()
            || n.starts_with('.')
            || n.contains([',', '"', '|', '/', '\\'])
            || n.chars().any(char::is_control)
        {
            return Err(format!(
                "method {n:?}: name must be non-empty, without commas, quotes, bars, slashes, control characters or a leading dot"
            ));
        }
        if n.len() > MAX_METHOD_NAME {
            return Err(format!(
                "method {n:?}: name of {} bytes, at most {MAX_METHOD_NAME} (it names figure files)",
                n.len()
            ));
        }
        if names[..i].contains(n) {
            return Err(format!("method name {n:?} used twice"));
        }
        if let Some(o) = names[..i].iter().find(|o| file_stem(o) == file_stem(n)) {
            return Err(format!(
                "methods {o:?} and {n:?} would share the figure file name {:?}; rename one",
                file_stem(n)
            ));
        }
    }
    Ok(())
}

/// A custom method of a planner prototype.
pub(super) fn custom<P>(description: String, actions: &[f64], bound: bool, planner: P) -> MethodKind
where
    P: ipp_planners::Planner + Clone + Sync + 'static,
{
    MethodKind::Custom(Factory {
        description,
        choice_labels: ls_labels(actions),
        factory: Arc::new(Prototype(planner)),
        bound,
    })
}

/// A context-free mixture with the given probabilities.
fn mixture(actions: &[f64], probabilities: &[f64]) -> Result<MethodKind, String> {
    let total: f64 = probabilities.iter().sum();
    if probabilities.iter().any(|p| !(0.0..=1.0).contains(p)) || (total - 1.0).abs() > 1e-9 {
        return Err(format!(
            "probabilities = {probabilities:?}, expected one per action in [0, 1] summing to 1"
        ));
    }
    let selector =
        ipp_planners::ContextFree::new(actions, probabilities).map_err(|e| e.to_string())?;
    Ok(custom(
        format!("context-free over LS {actions:?} with P = {probabilities:?}"),
        actions,
        false,
        selector,
    ))
}

/// A method of the config and its role; `None` for CF baselines of a
/// policy (built in phase 2). Errors are the message after
/// `method "<name>": `.
// Long: one match arm per method kind.
pub(super) fn build(
    e: &Entry<'_>,
    cfg: &EvalConfig,
    entries: &[Entry<'_>],
) -> std::result::Result<(Option<Method>, Role), String> {
    let method = |kind| {
        Some(Method {
            name: e.name.clone(),
            kind,
        })
    };
    Ok(match e.cfg {
        MethodConfig::Rand(_) => (method(MethodKind::Rand), Role::Baseline),
        MethodConfig::Gs(_) => (method(MethodKind::Gs), Role::Baseline),
        MethodConfig::Ls(c) => {
            if !(c.r.is_finite() && c.r > 0.0) {
                return Err(format!("r = {}, expected a positive number", c.r));
            }
            (method(MethodKind::Ls { r: c.r }), Role::Baseline)
        }
        MethodConfig::GsTsp(c) if c.initial > cfg.budget.saturating_sub(cfg.seeds.len()) => {
            return Err(format!(
                "initial = {}, expected at most the {} planned samples (budget less seeds)",
                c.initial,
                cfg.budget.saturating_sub(cfg.seeds.len())
            ));
        }
        MethodConfig::GsTsp(c) => (
            method(MethodKind::GsTsp {
                initial: c.initial,
                policy: c.queue,
                solver: c.solver.into(),
            }),
            Role::Baseline,
        ),
        MethodConfig::Rl(c) => {
            if !(0.0..=1.0).contains(&c.epsilon) {
                return Err(format!(
                    "epsilon = {}, expected a number in [0, 1]",
                    c.epsilon
                ));
            }
            let p = TrainedPolicy::load(&c.weights, cfg.budget, c.epsilon)
                .map_err(|e| e.to_string())?;
            let actions = p.card.actions.clone();
            let kind = custom(
                format!("policy {} over LS {actions:?}", c.weights.display()),
                &actions,
                false,
                p.selector,
            );
            (method(kind), Role::Policy { actions })
        }
        MethodConfig::Cf(c) => match (&c.policy, &c.actions, &c.probabilities) {
            (Some(policy), None, None) => {
                let policy = entries
                    .iter()
                    .position(|o| o.name == *policy)
                    .filter(|&i| matches!(entries[i].cfg, MethodConfig::Rl(_)))
                    .ok_or_else(|| {
                        format!("policy {policy:?} is not an rl method of this config")
                    })?;
                (None, Role::ContextFree { policy })
            }
            (None, Some(actions), Some(probabilities)) => {
                (method(mixture(actions, probabilities)?), Role::Mixture)
            }
            _ => {
                return Err(
                    "kind \"cf\" takes either `policy` or `actions` with `probabilities`".into(),
                );
            }
        },
        MethodConfig::CfFrontier(c) => {
            if c.actions.len() != 2 {
                return Err(format!("actions = {:?}, expected two LS radii", c.actions));
            }
            let p = e.p.unwrap_or(0.0);
            (method(mixture(&c.actions, &[p, 1.0 - p])?), Role::Mixture)
        }
        MethodConfig::Oracle(c) => {
            let o = ipp_planners::Oracle::new(&c.actions, c.lookahead, c.base, c.lambda)
                .map_err(|e| e.to_string())?;
            let what = format!(
                "{:?} truth oracle over LS {:?} (base LS-{}, lambda {})",
                c.lookahead, c.actions, c.base, c.lambda
            );
            (method(custom(what, &c.actions, true, o)), Role::Oracle)
        }
        MethodConfig::BeliefRollout(c) => {
            let b = ipp_planners::BeliefRollout::new(&c.actions, c.samples, c.base, c.lambda)
                .map_err(|e| e.to_string())?;
            let what = format!(
                "belief rollout over LS {:?} (K = {}, base LS-{}, lambda {})",
                c.actions, c.samples, c.base, c.lambda
            );
            (method(custom(what, &c.actions, false, b)), Role::Adaptive)
        }
        MethodConfig::Design(c) => {
            let d = ipp_planners::Design::new(c.price, c.distance, c.local_search)
                .map_err(|e| e.to_string())?;
            let what = format!(
                "design (price {}, distance {:?}, local search {})",
                c.price, c.distance, c.local_search
            );
            (method(custom(what, &[], false, d)), Role::Baseline)
        }
        MethodConfig::ExpectedError(c) => {
            let p = ipp_planners::ExpectedError::new(c.price).map_err(|e| e.to_string())?;
            let what = format!("expected error (price {:?})", c.price);
            (method(custom(what, &[], false, p)), Role::Baseline)
        }
    })
}
