//! `ipp-workspace-hack`: no code. This crate's one job is feature
//! unification: the `ipp` binary depends on it so that building the
//! binary (the README's run command) turns on the same dependency features
//! as building the whole workspace with its dev-dependencies (the README's
//! test command). Both then share one build of every dependency; the
//! second command compiles only the workspace's own crates and the
//! test-only dependencies. See its Cargo.toml for the list and the test
//! that keeps it complete.
