//! End-to-end tests of the `ipp` binary: one integration-test binary, one
//! module per area.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
mod dataset;
mod docs;
mod eval;
mod krige;
mod reliability;
mod sweep;
mod train;
