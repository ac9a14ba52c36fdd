//! The H network: an MLP from the normalised observation to one predicted feedback per
//! action (Deep TAMER's H-hat), and the frozen copy the target network keeps.

use crate::LearnerError;
use candle_core::{Device, Tensor, Var};
use rand::Rng;

/// One layer's weight `[out, in]` and bias `[out]`.
type Layer<T> = (T, T);

/// Maps observations into [-1, 1] per dimension with the environment's bounds, so that
/// dimensions of very different scale (MountainCar's position and velocity) train alike.
#[derive(Clone, Debug)]
pub struct Normaliser {
    low: Vec<f64>,
    scale: Vec<f64>,
}

impl Normaliser {
    /// A normaliser for the given observation bounds.
    pub fn new(low: &[f64], high: &[f64]) -> Self {
        let scale = low
            .iter()
            .zip(high)
            .map(|(l, h)| if h > l { 2.0 / (h - l) } else { 1.0 })
            .collect();
        Self {
            low: low.to_vec(),
            scale,
        }
    }

    /// Appends the normalised observation to `out`.
    pub fn push(&self, obs: &[f64], out: &mut Vec<f32>) {
        for ((x, l), s) in obs.iter().zip(&self.low).zip(&self.scale) {
            out.push(((x - l) * s - 1.0) as f32);
        }
    }
}

/// The trained network theta: its parameters are candle `Var`s that Adam updates.
pub struct HNetwork {
    layers: Vec<Layer<Var>>,
    input_dim: usize,
    num_actions: usize,
    device: Device,
}

/// A frozen copy of the network: the target network phi.
pub struct FrozenNetwork {
    layers: Vec<Layer<Tensor>>,
}

fn forward_layers<'a>(
    layers: impl ExactSizeIterator<Item = (&'a Tensor, &'a Tensor)>,
    x: &Tensor,
) -> Result<Tensor, LearnerError> {
    let last = layers.len() - 1;
    let mut h = x.clone();
    // The bias enters as `ones[rows, 1] x b[1, out]` rather than by broadcasting: the gradient
    // of a broadcast add is a sum over rows, which candle's CPU backend does element by element
    // with a division each (half of a 3,520-row update's time); this way it is one matrix product.
    let ones = Tensor::ones((x.dim(0)?, 1), x.dtype(), x.device())?;
    for (i, (w, b)) in layers.enumerate() {
        h = (h.matmul(&w.t()?)? + ones.matmul(&b.unsqueeze(0)?)?)?;
        if i < last {
            h = h.relu()?;
        }
    }
    Ok(h)
}

impl HNetwork {
    /// A network with PyTorch's default `Linear` initialisation, U(-1/sqrt(in), 1/sqrt(in))
    /// for weights and biases, drawn from `rng` so runs are reproducible.
    pub fn new<R: Rng + ?Sized>(
        input_dim: usize,
        hidden: &[usize],
        num_actions: usize,
        rng: &mut R,
    ) -> Result<Self, LearnerError> {
        let mut sizes = vec![input_dim];
        sizes.extend_from_slice(hidden);
        sizes.push(num_actions);
        let weights = sizes
            .windows(2)
            .map(|pair| {
                let (fan_in, fan_out) = (pair[0], pair[1]);
                let bound = 1.0 / (fan_in as f32).sqrt();
                let mut draw = |n: usize| -> Vec<f32> {
                    (0..n).map(|_| rng.random_range(-bound..bound)).collect()
                };
                (draw(fan_out * fan_in), draw(fan_out))
            })
            .collect::<Vec<_>>();
        Self::from_weights(input_dim, &weights)
    }

    /// A network with given weights, row-major `[out, in]`, and biases, per layer.
    pub fn from_weights(
        input_dim: usize,
        weights: &[(Vec<f32>, Vec<f32>)],
    ) -> Result<Self, LearnerError> {
        let device = Device::Cpu;
        let mut fan_in = input_dim;
        let mut layers = Vec::with_capacity(weights.len());
        for (w, b) in weights {
            let fan_out = b.len();
            let w = Tensor::from_slice(w, (fan_out, fan_in), &device)?;
            let b = Tensor::from_slice(b, fan_out, &device)?;
            layers.push((Var::from_tensor(&w)?, Var::from_tensor(&b)?));
            fan_in = fan_out;
        }
        Ok(Self {
            layers,
            input_dim,
            num_actions: fan_in,
            device,
        })
    }

    /// The parameters, for the optimiser.
    pub fn vars(&self) -> Vec<Var> {
        self.layers
            .iter()
            .flat_map(|(w, b)| [w.clone(), b.clone()])
            .collect()
    }

    /// Predicted feedback for every action, `[rows, num_actions]`, from normalised inputs
    /// `[rows, input_dim]`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, LearnerError> {
        forward_layers(
            self.layers
                .iter()
                .map(|(w, b)| (w.as_tensor(), b.as_tensor())),
            x,
        )
    }

    /// Predicted feedback per action for one normalised input.
    pub fn predict_one(&self, x: &[f32]) -> Result<Vec<f32>, LearnerError> {
        let x = Tensor::from_slice(x, (1, self.input_dim), &self.device)?;
        Ok(self.forward(&x)?.squeeze(0)?.to_vec1()?)
    }

    /// A normalised batch as a tensor.
    pub fn batch(&self, rows: &[f32]) -> Result<Tensor, LearnerError> {
        Ok(Tensor::from_slice(
            rows,
            (rows.len() / self.input_dim, self.input_dim),
            &self.device,
        )?)
    }

    /// The number of actions (outputs).
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// A frozen copy of the current parameters.
    pub fn freeze(&self) -> Result<FrozenNetwork, LearnerError> {
        let layers = self
            .layers
            .iter()
            .map(|(w, b)| Ok((w.as_tensor().copy()?, b.as_tensor().copy()?)))
            .collect::<Result<_, LearnerError>>()?;
        Ok(FrozenNetwork { layers })
    }
}

impl FrozenNetwork {
    /// Predicted feedback per action, as [`HNetwork::forward`].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, LearnerError> {
        forward_layers(self.layers.iter().map(|(w, b)| (w, b)), x)
    }

    /// phi <- tau * theta + (1 - tau) * phi; tau = 1 copies theta.
    pub fn follow(&mut self, theta: &HNetwork, tau: f64) -> Result<(), LearnerError> {
        for ((pw, pb), (tw, tb)) in self.layers.iter_mut().zip(&theta.layers) {
            if tau >= 1.0 {
                *pw = tw.as_tensor().copy()?;
                *pb = tb.as_tensor().copy()?;
            } else {
                *pw = ((tw.as_tensor() * tau)? + (&*pw * (1.0 - tau))?)?;
                *pb = ((tb.as_tensor() * tau)? + (&*pb * (1.0 - tau))?)?;
            }
        }
        Ok(())
    }
}
