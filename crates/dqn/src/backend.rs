//! The burn backend a run trains and acts on, chosen at run time among
//! those compiled in.

use burn::prelude::Device;
use serde::{Deserialize, Serialize};

use crate::error::DqnError;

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
    /// Every backend, in the order of the enum.
    pub const ALL: [Backend; 3] = [Backend::Flex, Backend::Ndarray, Backend::Libtorch];

    /// The backend's name as configs spell it.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Flex => "flex",
            Backend::Ndarray => "ndarray",
            Backend::Libtorch => "libtorch",
        }
    }

    /// The cargo feature of this crate that adds the backend.
    pub fn feature(self) -> &'static str {
        match self {
            Backend::Flex => "flex",
            Backend::Ndarray => "ndarray",
            Backend::Libtorch => "tch",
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
    pub fn device(self) -> Result<Device, DqnError> {
        match self {
            #[cfg(feature = "flex")]
            Backend::Flex => Ok(Device::flex()),
            #[cfg(feature = "ndarray")]
            #[allow(deprecated)]
            Backend::Ndarray => Ok(Device::ndarray()),
            #[cfg(feature = "tch")]
            #[allow(deprecated)]
            Backend::Libtorch => Ok(Device::libtorch()),
            #[allow(unreachable_patterns)]
            _ => Err(DqnError::Config(format!(
                "backend `{self}` is not in this build; rebuild with `--features {}`",
                self.feature()
            ))),
        }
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
        Backend::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Backend::ALL.iter().map(|b| b.name()).collect();
                DqnError::Config(format!(
                    "unknown backend `{s}`; expected one of {}",
                    names.join(", ")
                ))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_absent_backends_are_errors() {
        for b in Backend::ALL {
            let name = b.name();
            assert_eq!(name.parse::<Backend>().unwrap(), b);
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
