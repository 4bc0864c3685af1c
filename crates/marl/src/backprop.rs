//! Hand-written backward pass of an [`Mlp`] on plain f32 buffers with the shared matrix product
//! (`skillgraph_nn::matmul`; the forward records through each layer's own product): the alternative to
//! the candle autograd update (docs/library.md "Speed"). A forward pass records each layer's
//! input and pre-activation on a [`Tape`]; [`backward`] turns dL/d(output) into parameter
//! gradients in [`Mlp::tensors`] order and, if asked, dL/d(input). Buffers are reused, so an
//! update allocates nothing once warm.

use skillgraph_nn::{matmul, Activation, Strides};

use crate::mlp::{Mlp, OutputActivation, LEAKY_SLOPE};

/// What a forward pass keeps for the backward pass.
#[derive(Debug, Default, Clone)]
pub struct Tape {
    rows: usize,
    /// Input of each layer (layer 0: a copy of x), rows × in.
    inputs: Vec<Vec<f32>>,
    /// Pre-activation of each layer, rows × out.
    pre: Vec<Vec<f32>>,
    /// Network output (after tanh for an actor), rows × output.
    pub out: Vec<f32>,
    grad_a: Vec<f32>,
    grad_b: Vec<f32>,
}

/// Forward pass of `rows` inputs recording the tape; returns the output (rows × output).
pub fn forward<'t>(mlp: &Mlp, x: &[f32], rows: usize, tape: &'t mut Tape) -> &'t [f32] {
    assert_eq!(
        Some(x.len()),
        rows.checked_mul(mlp.spec().input),
        "backprop: input shape"
    );
    let layers = mlp.layers().len();
    tape.rows = rows;
    tape.inputs.resize_with(layers, Vec::new);
    tape.pre.resize_with(layers, Vec::new);
    tape.inputs[0].clear();
    tape.inputs[0].extend_from_slice(x);
    for (l, layer) in mlp.layers().iter().enumerate() {
        let mut z = std::mem::take(&mut tape.pre[l]);
        z.resize(rows * layer.out_dim(), 0.0);
        layer.forward(&tape.inputs[l], rows, &mut z);
        let (next, activation) = if l + 1 < layers {
            (&mut tape.inputs[l + 1], Activation::LeakyRelu)
        } else {
            (&mut tape.out, mlp.spec().activation.activation())
        };
        next.clear();
        next.extend_from_slice(&z);
        activation.apply_slice(next);
        tape.pre[l] = z;
    }
    &tape.out
}

