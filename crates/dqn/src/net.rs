//! The Q-network.

use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{LeakyRelu, LeakyReluConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;

/// The widths of the Q-network a user chooses (a config's `[network]`);
/// the paper's by default. Every field is optional when deserialised
/// (missing ones take these defaults); unknown ones are errors.
///
/// ```
/// use ipp_dqn::NetWidths;
/// let w = NetWidths::default();
/// assert_eq!((w.conv.as_slice(), w.scalar_width, w.hidden), (&[64, 128, 256, 256][..], 8, 1024));
/// assert!(w.check(32, 32).is_ok());
/// assert!(NetWidths { conv: vec![0], ..w }.check(32, 32).is_err());
/// ```
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetWidths {
    /// Convolution widths (each halves the planes by pooling).
    pub conv: Vec<usize>,
    /// Width of the scalar branch.
    pub scalar_width: usize,
    /// Width of the hidden layer.
    pub hidden: usize,
}

impl Default for NetWidths {
    /// The paper's: `conv = [64, 128, 256, 256]`, 8, 1024.
    fn default() -> Self {
        NetWidths {
            conv: vec![64, 128, 256, 256],
            scalar_width: 8,
            hidden: 1024,
        }
    }
}

impl NetWidths {
    /// Checks the widths for `height x width` planes: every width positive,
    /// no more convolutions than halvings of the smaller side.
    pub fn check(&self, height: usize, width: usize) -> Result<(), crate::DqnError> {
        let halvings = height.min(width).max(1).ilog2() as usize;
        if self.conv.len() > halvings || self.conv.contains(&0) {
            return Err(crate::DqnError::Config(format!(
                "conv: expected at most {halvings} positive widths ({height} x {width} planes)"
            )));
        }
        if self.hidden == 0 || self.scalar_width == 0 {
            return Err(crate::DqnError::Config(
                "hidden / scalar_width: expected at least 1".into(),
            ));
        }
        let widest = self
            .conv
            .iter()
            .chain([&self.hidden, &self.scalar_width])
            .max();
        if widest.is_some_and(|&w| w > MAX_WIDTH) {
            return Err(crate::DqnError::Config(format!(
                "conv / hidden / scalar_width: expected at most {MAX_WIDTH} (the paper's widest is 1024)"
            )));
        }
        Ok(())
    }
}

/// The widest layer a network may have (refused above it before anything
/// is allocated: 65 536 units; the paper's widest is 1024).
pub const MAX_WIDTH: usize = 1 << 16;

impl QNetConfig {
    /// Checks a network read from a file (a model card, a checkpoint):
    /// every size positive, the widths within [`MAX_WIDTH`], planes at
    /// most 1024 x 1024 with at most 64 channels, at most 64 actions.
    pub fn check_shape(&self) -> Result<(), crate::DqnError> {
        let bad = |m: String| Err(crate::DqnError::Config(m));
        if self.channels == 0 || self.channels > 64 {
            return bad(format!("channels = {}: expected 1 to 64", self.channels));
        }
        if !(1..=1024).contains(&self.height) || !(1..=1024).contains(&self.width) {
            return bad(format!(
                "planes {} x {}: expected 1 to 1024 on each side",
                self.height, self.width
            ));
        }
        if self.scalars > 64 || self.actions == 0 || self.actions > 64 {
            return bad(format!(
                "scalars = {}, actions = {}: expected at most 64 scalars and 1 to 64 actions",
                self.scalars, self.actions
            ));
        }
        NetWidths {
            conv: self.conv.clone(),
            scalar_width: self.scalar_width,
            hidden: self.hidden,
        }
        .check(self.height, self.width)?;
        self.check_cost()
    }

    /// The network's weights and the activations of one sample's forward
    /// pass, in values (`None` past `u64`): what its size costs in memory,
    /// known before anything is allocated.
    pub fn cost(&self) -> Option<(u64, u64)> {
        let u = |x: usize| u64::try_from(x).ok();
        let (mut params, mut acts) = (0u64, 0u64);
        let (mut cin, mut h, mut w) = (u(self.channels)?, u(self.height)?, u(self.width)?);
        for &c in &self.conv {
            let c = u(c)?;
            params = params.checked_add(cin.checked_mul(c)?.checked_mul(9)?.checked_add(c)?)?;
            acts = acts.checked_add(c.checked_mul(h)?.checked_mul(w)?)?;
            (cin, h, w) = (c, (h / 2).max(1), (w / 2).max(1));
        }
        let features = cin.checked_mul(h)?.checked_mul(w)?;
        let (sw, hidden, actions) = (u(self.scalar_width)?, u(self.hidden)?, u(self.actions)?);
        let scalar = u(self.scalars)?.checked_mul(sw)?.checked_add(sw)?;
        let joined = features.checked_add(if self.scalars > 0 { sw } else { 0 })?;
        let dense = joined
            .checked_mul(hidden)?
            .checked_add(hidden)?
            .checked_add(hidden.checked_mul(actions)?.checked_add(actions)?)?;
        params = params.checked_add(scalar)?.checked_add(dense)?;
        acts = acts
            .checked_add(features)?
            .checked_add(hidden)?
            .checked_add(actions)?;
        Some((params, acts))
    }

    /// Refuses a network whose weights exceed [`MAX_PARAMETERS`] or whose
    /// forward pass for one sample exceeds [`MAX_ACTIVATIONS`] values (a
    /// training step holds a batch of them, the optimizer three copies of
    /// the weights): checked before anything is allocated.
    pub fn check_cost(&self) -> Result<(), crate::DqnError> {
        match self.cost() {
            Some((p, a)) if p <= MAX_PARAMETERS && a <= MAX_ACTIVATIONS => Ok(()),
            Some((p, a)) => Err(crate::DqnError::Config(format!(
                "network: {p} weights and {a} activations per sample, at most {MAX_PARAMETERS} and {MAX_ACTIVATIONS} (the paper's has about 2.0e6 and 1.6e5); use narrower layers"
            ))),
            None => Err(crate::DqnError::Config(
                "network: its size overflows; use narrower layers".into(),
            )),
        }
    }
}

/// The most weights a network may have (2^26, 256 MB as f32; the paper's
/// has about 2 million).
pub const MAX_PARAMETERS: u64 = 1 << 26;

/// The most activations one sample's forward pass may have (2^22; the
/// paper's has about 160 thousand).
pub const MAX_ACTIVATIONS: u64 = 1 << 22;

/// Shape and widths of the Q-network.
///
/// The paper's network: `conv = [64, 128, 256, 256]` (3x3 convolutions,
/// each followed by LeakyReLU and 2x2 max pooling, 32 -> 2, so 1024
/// features), the scalar through `Linear(1, 8)` + LeakyReLU, both
/// concatenated into `Linear(1032, 1024)` + LeakyReLU and `Linear(1024,
/// |A|)`. With `conv` empty the planes are flattened directly (tiny test
/// networks, non-image observations).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QNetConfig {
    /// Input planes.
    pub channels: usize,
    /// Plane height.
    pub height: usize,
    /// Plane width.
    pub width: usize,
    /// Scalar features.
    pub scalars: usize,
    /// Convolution widths (each halves the planes by pooling).
    pub conv: Vec<usize>,
    /// Width of the scalar branch (the paper's 8).
    pub scalar_width: usize,
    /// Width of the hidden layer (the paper's 1024).
    pub hidden: usize,
    /// Actions.
    pub actions: usize,
}

