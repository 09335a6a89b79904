//! The burn backend a run trains and acts on, chosen at run time among
//! those compiled in.

use burn::prelude::Device;
use serde::{Deserialize, Serialize};

use crate::train::DqnError;

/// A burn CPU backend. Which ones exist depends on the crate's cargo
/// features: `flex` (default), `ndarray`, `tch` (LibTorch).
///
/// Weights files do not depend on the backend: a policy trained on one
/// loads on any other. A run repeats bit-identically only on the backend
/// (and thread count) it was trained on.
///
/// ```
/// use ipp_dqn::Backend;
/// let b: Backend = "flex".parse().unwrap();
/// assert_eq!(b, Backend::Flex);
/// assert!("cuda".parse::<Backend>().is_err());
/// # #[cfg(feature = "flex")]
/// let _device = b.device().unwrap();
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// burn-flex, burn's pure-Rust CPU backend (feature `flex`, the default).
    #[default]
    Flex,
    /// burn-ndarray (feature `ndarray`; deprecated in burn 0.22, the design
    /// card's backend; about 30x slower than flex here).
    Ndarray,
    /// burn-tch on LibTorch's CPU device (feature `tch`; deprecated in burn
    /// 0.22). Needs libtorch 2.9 at build and run time, e.g. PyTorch 2.9's
    /// wheel with `LIBTORCH_USE_PYTORCH=1` (docs/rl.md).
    Libtorch,
}

impl Backend {
    /// Every backend's name, in the order of the enum.
    pub const NAMES: [&'static str; 3] = ["flex", "ndarray", "libtorch"];

    /// The backend's name as configs spell it.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Flex => "flex",
            Backend::Ndarray => "ndarray",
            Backend::Libtorch => "libtorch",
        }
    }

    /// Whether this build has the backend.
    pub fn compiled(self) -> bool {
        match self {
            Backend::Flex => cfg!(feature = "flex"),
            Backend::Ndarray => cfg!(feature = "ndarray"),
            Backend::Libtorch => cfg!(feature = "tch"),
        }
    }

    /// The backend's (CPU) device, or [`DqnError::Config`] when this build
    /// lacks it (naming the cargo feature that adds it).
    #[allow(unreachable_code)]
    pub fn device(self) -> Result<Device, DqnError> {
        match self {
            #[cfg(feature = "flex")]
            Backend::Flex => return Ok(Device::flex()),
            #[cfg(feature = "ndarray")]
            Backend::Ndarray => return Ok(Device::ndarray()),
            #[cfg(feature = "tch")]
            #[allow(deprecated)]
            Backend::Libtorch => return Ok(Device::libtorch()),
            #[allow(unreachable_patterns)]
            _ => {}
        }
        let feature = match self {
            Backend::Flex => "flex",
            Backend::Ndarray => "ndarray",
            Backend::Libtorch => "tch",
        };
        Err(DqnError::Config(format!(
            "backend `{}` is not in this build; rebuild with `--features {feature}`",
            self.name()
        )))
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Backend {
    type Err = DqnError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "flex" => Ok(Backend::Flex),
            "ndarray" => Ok(Backend::Ndarray),
            "libtorch" => Ok(Backend::Libtorch),
            _ => Err(DqnError::Config(format!(
                "unknown backend `{s}`; expected one of {}",
                Backend::NAMES.join(", ")
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_absent_backends_are_errors() {
        for name in Backend::NAMES {
            let b: Backend = name.parse().unwrap();
            assert_eq!(b.name(), name);
            assert_eq!(b.to_string(), name);
            let d = b.device();
            assert_eq!(d.is_ok(), b.compiled(), "{name}");
            if let Err(e) = d {
                assert!(e.to_string().contains("--features"), "{e}");
            }
        }
        #[cfg(feature = "flex")]
        assert!(Backend::Flex.compiled(), "flex is the default feature");
        let e = "torch".parse::<Backend>().unwrap_err().to_string();
        assert!(e.contains("flex, ndarray, libtorch"), "{e}");
    }
}
