//! MAPPO's networks: orthogonal initialisation of the shared [`Mlp`] type (biases 0).

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::mlp::{Dense, Mlp, MlpSpec, LEAKY_SLOPE};

/// Gain of the hidden layers: PyTorch `calculate_gain('leaky_relu', 0.01)` = √(2/(1 + 0.01²)).
pub fn leaky_relu_gain() -> f64 {
    (2.0 / (1.0 + f64::from(LEAKY_SLOPE).powi(2))).sqrt()
}

/// An `rows × cols` matrix (row-major) with orthonormal rows (if rows ≤ cols) or columns,
/// scaled by `gain`: PyTorch `nn.init.orthogonal_` (Gram–Schmidt on a Gaussian matrix).
pub fn orthogonal(rows: usize, cols: usize, gain: f64, rng: &mut ChaCha8Rng) -> Vec<f32> {
    // Orthonormalise the `k` vectors of length `len` along the smaller dimension.
    let (k, len) = if rows <= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    let mut vecs: Vec<Vec<f64>> = (0..k)
        .map(|_| (0..len).map(|_| StandardNormal.sample(rng)).collect())
        .collect();
    for i in 0..k {
        for j in 0..i {
            let dot: f64 = vecs[i].iter().zip(&vecs[j]).map(|(a, b)| a * b).sum();
            let (head, tail) = vecs.split_at_mut(i);
            for (a, b) in tail[0].iter_mut().zip(&head[j]) {
                *a -= dot * b;
            }
        }
        let norm = vecs[i].iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-12);
        vecs[i].iter_mut().for_each(|a| *a /= norm);
    }
    let mut out = vec![0.0f32; rows * cols];
    for r in 0..rows {
        for c in 0..cols {
            let v = if rows <= cols { vecs[r][c] } else { vecs[c][r] };
            out[r * cols + c] = (v * gain) as f32;
        }
    }
    out
}

/// A network of `spec` with orthogonal weights (hidden layers gain [`leaky_relu_gain`], the
/// output layer `output_gain`) and zero biases (MAPPO `use_orthogonal`).
pub fn orthogonal_mlp(spec: MlpSpec, output_gain: f64, rng: &mut ChaCha8Rng) -> Mlp {
    let dims = spec.layer_dims();
    let last = dims.len() - 1;
    let layers = dims
        .into_iter()
        .enumerate()
        .map(|(k, (in_dim, out_dim))| {
            let gain = if k == last {
                output_gain
            } else {
                leaky_relu_gain()
            };
            let weight = orthogonal(out_dim, in_dim, gain, rng);
            Dense::new(in_dim, out_dim, weight, vec![0.0; out_dim])
                .expect("orthogonal() gives out × in values")
        })
        .collect();
    Mlp::from_layers(spec, layers).expect("layer_dims chain input → … → output")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mlp::{NetShape, OutputActivation};
    use rand::SeedableRng;

    fn gram(w: &[f32], rows: usize, cols: usize, by_rows: bool) -> Vec<f64> {
        let (k, len) = if by_rows { (rows, cols) } else { (cols, rows) };
        let at = |i: usize, j: usize| {
            if by_rows {
                f64::from(w[i * cols + j])
            } else {
                f64::from(w[j * cols + i])
            }
        };
        let mut g = vec![0.0; k * k];
        for a in 0..k {
            for b in 0..k {
                g[a * k + b] = (0..len).map(|j| at(a, j) * at(b, j)).sum();
            }
        }
        g
    }

    #[test]
    fn orthogonal_rows_or_columns_have_the_gain_as_norm() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for (rows, cols, by_rows) in [(3, 7, true), (7, 3, false), (5, 5, true)] {
            let w = orthogonal(rows, cols, 2.0, &mut rng);
            let k = rows.min(cols);
            let g = gram(&w, rows, cols, by_rows);
            for a in 0..k {
                for b in 0..k {
                    let want = if a == b { 4.0 } else { 0.0 };
                    assert!((g[a * k + b] - want).abs() < 1e-4, "{rows}x{cols}: {g:?}");
                }
            }
        }
    }

    #[test]
    fn orthogonal_mlp_has_zero_biases_and_output_gain() {
        let spec = MlpSpec {
            input: 4,
            shape: NetShape {
                hidden: 8,
                layers: 2,
            },
            output: 3,
            activation: OutputActivation::Linear,
        };
        let mlp = orthogonal_mlp(spec, 0.01, &mut ChaCha8Rng::seed_from_u64(1));
        assert!(mlp
            .layers()
            .iter()
            .all(|l| l.bias().iter().all(|&b| b == 0.0)));
        let out = mlp.layers().last().unwrap();
        // 3 × 8 output layer: orthogonal rows of norm 0.01.
        for row in out.weight().chunks(8) {
            let n: f32 = row.iter().map(|w| w * w).sum::<f32>().sqrt();
            assert!((n - 0.01).abs() < 1e-6, "{n}");
        }
    }
}