impl QNetConfig {
    /// The paper's network for `channels x 32 x 32` planes, one scalar and
    /// `actions` actions.
    pub fn paper(channels: usize, actions: usize) -> Self {
        Self::with_widths(channels, 32, 32, 1, actions, &NetWidths::default())
    }

    /// A network for `channels x height x width` planes, `scalars`
    /// scalars and `actions` actions with the given widths.
    pub fn with_widths(
        channels: usize,
        height: usize,
        width: usize,
        scalars: usize,
        actions: usize,
        widths: &NetWidths,
    ) -> Self {
        QNetConfig {
            channels,
            height,
            width,
            scalars,
            conv: widths.conv.clone(),
            scalar_width: widths.scalar_width,
            hidden: widths.hidden,
            actions,
        }
    }

    /// Checks that `o` has this network's input shape.
    pub(crate) fn check(&self, o: &ipp_rl::Observation) -> Result<(), crate::DqnError> {
        let want = [self.channels, self.height, self.width, self.scalars];
        let got = [o.channels, o.height, o.width, o.scalars.len()];
        if got != want || o.planes.len() != o.channels * o.height * o.width {
            return Err(crate::DqnError::Shape { got, want });
        }
        Ok(())
    }

    /// A batch of (checked) observations as the network's input tensors on
    /// `device`; exactly `max(scalars, 1)` scalars per observation.
    pub(crate) fn batch(
        &self,
        obs: &[&ipp_rl::Observation],
        device: &Device,
    ) -> (Tensor<4>, Tensor<2>) {
        use burn::tensor::TensorData;
        let b = obs.len();
        let (c, h, w, s) = (self.channels, self.height, self.width, self.scalars.max(1));
        let mut planes = Vec::with_capacity(b * c * h * w);
        let mut scalars = Vec::with_capacity(b * s);
        for o in obs {
            planes.extend_from_slice(&o.planes);
            for k in 0..s {
                scalars.push(o.scalars.get(k).copied().unwrap_or(0.0));
            }
        }
        (
            Tensor::from_data(TensorData::new(planes, [b, c, h, w]), device),
            Tensor::from_data(TensorData::new(scalars, [b, s]), device),
        )
    }

