//! The one matrix product: `dst (+)= lhs · rhs` on f32 with explicit strides, on the `gemm` crate,
//! every stride pattern checked against the slice lengths before the call so it is sound for any
//! input. Products of at least [`PARALLEL_MIN`] multiply-adds use every core of rayon's pool.

/// Multiply-adds from which a product is split across rayon's threads: the 256-wide layers of
/// the reference's adversarial networks and the graph's encoders at a training batch (512 × 256
/// × 256 is 2²⁵), not the 64-wide flocking layers (2²¹ at batch 512), whose product is too short
/// to pay for waking the other thread, nor a single query's rows.
pub const PARALLEL_MIN: usize = 1 << 24;

/// Row and column stride of a matrix operand in its slice (row-major `r × c`: `{ row: c, col: 1 }`;
/// the transpose of a row-major `c × r` matrix read in place: `{ row: 1, col: c }`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Strides {
    pub row: usize,
    pub col: usize,
}

impl Strides {
    /// A row-major matrix with `cols` columns.
    pub fn row_major(cols: usize) -> Strides {
        Strides { row: cols, col: 1 }
    }

    /// The transpose of a row-major matrix with `cols` columns, read in place.
    pub fn transposed(cols: usize) -> Strides {
        Strides { row: 1, col: cols }
    }

    /// The largest offset of a `rows × cols` matrix with these strides (both at least 1), or
    /// `None` on overflow.
    fn reach(self, rows: usize, cols: usize) -> Option<usize> {
        (rows - 1).checked_mul(self.row).and_then(|a| {
            (cols - 1)
                .checked_mul(self.col)
                .and_then(|b| a.checked_add(b))
        })
    }
}

/// `dst[m × n] = lhs[m × k] · rhs[k × n]`, or `dst += …` when `accumulate`. Panics when an
/// operand's slice is shorter than its shape and strides need.
#[allow(clippy::too_many_arguments)]
pub fn matmul(
    (m, k, n): (usize, usize, usize),
    lhs: &[f32],
    lhs_s: Strides,
    rhs: &[f32],
    rhs_s: Strides,
    dst: &mut [f32],
    dst_s: Strides,
    accumulate: bool,
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(
        dst_s.reach(m, n).is_some_and(|r| r < dst.len()),
        "matmul: dst is too short for {m} × {n}"
    );
    if k == 0 {
        if !accumulate {
            for i in 0..m {
                for j in 0..n {
                    dst[i * dst_s.row + j * dst_s.col] = 0.0;
                }
            }
        }
        return;
    }
    assert!(
        lhs_s.reach(m, k).is_some_and(|r| r < lhs.len()),
        "matmul: lhs is too short for {m} × {k}"
    );
    assert!(
        rhs_s.reach(k, n).is_some_and(|r| r < rhs.len()),
        "matmul: rhs is too short for {k} × {n}"
    );
    let parallelism = if m.saturating_mul(k).saturating_mul(n) >= PARALLEL_MIN {
        gemm::Parallelism::Rayon(0)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: the asserts above bound the largest offset each operand is read or written at by
    // its slice's length; the operands do not alias (one &mut, two & borrows).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            dst_s.col as isize,
            dst_s.row as isize,
            accumulate,
            lhs.as_ptr(),
            lhs_s.col as isize,
            lhs_s.row as isize,
            rhs.as_ptr(),
            rhs_s.col as isize,
            rhs_s.row as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_with_every_stride_pattern_match_the_hand_computed_values() {
        // A = [[1, 2, 3], [4, 5, 6]] (2 × 3), B = [[1, 0], [0, 1], [1, 1]] (3 × 2)
        // A·B = [[4, 5], [10, 11]]
        let a = [1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0];
        let a_t = [1.0f32, 4.0, 2.0, 5.0, 3.0, 6.0]; // Aᵀ stored row-major (3 × 2)
        let b = [1.0f32, 0.0, 0.0, 1.0, 1.0, 1.0];
        let mut c = [0.0f32; 4];
        matmul(
            (2, 3, 2),
            &a,
            Strides::row_major(3),
            &b,
            Strides::row_major(2),
            &mut c,
            Strides::row_major(2),
            false,
        );
        assert_eq!(c, [4.0, 5.0, 10.0, 11.0]);
        // the same product from Aᵀ read in place, accumulated onto the result
        matmul(
            (2, 3, 2),
            &a_t,
            Strides::transposed(2),
            &b,
            Strides::row_major(2),
            &mut c,
            Strides::row_major(2),
            true,
        );
        assert_eq!(c, [8.0, 10.0, 20.0, 22.0]);
        // written transposed: dst[j][i]
        let mut ct = [0.0f32; 4];
        matmul(
            (2, 3, 2),
            &a,
            Strides::row_major(3),
            &b,
            Strides::row_major(2),
            &mut ct,
            Strides::transposed(2),
            false,
        );
        assert_eq!(ct, [4.0, 10.0, 5.0, 11.0]);
    }

    #[test]
    fn a_product_split_across_threads_equals_the_sum_in_f64() {
        // 256 × 256 × 256 = PARALLEL_MIN: the threaded path, Bᵀ read in place.
        let n = 256;
        assert!(n * n * n >= PARALLEL_MIN);
        let a: Vec<f32> = (0..n * n)
            .map(|i| ((i * 7) % 13) as f32 * 0.1 - 0.6)
            .collect();
        let b: Vec<f32> = (0..n * n)
            .map(|i| ((i * 5) % 11) as f32 * 0.1 - 0.5)
            .collect();
        let mut c = vec![0.0f32; n * n];
        matmul(
            (n, n, n),
            &a,
            Strides::row_major(n),
            &b,
            Strides::transposed(n),
            &mut c,
            Strides::row_major(n),
            false,
        );
        for (i, j) in [(0, 0), (3, 250), (128, 7), (255, 255), (200, 129)] {
            let want: f64 = (0..n)
                .map(|k| f64::from(a[i * n + k]) * f64::from(b[j * n + k]))
                .sum();
            assert!((f64::from(c[i * n + j]) - want).abs() < 1e-3, "({i}, {j})");
        }
    }

    #[test]
    fn an_empty_inner_dimension_clears_or_keeps_the_destination() {
        let mut c = [3.0f32; 4];
        matmul(
            (2, 0, 2),
            &[],
            Strides::row_major(0),
            &[],
            Strides::row_major(2),
            &mut c,
            Strides::row_major(2),
            true,
        );
        assert_eq!(c, [3.0; 4]);
        matmul(
            (2, 0, 2),
            &[],
            Strides::row_major(0),
            &[],
            Strides::row_major(2),
            &mut c,
            Strides::row_major(2),
            false,
        );
        assert_eq!(c, [0.0; 4]);
    }

    #[test]
    #[should_panic(expected = "lhs is too short")]
    fn a_short_operand_panics_before_the_product() {
        let mut c = [0.0f32; 4];
        matmul(
            (2, 3, 2),
            &[1.0; 5],
            Strides::row_major(3),
            &[1.0; 6],
            Strides::row_major(2),
            &mut c,
            Strides::row_major(2),
            false,
        );
    }
}
