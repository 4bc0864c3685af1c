//! The one hand-written backward pass of a stack of dense layers, shared by the graph's training
//! step and local-MADDPG's update (docs/library.md "Speed"): a forward pass that records each
//! layer's activated output on a [`Tape`], and a backward pass that turns dL/d(output) into
//! parameter gradients and, when asked, dL/d(input). Buffers are reused, so a pass allocates
//! nothing once warm; the tests check it against candle's autograd.

use crate::activation::Activation;
use crate::dense::Dense;
use crate::matmul::{matmul, Strides};
use crate::mlp::Mlp;

/// One dense layer read in place: `weight` is `out_dim × in_dim` row-major, `bias` `out_dim`.
#[derive(Clone, Copy, Debug)]
pub struct LayerRef<'a> {
    pub in_dim: usize,
    pub out_dim: usize,
    pub weight: &'a [f32],
    pub bias: &'a [f32],
}

impl<'a> From<&'a Dense> for LayerRef<'a> {
    fn from(d: &'a Dense) -> LayerRef<'a> {
        LayerRef {
            in_dim: d.in_dim(),
            out_dim: d.out_dim(),
            weight: d.weight(),
            bias: d.bias(),
        }
    }
}

/// A chain of dense layers, `fc1` first, with one activation after the hidden layers and one
/// after the last: an [`Mlp`], or the graph's encoders read from their flat parameter buffer.
pub trait Stack {
    /// Number of layers (at least one).
    fn depth(&self) -> usize;
    /// Layer `i`; its input width is layer `i − 1`'s output width.
    fn layer(&self, i: usize) -> LayerRef<'_>;
    fn hidden(&self) -> Activation;
    fn output(&self) -> Activation;
}

impl Stack for Mlp {
    fn depth(&self) -> usize {
        self.layers().len()
    }

    fn layer(&self, i: usize) -> LayerRef<'_> {
        (&self.layers()[i]).into()
    }

    fn hidden(&self) -> Activation {
        Mlp::hidden(self)
    }

    fn output(&self) -> Activation {
        Mlp::output(self)
    }
}

/// Where [`backward`] writes each layer's parameter gradients.
pub trait Gradients {
    /// Layer `i`'s weight gradient (`out_dim × in_dim`) and bias gradient (`out_dim`).
    fn layer(&mut self, i: usize, in_dim: usize, out_dim: usize) -> (&mut [f32], &mut [f32]);
}

/// A list of tensors in [`Mlp::tensors`] order (weight, bias per layer), resized as needed.
impl Gradients for [Vec<f32>] {
    fn layer(&mut self, i: usize, in_dim: usize, out_dim: usize) -> (&mut [f32], &mut [f32]) {
        let (w, b) = self[2 * i..].split_at_mut(1);
        w[0].resize(out_dim * in_dim, 0.0);
        b[0].resize(out_dim, 0.0);
        (&mut w[0], &mut b[0])
    }
}

/// What a forward pass keeps for the backward pass: every layer's activated output (the
/// derivative of each activation follows from its output), and the backward pass's buffers.
#[derive(Debug, Default, Clone)]
pub struct Tape {
    rows: usize,
    /// `outs[0]` is the input, `outs[l + 1]` layer `l`'s activated output (rows × width).
    outs: Vec<Vec<f32>>,
    grad: Vec<f32>,
    grad_next: Vec<f32>,
}

impl Tape {
    /// The output of the last [`forward`].
    pub fn output(&self) -> &[f32] {
        self.outs.last().map_or(&[], Vec::as_slice)
    }
}

/// Forward pass of `rows` inputs (`rows × in`, row-major) recording the tape; returns the
/// output (`rows × out`). Panics unless `x` holds exactly that.
pub fn forward<'t>(net: &impl Stack, x: &[f32], rows: usize, tape: &'t mut Tape) -> &'t [f32] {
    let depth = net.depth();
    assert_eq!(
        Some(x.len()),
        rows.checked_mul(net.layer(0).in_dim),
        "backprop: input shape"
    );
    tape.rows = rows;
    tape.outs.resize_with(depth + 1, Vec::new);
    tape.outs[0].clear();
    tape.outs[0].extend_from_slice(x);
    for l in 0..depth {
        let layer = net.layer(l);
        let (done, rest) = tape.outs.split_at_mut(l + 1);
        let (h, y) = (&done[l], &mut rest[0]);
        y.clear();
        for _ in 0..rows {
            y.extend_from_slice(layer.bias);
        }
        // Y = H · Wᵀ + b, Wᵀ read in place.
        matmul(
            (rows, layer.in_dim, layer.out_dim),
            h,
            Strides::row_major(layer.in_dim),
            layer.weight,
            Strides::transposed(layer.in_dim),
            y,
            Strides::row_major(layer.out_dim),
            true,
        );
        let a = if l + 1 == depth {
            net.output()
        } else {
            net.hidden()
        };
        a.apply_slice(y);
    }
    tape.output()
}

