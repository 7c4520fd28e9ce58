//! The matrix product behind every layer.
//!
//! A product whose sides all exceed 5 goes through nalgebra's `gemm`, which hands it to
//! `matrixmultiply` (packed panels, AVX-512 / AVX2 + FMA / AVX micro-kernels picked at run
//! time, one thread); a smaller one (the actor's 3 and the critic's 1 output, a batch of one)
//! runs in `small_gemm`. Either way the order of the sums depends only on the shapes and on
//! the CPU's features, so a run is reproducible on one machine, not bit-identical across
//! machines with different features.
//!
//! nalgebra is column-major and our matrices are row-major, so C = A·B is computed as
//! Cᵀ = Bᵀ·Aᵀ. B must be row-major: nalgebra's small-product loops walk the columns of C
//! and of the first operand (here Cᵀ and Bᵀ) as contiguous slices, and in 0.35 they overrun
//! a column whose elements are not adjacent (dimforge/nalgebra#1616). With C and B
//! row-major every column they walk is contiguous; A may have any strides.

use nalgebra::{Dyn, MatrixView, MatrixViewMut, U1};

/// A `rows × cols` matrix read as `m(i, j) = data[i·row_stride + j·col_stride]`, so the
/// same product multiplies by X and by Xᵀ without copying.
#[derive(Clone, Copy)]
pub(super) struct Strided<'a> {
    pub(crate) data: &'a [f32],
    pub(crate) row_stride: usize,
    pub(crate) col_stride: usize,
}

impl<'a> Strided<'a> {
    /// A row-major matrix with `cols` columns.
    pub(super) fn rows(data: &'a [f32], cols: usize) -> Self {
        Strided { data, row_stride: cols, col_stride: 1 }
    }

    /// The transpose of a row-major matrix with `cols` columns.
    pub(super) fn transposed(data: &'a [f32], cols: usize) -> Self {
        Strided { data, row_stride: 1, col_stride: cols }
    }
}

/// C (m × n, row-major) = A (m × k) · B (k × n, row-major), plus `bias` (n) added to
/// every row.
///
/// # Panics
/// If a slice is too short for its shape.
pub(super) fn gemm(
    (m, n, k): (usize, usize, usize),
    a: Strided<'_>,
    b: &[f32],
    bias: Option<&[f32]>,
    c: &mut [f32],
) {
    let c = &mut c[..m * n];
    if m.min(n).min(k) <= SMALL {
        return small_gemm((m, n, k), a, b, bias, c);
    }
    // With β = 0 the product never reads C, so only a bias has to be written first.
    let beta = match bias {
        Some(bias) => {
            for row in c.chunks_exact_mut(n) {
                row.copy_from_slice(&bias[..n]);
            }
            1.0
        }
        None => 0.0,
    };
    // Column-major, each of Cᵀ (n × m) and Bᵀ (n × k) has unit row stride.
    let mut ct: MatrixViewMut<'_, f32, Dyn, Dyn, U1, Dyn> =
        MatrixViewMut::from_slice_with_strides_generic(c, Dyn(n), Dyn(m), U1, Dyn(n));
    let bt: MatrixView<'_, f32, Dyn, Dyn, U1, Dyn> =
        MatrixView::from_slice_with_strides_generic(&b[..k * n], Dyn(n), Dyn(k), U1, Dyn(n));
    let at: MatrixView<'_, f32, Dyn, Dyn, Dyn, Dyn> = MatrixView::from_slice_with_strides_generic(
        a.data,
        Dyn(k),
        Dyn(m),
        Dyn(a.col_stride),
        Dyn(a.row_stride),
    );
    ct.gemm(1.0, &bt, &at, beta);
}

/// nalgebra's `SMALL_DIM`: a product with a side this short or shorter it computes with its
/// own loops rather than `matrixmultiply`.
const SMALL: usize = 5;

/// [`gemm`] for a product with a short side (the actor's 3 and the critic's 1 output, a
/// batch of one), as a sum of k outer products: each entry is summed in the order of p,
/// and consecutive updates go to different entries. Accumulating one row of C at a time
/// instead chains every addition on the previous one through memory when rows are 1 to 3
/// wide, and nalgebra's loops for these shapes (a strided axpy per column of C) took a
/// fifth of an update; rows of 1 to 5 are unrolled at compile time for the same reason.
fn small_gemm(
    (m, n, k): (usize, usize, usize),
    a: Strided<'_>,
    b: &[f32],
    bias: Option<&[f32]>,
    c: &mut [f32],
) {
    for row in c.chunks_exact_mut(n) {
        match bias {
            Some(bias) => row.copy_from_slice(&bias[..n]),
            None => row.fill(0.0),
        }
    }
    let b = &b[..k * n];
    match n {
        1 => outer_products::<1>(m, a, b, c),
        2 => outer_products::<2>(m, a, b, c),
        3 => outer_products::<3>(m, a, b, c),
        4 => outer_products::<4>(m, a, b, c),
        5 => outer_products::<5>(m, a, b, c),
        _ => {
            for (p, b_row) in b.chunks_exact(n).enumerate() {
                for (i, row) in c.chunks_exact_mut(n).enumerate() {
                    let av = a.data[i * a.row_stride + p * a.col_stride];
                    for (cv, &bv) in row.iter_mut().zip(b_row) {
                        *cv += av * bv;
                    }
                }
            }
        }
    }
}

/// C += A·B for C with `N` columns, one outer product (column p of A, row p of B) at a time.
fn outer_products<const N: usize>(m: usize, a: Strided<'_>, b: &[f32], c: &mut [f32]) {
    let (c, _) = c.as_chunks_mut::<N>();
    let (b, _) = b.as_chunks::<N>();
    for (p, b_row) in b.iter().enumerate() {
        if a.row_stride == 1 {
            // A column of A is contiguous (A = Xᵀ): the loop vectorises over the rows.
            let column = &a.data[p * a.col_stride..][..m];
            for (row, &av) in c.iter_mut().zip(column) {
                for j in 0..N {
                    row[j] += av * b_row[j];
                }
            }
        } else {
            for (i, row) in c.iter_mut().enumerate() {
                let av = a.data[i * a.row_stride + p * a.col_stride];
                for j in 0..N {
                    row[j] += av * b_row[j];
                }
            }
        }
    }
}
