//! The methods of an evaluation as its reports see them: each one's role
//! (what the headroom and CF reports group it by) and the file stem its
//! figures are named by. Its own module so that the plan, the CF report
//! and the headroom report all depend on it, not on each other.

/// What a method is to the plan: a baseline, a context-free mixture, a
/// trained policy (with its LS actions), the context-free baseline of the
/// policy at an index of the plan's methods, a truth oracle or a
/// non-learned adaptive selector.
#[derive(Clone, Debug, PartialEq)]
pub enum Role {
    /// A planner of `ipp-planners`.
    Baseline,
    /// A context-free mixture with given probabilities.
    Mixture,
    /// A truth oracle: a bound, it reads the ground truth.
    Oracle,
    /// An adaptive selector that learns nothing (the belief rollout).
    Adaptive,
    /// A trained policy over these LS radii.
    Policy {
        /// Its LS radii, in action order.
        actions: Vec<f64>,
    },
    /// The context-free baseline of the policy at this method index.
    ContextFree {
        /// Index of its policy among the methods.
        policy: usize,
    },
}

/// A method name as part of a file name: lower case, spaces as `_`.
pub(crate) fn file_stem(name: &str) -> String {
    name.to_lowercase().replace(' ', "_")
}
