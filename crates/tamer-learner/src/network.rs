//! The H network: an MLP from the normalised observation to one predicted feedback per
//! action (Deep TAMER's H-hat), and the frozen copy the target network keeps.

use crate::LearnerError;
use candle_core::backprop::GradStore;
use candle_core::{Device, Storage, Tensor, Var};
use rand::Rng;

/// One layer's weight `[out, in]` and bias `[out]`.
type Layer<T> = (T, T);

/// Maps observations into [-1, 1] per dimension with the environment's bounds, so that
/// dimensions of very different scale (MountainCar's position and velocity) train alike,
/// keeps only the dimensions the network is configured to see, in that order, and appends
/// their Fourier features where configured (`network.fourier_order`).
#[derive(Clone, Debug)]
pub struct Normaliser {
    inputs: Vec<usize>,
    low: Vec<f64>,
    scale: Vec<f64>,
    /// The coefficient vector `c` of each Fourier feature `cos(pi c . x)`.
    fourier: Vec<Vec<u32>>,
}

impl Normaliser {
    /// A normaliser for the given observation bounds that passes on the dimensions
    /// `inputs` (indices into the observation) and appends the Fourier basis of
    /// `fourier_order` over them (none for 0).
    pub fn new(low: &[f64], high: &[f64], inputs: Vec<usize>, fourier_order: u32) -> Self {
        let scale = inputs
            .iter()
            .map(|&i| {
                let (l, h) = (low[i], high[i]);
                if h > l { 2.0 / (h - l) } else { 1.0 }
            })
            .collect();
        Self {
            low: inputs.iter().map(|&i| low[i]).collect(),
            fourier: fourier_coefficients(inputs.len(), fourier_order),
            inputs,
            scale,
        }
    }

    /// How many values [`Normaliser::push`] appends: the network's input width.
    pub fn width(&self) -> usize {
        self.inputs.len() + self.fourier.len()
    }

    /// Appends the normalised, selected observation, then its Fourier features, to `out`.
    pub fn push(&self, obs: &[f64], out: &mut Vec<f32>) {
        let start = out.len();
        for ((&i, l), s) in self.inputs.iter().zip(&self.low).zip(&self.scale) {
            out.push(((obs[i] - l) * s - 1.0) as f32);
        }
        for c in &self.fourier {
            let phase: f64 = c
                .iter()
                .zip(&out[start..start + self.inputs.len()])
                .map(|(&c, &x)| f64::from(c) * (f64::from(x) + 1.0) / 2.0)
                .sum();
            out.push((std::f64::consts::PI * phase).cos() as f32);
        }
    }
}

/// How many Fourier features `fourier_order` gives over `inputs` dimensions:
/// `(order + 1)^inputs - 1`, saturating.
pub(crate) fn fourier_feature_count(inputs: usize, fourier_order: u32) -> usize {
    if fourier_order == 0 {
        return 0;
    }
    let per_dim = fourier_order as usize + 1;
    (0..inputs)
        .try_fold(1usize, |n, _| n.checked_mul(per_dim))
        .map_or(usize::MAX, |n| n - 1)
}

