//! A trained network as an [`ipp_rl::Policy`].

use std::path::Path;

use burn::prelude::*;
use ipp_rl::{EnvError, Observation, Policy};

use crate::error::DqnError;
use crate::net::{QNet, QNetConfig};

/// Greedy actions of a Q-network (weights from [`crate::Dqn::save_weights`]
/// or a checkpoint), on a plain device.
#[derive(Debug)]
pub struct GreedyPolicy {
    net: QNetConfig,
    model: QNet,
    device: Device,
}

impl GreedyPolicy {
    /// The network of shape `net` with the weights in `path`.
    pub fn load(net: QNetConfig, path: &Path, device: Device) -> Result<Self, DqnError> {
        let model = crate::weights::load_module(&net, &device, path)?;
        Ok(GreedyPolicy { net, model, device })
    }

    /// The network's shape.
    pub fn net_config(&self) -> &QNetConfig {
        &self.net
    }

    /// Q-values of one observation.
    pub fn q_values(&self, o: &Observation) -> Result<Vec<f32>, DqnError> {
        self.net.check(o)?;
        let (planes, scalars) = self.net.batch(&[o], &self.device);
        self.model
            .forward(planes, scalars)
            .into_data()
            .try_to_vec::<f32>()
            .map_err(|e| DqnError::Data(e.to_string()))
    }
}

impl Policy for GreedyPolicy {
    fn n_actions(&self) -> usize {
        self.net.actions
    }

    fn action(&self, observation: &Observation) -> Result<usize, EnvError> {
        let q = self
            .q_values(observation)
            .map_err(|e| EnvError::Failed(e.to_string()))?;
        Ok(crate::train::argmax(&q))
    }
}
