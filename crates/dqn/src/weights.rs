//! Weights files: a network's parameters saved (atomically) and loaded,
//! apart from the agent that trains them.

use std::path::Path;

use burn::prelude::*;

use crate::error::DqnError;
use crate::net::{QNet, QNetConfig};

pub(crate) fn file_err(path: &Path, msg: impl std::fmt::Display) -> DqnError {
    DqnError::File {
        path: path.to_path_buf(),
        msg: msg.to_string(),
    }
}

/// Saves a module's weights (burnpack) to `path` atomically and durably.
pub(crate) fn save_module(module: &QNet, path: &Path) -> Result<(), DqnError> {
    ipp_atomic::write_with(path, |tmp| {
        module
            .clone()
            .save_file(tmp)
            .map(|_| ())
            .map_err(|e| e.to_string())
    })
    .map_err(|e| file_err(path, e.source))
}

/// A network of shape `net` on `device` with the weights in `path`.
pub(crate) fn load_module(
    net: &QNetConfig,
    device: &Device,
    path: &Path,
) -> Result<QNet, DqnError> {
    if !path.is_file() {
        return Err(file_err(path, "no such weights file"));
    }
    net.check_shape()
        .map_err(|e| file_err(path, format!("the network's shape: {e}")))?;
    net.init(device)
        .try_load_file(path)
        .map_err(|e| file_err(path, format!("not weights of this network: {e}")))
}
