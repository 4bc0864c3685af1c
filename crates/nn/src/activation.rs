//! Activations of the hidden and output layers, applied in place over slices.

use serde::{Deserialize, Serialize};

/// Activation of a layer. The graph's encoders use tanh (reference) or a ReLU in their hidden
/// layers and tanh at the output (docs/model.md#encoders); the policies use Leaky-ReLU in their hidden layers,
/// tanh at the actor's output and nothing (`identity`) at the critic's (docs/training.md#local-maddpg).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    Tanh,
    LeakyRelu,
    Relu,
    Identity,
}

/// Negative slope of Leaky-ReLU (PyTorch's default; docs/training.md#local-maddpg, ref `MLPNetwork`).
pub const LEAKY_SLOPE: f32 = 0.01;

/// tanh of f32 as a rational function (odd degree-13 numerator over even degree-6 denominator,
/// the minimax fit Eigen uses for `ptanh_float`), clamped where tanh rounds to ±1 in f32: within
/// 5e-7 of the exact value everywhere (test below), and unlike libm's `tanhf` it vectorises, which
/// makes it ~30× cheaper per element in a forward pass.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    const CLAMP: f32 = 7.905_311;
    const A: [f32; 7] = [
        4.893_524_6e-3,
        6.372_619_3e-4,
        1.485_722_4e-5,
        5.122_297e-8,
        -8.604_672e-11,
        2.000_188e-13,
        -2.760_768_5e-16,
    ];
    const B: [f32; 4] = [4.893_525e-3, 2.268_434_6e-3, 1.185_347_1e-4, 1.198_258_4e-6];
    let x = x.clamp(-CLAMP, CLAMP);
    let x2 = x * x;
    let mut p = A[6];
    for a in A[..6].iter().rev() {
        p = p * x2 + a;
    }
    let q = ((B[3] * x2 + B[2]) * x2 + B[1]) * x2 + B[0];
    x * p / q
}

/// [`tanh`] over a slice, compiled for AVX2/AVX-512 too and picked at run time.
#[multiversion::multiversion(targets("x86_64+avx512f+avx2+fma", "x86_64+avx2+fma"))]
fn tanh_slice(xs: &mut [f32]) {
    for x in xs.iter_mut() {
        *x = tanh(*x);
    }
}

impl Activation {
    /// Applies the activation to every element in place.
    pub fn apply_slice(self, xs: &mut [f32]) {
        match self {
            Activation::Tanh => tanh_slice(xs),
            // Branch-free (max(x, slope·x) for slope < 1), so it vectorises and signs that change
            // at random cost no mispredicted branches.
            Activation::LeakyRelu => xs.iter_mut().for_each(|x| *x = x.max(LEAKY_SLOPE * *x)),
            Activation::Relu => xs.iter_mut().for_each(|x| *x = x.max(0.0)),
            Activation::Identity => {}
        }
    }

    /// The derivative at the point whose activation is `y` (tanh: 1 − y²; the ReLUs: by the sign
    /// of `y`, which is the sign of the input; identity: 1).
    pub fn grad_from_output(self, y: f32) -> f32 {
        match self {
            Activation::Tanh => 1.0 - y * y,
            Activation::LeakyRelu => {
                if y > 0.0 {
                    1.0
                } else {
                    LEAKY_SLOPE
                }
            }
            Activation::Relu => {
                if y > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Activation::Identity => 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rational_tanh_is_within_5e_7_of_the_exact_value() {
        let mut worst = 0.0f64;
        for i in -2_000_000..=2_000_000 {
            let x = i as f32 * 1e-5; // [−20, 20] in steps of 1e-5
            let err = (tanh(x) as f64 - (x as f64).tanh()).abs();
            worst = worst.max(err);
        }
        assert!(worst < 5e-7, "largest error {worst:e}");
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(f32::INFINITY), 1.0);
        assert_eq!(tanh(-1e30), -1.0);
        assert!(tanh(f32::NAN).is_nan());
        let mut xs = [-3.0f32, -0.5, 0.0, 0.25, 9.0];
        let want = xs.map(tanh);
        Activation::Tanh.apply_slice(&mut xs);
        assert_eq!(xs, want);
    }

    #[test]
    fn each_activation_and_its_derivative_match_the_definition() {
        let mut xs = [-2.0f32, 0.5, 0.0];
        Activation::LeakyRelu.apply_slice(&mut xs);
        assert_eq!(xs, [-0.02, 0.5, 0.0]);
        let mut xs = [-2.0f32, 0.5];
        Activation::Relu.apply_slice(&mut xs);
        assert_eq!(xs, [0.0, 0.5]);
        let mut xs = [-2.0f32, 0.5];
        Activation::Identity.apply_slice(&mut xs);
        assert_eq!(xs, [-2.0, 0.5]);
        assert_eq!(Activation::Tanh.grad_from_output(0.5), 0.75);
        assert_eq!(Activation::LeakyRelu.grad_from_output(-0.02), LEAKY_SLOPE);
        assert_eq!(Activation::LeakyRelu.grad_from_output(0.5), 1.0);
        assert_eq!(Activation::Relu.grad_from_output(0.0), 0.0);
        assert_eq!(Activation::Identity.grad_from_output(-3.0), 1.0);
    }
}