    fn features(&self) -> usize {
        if self.conv.is_empty() {
            return self.channels * self.height * self.width;
        }
        let shrink = 1usize << self.conv.len();
        self.conv[self.conv.len() - 1]
            * (self.height / shrink).max(1)
            * (self.width / shrink).max(1)
    }

    /// Builds the network on `device` (weights from burn's RNG: seed the
    /// device first).
    pub fn init(&self, device: &Device) -> QNet {
        let mut convs = Vec::new();
        let mut c_in = self.channels;
        for &c in &self.conv {
            convs.push(
                Conv2dConfig::new([c_in, c], [3, 3])
                    .with_padding(PaddingConfig2d::Same)
                    .init(device),
            );
            c_in = c;
        }
        let net = QNet {
            convs,
            pool: MaxPool2dConfig::new([2, 2]).init(),
            act: LeakyReluConfig::new().init(),
            scalar: LinearConfig::new(self.scalars.max(1), self.scalar_width).init(device),
            hidden: LinearConfig::new(self.features() + self.scalar_width, self.hidden)
                .init(device),
            out: LinearConfig::new(self.hidden, self.actions).init(device),
        };
        // burn draws parameter ids from a process-wide generator; number
        // them in traversal order instead, so that saved weights are
        // byte-identical across runs of the same config.
        net.map(&mut NumberParams(0))
    }
}

/// Gives parameters the ids 1, 2, ... in traversal order.
struct NumberParams(u64);

impl burn::module::ModuleMapper for NumberParams {
    fn map_float<const D: usize>(
        &mut self,
        param: burn::module::Param<Tensor<D>>,
    ) -> burn::module::Param<Tensor<D>> {
        let (_, value, mapper) = param.consume();
        self.0 += 1;
        burn::module::Param::from_mapped_value(burn::module::ParamId::from(self.0), value, mapper)
    }
}

/// The Q-network: Q(s, .) for a batch of observations.
#[derive(Module, Debug)]
pub struct QNet {
    convs: Vec<Conv2d>,
    pool: MaxPool2d,
    act: LeakyRelu,
    scalar: Linear,
    hidden: Linear,
    out: Linear,
}

impl QNet {
    /// `planes` `[B, C, H, W]`, `scalars` `[B, S]` -> `[B, actions]`.
    pub fn forward(&self, planes: Tensor<4>, scalars: Tensor<2>) -> Tensor<2> {
        let mut x = planes;
        for conv in &self.convs {
            // LeakyReLU is increasing, so it commutes with max pooling:
            // pool(act(x)) == act(pool(x)) exactly, on a quarter of the
            // values (and of the backward pass).
            x = self.act.forward(self.pool.forward(conv.forward(x)));
        }
        let x: Tensor<2> = x.flatten(1, 3);
        let s = self.act.forward(self.scalar.forward(scalars));
        let h = self
            .act
            .forward(self.hidden.forward(Tensor::cat(vec![x, s], 1)));
        self.out.forward(h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_network_is_refused_by_what_it_costs_before_it_is_built() {
        let paper = QNetConfig::paper(3, 2);
        let (p, a) = paper.cost().unwrap();
        assert!(
            (1_500_000..3_000_000).contains(&p) && (100_000..250_000).contains(&a),
            "{p} {a}"
        );
        assert!(paper.check_shape().is_ok());
        // The issue's case: two 65 536-wide convolutions (155 GB) are
        // within MAX_WIDTH, so only the cost stops them.
        let huge = QNetConfig {
            conv: vec![65536, 65536],
            ..paper.clone()
        };
        let e = huge.check_shape().unwrap_err().to_string();
        assert!(e.contains("weights"), "{e}");
        let overflow = QNetConfig {
            conv: vec![usize::MAX],
            ..paper
        };
        assert!(overflow.check_cost().is_err());
    }
}