/// dZ = dY ⊙ act'(Y), in place.
fn through_activation(a: Activation, grad: &mut [f32], y: &[f32]) {
    match a {
        Activation::Identity => {}
        Activation::Tanh => grad.iter_mut().zip(y).for_each(|(g, &y)| *g *= 1.0 - y * y),
        _ => grad
            .iter_mut()
            .zip(y)
            .for_each(|(g, &y)| *g *= a.grad_from_output(y)),
    }
}

/// Backward pass from `d_out` = dL/d(output) (`rows × out`) of the last [`forward`] on `tape`
/// (with the same `net`): writes the parameter gradients into `grads` unless it is `None` (a
/// frozen network), and dL/d(input) into `d_input` if given.
pub fn backward<G: Gradients + ?Sized>(
    net: &impl Stack,
    tape: &mut Tape,
    d_out: &[f32],
    mut grads: Option<&mut G>,
    mut d_input: Option<&mut Vec<f32>>,
) {
    let (rows, depth) = (tape.rows, net.depth());
    assert_eq!(tape.outs.len(), depth + 1, "backprop: forward first");
    assert_eq!(
        d_out.len(),
        rows * net.layer(depth - 1).out_dim,
        "backprop: d_out shape"
    );
    let Tape {
        outs,
        grad,
        grad_next,
        ..
    } = tape;
    grad.clear();
    grad.extend_from_slice(d_out);
    through_activation(net.output(), grad, &outs[depth]);
    for l in (0..depth).rev() {
        let layer = net.layer(l);
        let (i, o) = (layer.in_dim, layer.out_dim);
        if let Some(g) = grads.as_deref_mut() {
            let (gw, gb) = g.layer(l, i, o);
            // dW (o × i) = dZᵀ (o × rows) · X (rows × i).
            matmul(
                (o, rows, i),
                grad,
                Strides::transposed(o),
                &outs[l],
                Strides::row_major(i),
                gw,
                Strides::row_major(i),
                false,
            );
            gb.fill(0.0);
            for row in grad.chunks_exact(o) {
                gb.iter_mut().zip(row).for_each(|(b, &d)| *b += d);
            }
        }
        let dst = match (l, d_input.as_deref_mut()) {
            (0, None) => break,
            (0, Some(d)) => d,
            _ => &mut *grad_next,
        };
        // dX (rows × i) = dZ (rows × o) · W (o × i).
        dst.clear();
        dst.resize(rows * i, 0.0);
        matmul(
            (rows, o, i),
            grad,
            Strides::row_major(o),
            layer.weight,
            Strides::row_major(i),
            dst,
            Strides::row_major(i),
            false,
        );
        if l > 0 {
            through_activation(net.hidden(), grad_next, &outs[l]);
            std::mem::swap(grad, grad_next);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Tensor, Var};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn net(hidden: Activation, output: Activation, seed: u64) -> Mlp {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let layers = vec![
            Dense::init(5, 7, &mut rng),
            Dense::init(7, 6, &mut rng),
            Dense::init(6, 3, &mut rng),
        ];
        Mlp::new(layers, hidden, output).unwrap()
    }

    fn candle_activation(a: Activation, x: &Tensor) -> Tensor {
        match a {
            Activation::Tanh => x.tanh().unwrap(),
            Activation::Relu => x.relu().unwrap(),
            Activation::LeakyRelu => x.maximum(&(x * 0.01).unwrap()).unwrap(),
            Activation::Identity => x.clone(),
        }
    }

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-4 * (1.0 + b.abs())
    }

    #[test]
    fn forward_matches_the_plain_forward() {
        let mlp = net(Activation::LeakyRelu, Activation::Tanh, 1);
        let x: Vec<f32> = (0..4 * 5).map(|i| (i as f32 * 0.3).sin()).collect();
        let mut tape = Tape::default();
        let y = forward(&mlp, &x, 4, &mut tape).to_vec();
        for (a, b) in y.iter().zip(mlp.forward(&x, 4)) {
            assert!((a - b).abs() < 1e-6);
        }
    }

    /// The gradients of L = Σ c ⊙ output equal candle's autograd, parameters and input, for the
    /// encoders' (tanh, ReLU hidden; tanh out) and the policies' (Leaky-ReLU hidden; tanh or
    /// nothing out) activations.
    #[test]
    fn gradients_equal_candle_autograd() {
        let cases = [
            (Activation::Tanh, Activation::Tanh),
            (Activation::Relu, Activation::Tanh),
            (Activation::LeakyRelu, Activation::Tanh),
            (Activation::LeakyRelu, Activation::Identity),
        ];
        let dev = Device::Cpu;
        for (k, (hidden, output)) in cases.into_iter().enumerate() {
            let mlp = net(hidden, output, 2 + k as u64);
            let rows = 6;
            let x: Vec<f32> = (0..rows * 5)
                .map(|i| (i as f32 * 0.77).cos() * 2.0)
                .collect();
            let c: Vec<f32> = (0..rows * 3).map(|i| (i as f32 * 0.41).sin()).collect();
            let mut tape = Tape::default();
            forward(&mlp, &x, rows, &mut tape);
            let (mut grads, mut dx) = (vec![Vec::new(); 6], Vec::new());
            backward(
                &mlp,
                &mut tape,
                &c,
                Some(grads.as_mut_slice()),
                Some(&mut dx),
            );

            let params: Vec<(Var, Var)> = mlp
                .layers()
                .iter()
                .map(|l| {
                    let w = Var::from_slice(l.weight(), (l.out_dim(), l.in_dim()), &dev).unwrap();
                    let b = Var::from_slice(l.bias(), l.out_dim(), &dev).unwrap();
                    (w, b)
                })
                .collect();
            let xv = Var::from_slice(&x, (rows, 5), &dev).unwrap();
            let mut h = xv.as_tensor().clone();
            for (l, (w, b)) in params.iter().enumerate() {
                let z = h.matmul(&w.as_tensor().t().unwrap()).unwrap();
                let z = z.broadcast_add(b.as_tensor()).unwrap();
                let a = if l + 1 == params.len() {
                    output
                } else {
                    hidden
                };
                h = candle_activation(a, &z);
            }
            let ct = Tensor::from_slice(&c, (rows, 3), &dev).unwrap();
            let store = h.mul(&ct).unwrap().sum_all().unwrap().backward().unwrap();
            for (l, (w, b)) in params.iter().enumerate() {
                let want_w = store.get(w.as_tensor()).unwrap().flatten_all().unwrap();
                let want_b = store.get(b.as_tensor()).unwrap();
                let want_w = want_w.to_vec1::<f32>().unwrap();
                let want_b = want_b.to_vec1::<f32>().unwrap();
                for (a, b) in grads[2 * l].iter().zip(&want_w) {
                    assert!(close(*a, *b), "{hidden:?}: w{l} {a} vs {b}");
                }
                for (a, b) in grads[2 * l + 1].iter().zip(&want_b) {
                    assert!(close(*a, *b), "{hidden:?}: b{l} {a} vs {b}");
                }
            }
            let want_dx = store.get(xv.as_tensor()).unwrap().flatten_all().unwrap();
            let want_dx = want_dx.to_vec1::<f32>().unwrap();
            assert_eq!(dx.len(), want_dx.len());
            for (a, b) in dx.iter().zip(&want_dx) {
                assert!(close(*a, *b), "{hidden:?}: dx {a} vs {b}");
            }
        }
    }

    #[test]
    fn a_frozen_network_still_gives_the_input_gradient() {
        let mlp = net(Activation::LeakyRelu, Activation::Identity, 9);
        let x: Vec<f32> = (0..3 * 5).map(|i| i as f32 * 0.1).collect();
        let c = vec![1.0f32; 3 * 3];
        let mut tape = Tape::default();
        forward(&mlp, &x, 3, &mut tape);
        let (mut grads, mut dx) = (vec![Vec::new(); 6], Vec::new());
        backward(
            &mlp,
            &mut tape,
            &c,
            Some(grads.as_mut_slice()),
            Some(&mut dx),
        );
        let mut frozen_dx = Vec::new();
        backward::<[Vec<f32>]>(&mlp, &mut tape, &c, None, Some(&mut frozen_dx));
        assert_eq!(dx, frozen_dx);
    }

    #[test]
    #[should_panic(expected = "backprop: input shape")]
    fn a_short_input_panics_before_the_product() {
        let mlp = net(Activation::LeakyRelu, Activation::Tanh, 3);
        forward(&mlp, &[0.0; 9], 2, &mut Tape::default());
    }
}