/// Backward pass from `d_out` = dL/d(output) (rows × output) of the last [`forward`] on `tape`.
/// Writes the parameter gradients into `grads` (weight, bias per layer, [`Mlp::tensors`] order;
/// resized as needed) unless `grads` is `None` (a frozen network), and dL/d(input) into
/// `d_input` if given.
pub fn backward(
    mlp: &Mlp,
    tape: &mut Tape,
    d_out: &[f32],
    mut grads: Option<&mut Vec<Vec<f32>>>,
    d_input: Option<&mut Vec<f32>>,
) {
    let rows = tape.rows;
    let layers = mlp.layers().len();
    assert_eq!(tape.pre.len(), layers, "backprop: forward first");
    assert_eq!(
        d_out.len(),
        rows * mlp.spec().output,
        "backprop: d_out shape"
    );
    if let Some(g) = grads.as_deref_mut() {
        g.resize_with(2 * layers, Vec::new);
    }
    // dz of the last layer.
    let mut dz = std::mem::take(&mut tape.grad_a);
    dz.clear();
    match mlp.spec().activation {
        OutputActivation::Tanh => dz.extend(
            d_out
                .iter()
                .zip(&tape.out)
                .map(|(&d, &y)| d * (1.0 - y * y)),
        ),
        OutputActivation::Linear => dz.extend_from_slice(d_out),
    }
    let mut dh = std::mem::take(&mut tape.grad_b);
    let mut d_input = d_input;
    for l in (0..layers).rev() {
        let layer = &mlp.layers()[l];
        let (i, o) = (layer.in_dim(), layer.out_dim());
        if let Some(g) = grads.as_deref_mut() {
            let (gw, rest) = g[2 * l..].split_at_mut(1);
            let gw = &mut gw[0];
            gw.resize(o * i, 0.0);
            // dW (o × i) = dzᵀ (o × rows) · input (rows × i).
            matmul(
                (o, rows, i),
                &dz,
                Strides::transposed(o),
                &tape.inputs[l],
                Strides::row_major(i),
                gw,
                Strides::row_major(i),
                false,
            );
            let gb = &mut rest[0];
            gb.clear();
            gb.resize(o, 0.0);
            for row in dz.chunks_exact(o) {
                for (b, &d) in gb.iter_mut().zip(row) {
                    *b += d;
                }
            }
        }
        if l == 0 && d_input.is_none() {
            break;
        }
        // dh (rows × i) = dz (rows × o) · W (o × i).
        dh.clear();
        dh.resize(rows * i, 0.0);
        matmul(
            (rows, o, i),
            &dz,
            Strides::row_major(o),
            layer.weight(),
            Strides::row_major(i),
            &mut dh,
            Strides::row_major(i),
            false,
        );
        if l == 0 {
            if let Some(d) = d_input.as_deref_mut() {
                d.clear();
                d.extend_from_slice(&dh);
            }
            break;
        }
        // Through the previous layer's Leaky-ReLU.
        let z = &tape.pre[l - 1];
        dz.clear();
        dz.extend(
            dh.iter()
                .zip(z)
                .map(|(&g, &z)| if z > 0.0 { g } else { LEAKY_SLOPE * g }),
        );
    }
    tape.grad_a = dz;
    tape.grad_b = dh;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::{MlpSpec, NetShape};
    use crate::network::{with_ones, Network};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn net(activation: OutputActivation, seed: u64) -> Mlp {
        let spec = MlpSpec {
            input: 5,
            shape: NetShape {
                hidden: 7,
                layers: 2,
            },
            output: 3,
            activation,
        };
        Mlp::init(spec, &mut ChaCha8Rng::seed_from_u64(seed))
    }

    #[test]
    fn forward_matches_the_plain_forward() {
        for act in [OutputActivation::Tanh, OutputActivation::Linear] {
            let mlp = net(act, 1);
            let x: Vec<f32> = (0..4 * 5).map(|i| (i as f32 * 0.3).sin()).collect();
            let mut tape = Tape::default();
            let y = forward(&mlp, &x, 4, &mut tape).to_vec();
            for (a, b) in y.iter().zip(mlp.forward(&x, 4)) {
                assert!((a - b).abs() < 1e-6);
            }
        }
    }

    /// The gradients of L = Σ c ⊙ output equal candle's autograd, parameters and input.
    #[test]
    fn gradients_equal_candle_autograd() {
        for act in [OutputActivation::Tanh, OutputActivation::Linear] {
            let mlp = net(act, 2);
            let rows = 6;
            let x: Vec<f32> = (0..rows * 5)
                .map(|i| (i as f32 * 0.77).cos() * 2.0)
                .collect();
            let c: Vec<f32> = (0..rows * 3).map(|i| (i as f32 * 0.41).sin()).collect();
            let mut tape = Tape::default();
            forward(&mlp, &x, rows, &mut tape);
            let (mut grads, mut dx) = (Vec::new(), Vec::new());
            backward(&mlp, &mut tape, &c, Some(&mut grads), Some(&mut dx));

            let network = Network::from_mlp(&mlp).unwrap();
            let xv = candle_core::Var::from_vec(
                with_ones(&x, rows, 5)
                    .unwrap()
                    .flatten_all()
                    .unwrap()
                    .to_vec1::<f32>()
                    .unwrap(),
                (rows, 6),
                &candle_core::Device::Cpu,
            )
            .unwrap();
            let ct = candle_core::Tensor::from_vec(c.clone(), (rows, 3), &candle_core::Device::Cpu)
                .unwrap();
            let loss = network
                .forward(xv.as_tensor())
                .unwrap()
                .mul(&ct)
                .unwrap()
                .sum_all()
                .unwrap();
            let store = loss.backward().unwrap();
            let want = network.gradients(&store).unwrap();
            for (g, w) in grads.iter().zip(&want) {
                for (a, b) in g.iter().zip(w) {
                    assert!((a - b).abs() < 1e-4 * (1.0 + b.abs()), "{a} vs {b}");
                }
            }
            let want_dx = store.get(xv.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
            for r in 0..rows {
                for k in 0..5 {
                    let (a, b) = (dx[r * 5 + k], want_dx[r][k]);
                    assert!((a - b).abs() < 1e-4 * (1.0 + b.abs()), "{a} vs {b}");
                }
            }
        }
    }

    #[test]
    #[should_panic(expected = "backprop: input shape")]
    fn a_short_input_panics_before_the_product() {
        let mlp = net(OutputActivation::Tanh, 3);
        forward(&mlp, &[0.0; 9], 2, &mut Tape::default());
    }
}