/// Every coefficient vector of `dims` whole numbers 0 to `order` except the zero vector
/// (its feature is a constant, which the bias already is), in counting order.
fn fourier_coefficients(dims: usize, order: u32) -> Vec<Vec<u32>> {
    if order == 0 {
        return Vec::new();
    }
    let mut all = vec![Vec::with_capacity(dims)];
    for _ in 0..dims {
        all = all
            .into_iter()
            .flat_map(|c| {
                (0..=order).map(move |k| {
                    let mut c = c.clone();
                    c.push(k);
                    c
                })
            })
            .collect();
    }
    all.retain(|c| c.iter().any(|&k| k > 0));
    all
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
    for (i, (w, b)) in layers.enumerate() {
        h = h.matmul(&w.t()?)?.broadcast_add(b)?;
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

    /// One forward and one backward pass: `output_gradient` gets the outputs
    /// `[rows, num_actions]` row-major and returns the loss with dLoss/dOutput in the same
    /// layout; the result is that loss and the gradient of every parameter, for Adam.
    ///
    /// The backward pass is written out (dW = G^T A, db = 1^T G, G_prev = (G W) * relu')
    /// rather than taken from candle's autograd: autograd gives every intermediate node of a
    /// 3,520-row update a zeroed gradient buffer and an add, and its relu derivative three
    /// more element-wise passes, which together took most of an update's time.
    ///
    /// A batch of at least [`SPLIT_ROWS`] rows is cut in two halves, the second on a thread
    /// of its own, and their gradients summed (RESULTS.md has the gain on two cores).
    /// One split per pass costs two thread starts; letting the matrix library split
    /// each product instead cost more in waits than it saved. The split does not depend on
    /// the machine's cores, so the sums, and the training, come out the same everywhere.
    pub fn forward_backward(
        &self,
        x: &Tensor,
        output_gradient: impl FnOnce(&[f32]) -> (f64, Vec<f32>),
    ) -> Result<(f64, GradStore), LearnerError> {
        let rows = x.dim(0)?;
        let parts = if rows >= SPLIT_ROWS { 2 } else { 1 };
        let bounds: Vec<(usize, usize)> = (0..parts)
            .map(|p| (rows * p / parts, rows * (p + 1) / parts))
            .collect();
        let forwards = run_parts(&bounds, |&(from, to)| {
            self.forward_part(&x.narrow(0, from, to - from)?)
        })?;
        let mut outputs = Vec::with_capacity(rows * self.num_actions);
        for (_, output) in &forwards {
            with_f32_slice(output, |o| outputs.extend_from_slice(o))?;
        }
        let (loss, gradient) = output_gradient(&outputs);
        let per_part: Vec<(&[Tensor], &[f32])> = forwards
            .iter()
            .zip(&bounds)
            .map(|((inputs, _), &(from, to))| {
                let n = self.num_actions;
                (inputs.as_slice(), &gradient[from * n..to * n])
            })
            .collect();
        let backwards = run_parts(&per_part, |&(inputs, g)| self.backward_part(inputs, g))?;
        let mut grads = GradStore::default();
        let mut summed = backwards.into_iter();
        let mut total = summed.next().expect("at least one part");
        for part in summed {
            for ((dw, db), (pw, pb)) in total.iter_mut().zip(part) {
                *dw = (&*dw + pw)?;
                for (a, b) in db.iter_mut().zip(pb) {
                    *a += b;
                }
            }
        }
        for ((w, b), (dw, db)) in self.layers.iter().zip(total) {
            let width = db.len();
            grads.insert(w.as_tensor(), dw);
            grads.insert(b.as_tensor(), Tensor::from_vec(db, width, x.device())?);
        }
        Ok((loss, grads))
    }

    /// The forward pass of some rows: each layer's input (kept for its weight gradient and
    /// relu derivative) and the outputs.
    fn forward_part(&self, x: &Tensor) -> Result<(Vec<Tensor>, Tensor), LearnerError> {
        let device = x.device();
        let last = self.layers.len() - 1;
        let mut inputs = Vec::with_capacity(self.layers.len());
        let mut h = x.clone();
        for (i, (w, b)) in self.layers.iter().enumerate() {
            let z = h.matmul(&w.as_tensor().t()?)?;
            let (rows, width) = z.dims2()?;
            // Bias and relu in one pass over the product.
            let bias: Vec<f32> = b.as_tensor().to_vec1()?;
            let relu = i < last;
            let activated = with_f32_slice(&z, |z| {
                let mut out = Vec::with_capacity(z.len());
                for row in z.chunks_exact(width) {
                    out.extend(row.iter().zip(&bias).map(|(z, b)| {
                        let v = z + b;
                        if relu { v.max(0.0) } else { v }
                    }));
                }
                out
            })?;
            inputs.push(h);
            h = Tensor::from_vec(activated, (rows, width), device)?;
        }
        Ok((inputs, h))
    }

    /// The backward pass of some rows from dLoss/dOutput: (dW, db) per layer, first layer
    /// first.
    fn backward_part(
        &self,
        inputs: &[Tensor],
        output_gradient: &[f32],
    ) -> Result<Vec<(Tensor, Vec<f32>)>, LearnerError> {
        let device = inputs[0].device();
        let mut gradient = output_gradient.to_vec();
        let mut width = self.num_actions;
        let mut grads = Vec::with_capacity(self.layers.len());
        for (i, ((w, _), input)) in self.layers.iter().zip(inputs).enumerate().rev() {
            let mut bias_gradient = vec![0.0f32; width];
            for row in gradient.chunks_exact(width) {
                for (sum, g) in bias_gradient.iter_mut().zip(row) {
                    *sum += g;
                }
            }
            let rows = gradient.len() / width;
            let g = Tensor::from_vec(gradient, (rows, width), device)?;
            grads.push((g.t()?.matmul(input)?, bias_gradient));
            if i == 0 {
                break;
            }
            // relu'(z) is 1 exactly where the layer's input (relu(z)) is positive.
            let back = g.matmul(w.as_tensor())?;
            width = back.dim(1)?;
            gradient = with_f32_slice(&back, |d| {
                with_f32_slice(input, |a| {
                    d.iter()
                        .zip(a)
                        .map(|(&d, &a)| if a > 0.0 { d } else { 0.0 })
                        .collect::<Vec<f32>>()
                })
            })??;
        }
        grads.reverse();
        Ok(grads)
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

/// Batches of at least this many rows are split in two halves on two threads
/// ([`HNetwork::forward_backward`]): a full minibatch (32 windows of 10 pairs, 11 rows
/// each) is 3,520 rows; below about a thousand the thread starts cost more than they save.
pub const SPLIT_ROWS: usize = 1024;

/// Runs `f` on every item, the first on this thread and each other on a thread of its
/// own; results in order.
fn run_parts<T: Sync, R: Send>(
    items: &[T],
    f: impl Fn(&T) -> Result<R, LearnerError> + Sync,
) -> Result<Vec<R>, LearnerError> {
    let (first, rest) = items.split_first().expect("at least one part");
    std::thread::scope(|scope| {
        let handles: Vec<_> = rest.iter().map(|item| scope.spawn(|| f(item))).collect();
        let mut results = vec![f(first)?];
        for h in handles {
            results.push(h.join().expect("an update thread panicked")?);
        }
        Ok(results)
    })
}

/// Runs `f` on a CPU f32 tensor's values in row-major order, without copying them when the
/// tensor is contiguous.
fn with_f32_slice<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Result<R, LearnerError> {
    let t = t.contiguous()?;
    let (storage, layout) = t.storage_and_layout();
    let Storage::Cpu(cpu) = &*storage else {
        unreachable!("the learner's tensors live on the CPU")
    };
    let start = layout.start_offset();
    let values = &cpu.as_slice::<f32>()?[start..start + layout.shape().elem_count()];
    Ok(f(values))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_fourier_basis_follows_the_scaled_inputs() {
        // Bounds [0, 1] scale the inputs to themselves: at (0.5, 0.25) the features for
        // c = (0, 1), (1, 0), (1, 1) are cos(pi / 4), cos(pi / 2), cos(3 pi / 4).
        let normaliser = Normaliser::new(&[0.0, 0.0], &[1.0, 1.0], vec![0, 1], 1);
        assert_eq!(normaliser.width(), 5);
        let mut out = Vec::new();
        normaliser.push(&[0.5, 0.25], &mut out);
        let r = std::f32::consts::FRAC_1_SQRT_2;
        let expected = [0.0, -0.5, r, 0.0, -r];
        for (got, want) in out.iter().zip(expected) {
            assert!((got - want).abs() < 1e-6, "{out:?}");
        }
        assert_eq!(fourier_feature_count(2, 3), 15);
        assert_eq!(fourier_feature_count(6, 3), 4095);
        assert_eq!(fourier_feature_count(3, 0), 0);
        assert_eq!(fourier_feature_count(64, 9), usize::MAX);
        assert_eq!(fourier_coefficients(2, 3).len(), 15);
    }

    #[test]
    fn hand_written_gradients_match_candles_autograd() {
        // 20 rows run in one part; 3,000 (about a full minibatch) in two halves on two
        // threads.
        gradients_match_autograd(20);
        gradients_match_autograd(3000);
    }

    fn gradients_match_autograd(rows: usize) {
        // A 3 -> 8 -> 8 -> 4 network on random rows; loss = sum_r c_r (y[r, a_r] - l_r)^2.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let network = HNetwork::new(3, &[8, 8], 4, &mut rng).unwrap();
        let x: Vec<f32> = (0..rows * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
        let actions: Vec<u32> = (0..rows).map(|_| rng.random_range(0..4)).collect();
        let labels: Vec<f32> = (0..rows).map(|_| rng.random_range(-2.0..2.0)).collect();
        let weights: Vec<f32> = (0..rows).map(|_| rng.random_range(0.0..1.0)).collect();
        let x = network.batch(&x).unwrap();

        let (loss, grads) = network
            .forward_backward(&x, |y| {
                let mut loss = 0.0;
                let mut g = vec![0.0f32; y.len()];
                for r in 0..rows {
                    let at = r * 4 + actions[r] as usize;
                    let e = y[at] - labels[r];
                    loss += f64::from(weights[r] * e * e);
                    g[at] = 2.0 * weights[r] * e;
                }
                (loss, g)
            })
            .unwrap();

        let device = Device::Cpu;
        let idx = Tensor::from_slice(&actions, (rows, 1), &device).unwrap();
        let picked = network.forward(&x).unwrap().gather(&idx, 1).unwrap();
        let labels = Tensor::from_slice(&labels, (rows, 1), &device).unwrap();
        let weights = Tensor::from_slice(&weights, (rows, 1), &device).unwrap();
        let reference = ((picked - labels).unwrap().sqr().unwrap() * weights)
            .unwrap()
            .sum_all()
            .unwrap();
        let reference_loss = f64::from(reference.to_scalar::<f32>().unwrap());
        assert!(
            (loss - reference_loss).abs() < 1e-4 * reference_loss.abs(),
            "{loss} vs {reference_loss}"
        );
        let autograd = reference.backward().unwrap();
        let values = |store: &GradStore, var: &Var| -> Vec<f32> {
            store
                .get(var)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap()
        };
        for (i, var) in network.vars().iter().enumerate() {
            let (ours, theirs) = (values(&grads, var), values(&autograd, var));
            assert_eq!(ours.len(), theirs.len(), "parameter {i}");
            let scale = theirs.iter().fold(0.0f32, |m, v| m.max(v.abs()));
            assert!(scale > 1e-3, "parameter {i} has no gradient to compare");
            for (a, b) in ours.iter().zip(&theirs) {
                assert!(
                    (a - b).abs() <= 1e-5 * scale.max(1.0),
                    "{rows} rows, parameter {i}: {a} vs {b}"
                );
            }
        }
    }
}
