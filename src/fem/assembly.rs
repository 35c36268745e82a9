//! Sparse assembly into a fixed pattern.
//!
//! [`SparsityPattern`] is the node-adjacency graph of a P1 mesh in compressed-row form (sorted
//! columns, diagonal included), plus for every triangle the positions of its 3×3 element matrix
//! in the value array. Assembling a matrix is then a scatter `values[slot] += k_e[i][j]`, with no
//! search and no allocation: the pattern is built once and every later operator (mass, stiffness
//! with a new tensor field each step, M + dt·K) reuses it. The matrices are symmetric, so the CSR
//! arrays are also the CSC arrays of the same matrix (what faer's sparse Cholesky reads).

use super::p1::{consistent_mass, P1Triangle};
use super::quadrature::QuadratureRule;
use crate::mesh::Mesh;
use nalgebra::Matrix2;
use rayon::prelude::*;

/// Compressed-row sparsity of a P1 operator with per-element scatter slots.
#[derive(Debug, Clone)]
pub struct SparsityPattern {
    /// Number of rows (= nodes).
    pub n: usize,
    /// Row starts, length n + 1.
    pub row_ptr: Vec<u32>,
    /// Column indices, sorted within each row.
    pub col_idx: Vec<u32>,
    /// Position in the value array of each diagonal entry.
    pub diag: Vec<u32>,
    /// For each triangle, slot of entry (i, j) of its element matrix at index 3i + j.
    pub element_slots: Vec<[u32; 9]>,
}

/// Storage type of sparse matrix values, `f64` or `f32`; products always accumulate in `f64`.
pub trait MatrixValue: Copy + Send + Sync + Default + 'static {
    /// Rounds an assembled value to the storage type.
    fn from_f64(x: f64) -> Self;
    /// The stored value in double precision.
    fn get(self) -> f64;
}

impl MatrixValue for f32 {
    #[inline]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn get(self) -> f64 {
        f64::from(self)
    }
}

impl MatrixValue for f64 {
    #[inline]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline]
    fn get(self) -> f64 {
        self
    }
}

/// Rows per parallel task of the sparse matrix–vector products.
const MUL_CHUNK: usize = 4096;

impl SparsityPattern {
    /// Builds the pattern of a P1 operator on `mesh`.
    pub fn p1(mesh: &Mesh) -> Self {
        let n = mesh.n_nodes();
        let mut neighbours: Vec<Vec<u32>> = vec![Vec::with_capacity(7); n];
        for t in &mesh.triangles {
            for &a in t {
                for &b in t {
                    neighbours[a].push(b as u32);
                }
            }
        }
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut col_idx = Vec::new();
        row_ptr.push(0u32);
        for row in &mut neighbours {
            row.sort_unstable();
            row.dedup();
            col_idx.extend_from_slice(row);
            row_ptr.push(col_idx.len() as u32);
        }
        let find = |r: usize, c: usize| -> u32 {
            let (s, e) = (row_ptr[r] as usize, row_ptr[r + 1] as usize);
            let k = col_idx[s..e]
                .binary_search(&(c as u32))
                .expect("entry belongs to the pattern by construction");
            (s + k) as u32
        };
        let diag = (0..n).map(|i| find(i, i)).collect();
        let element_slots = mesh
            .triangles
            .iter()
            .map(|t| {
                let mut s = [0u32; 9];
                for i in 0..3 {
                    for j in 0..3 {
                        s[3 * i + j] = find(t[i], t[j]);
                    }
                }
                s
            })
            .collect();
        Self {
            n,
            row_ptr,
            col_idx,
            diag,
            element_slots,
        }
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.col_idx.len()
    }

    /// y = A x for the matrix with `values` in this pattern (rows in parallel).
    pub fn mul_vec<T: MatrixValue>(&self, values: &[T], x: &[f64], y: &mut [f64]) {
        assert!(values.len() == self.nnz() && x.len() == self.n && y.len() == self.n);
        y.par_chunks_mut(MUL_CHUNK).enumerate().for_each(|(c, ys)| {
            self.rows_times(values, x, c, ys);
        });
    }

    /// y = A x, returning xᵀy (= xᵀAx) computed in the same pass (used by CG for pᵀAp).
    ///
    /// The dot product is summed per chunk of 4096 rows in parallel and the chunk sums are then
    /// added in index order (`partials` holds them; no allocation once it has the capacity):
    /// the result is bitwise the same for any number of threads.
    ///
    /// # Panics
    /// If the lengths do not match the pattern.
    pub fn mul_vec_dot<T: MatrixValue>(
        &self,
        values: &[T],
        x: &[f64],
        y: &mut [f64],
        partials: &mut Vec<f64>,
    ) -> f64 {
        assert!(values.len() == self.nnz() && x.len() == self.n && y.len() == self.n);
        y.par_chunks_mut(MUL_CHUNK)
            .enumerate()
            .map(|(c, ys)| self.rows_times(values, x, c, ys))
            .collect_into_vec(partials);
        partials.iter().sum()
    }

    /// Rows `c·4096 ..` of A x into `ys`; returns Σ x_i (A x)_i over them.
    #[inline]
    fn rows_times<T: MatrixValue>(&self, values: &[T], x: &[f64], c: usize, ys: &mut [f64]) -> f64 {
        let mut dot = 0.0;
        for (k, yi) in ys.iter_mut().enumerate() {
            let i = c * MUL_CHUNK + k;
            let (s, e) = (self.row_ptr[i] as usize, self.row_ptr[i + 1] as usize);
            let cols = &self.col_idx[s..e];
            let vals = &values[s..e];
            // Two accumulators break the floating-point add dependency chain.
            let (mut a0, mut a1) = (0.0, 0.0);
            let mut pairs = cols.chunks_exact(2).zip(vals.chunks_exact(2));
            for (c2, v2) in &mut pairs {
                a0 += v2[0].get() * x[c2[0] as usize];
                a1 += v2[1].get() * x[c2[1] as usize];
            }
            if cols.len() % 2 == 1 {
                a0 += vals[vals.len() - 1].get() * x[cols[cols.len() - 1] as usize];
            }
            *yi = a0 + a1;
            dot += x[i] * *yi;
        }
        dot
    }

    /// Adds an element matrix of triangle `t` into `values`.
    #[inline]
    pub fn add_element(&self, values: &mut [f64], t: usize, k: &[[f64; 3]; 3]) {
        let s = &self.element_slots[t];
        for i in 0..3 {
            for j in 0..3 {
                values[s[3 * i + j] as usize] += k[i][j];
            }
        }
    }
}

/// A 2×2 tensor per quadrature point of every triangle: `values[t * n_q + q]`.
#[derive(Debug, Clone)]
pub struct TensorField {
    /// Quadrature rule the points belong to.
    pub rule: QuadratureRule,
    /// Tensors, triangle-major.
    pub values: Vec<Matrix2<f64>>,
}

impl TensorField {
    /// The same tensor at every point.
    pub fn constant(mesh: &Mesh, rule: QuadratureRule, d: Matrix2<f64>) -> Self {
        let values = vec![d; mesh.n_triangles() * rule.len()];
        Self { rule, values }
    }

    /// Tensor given as a function of the physical position of each quadrature point.
    pub fn from_fn(
        mesh: &Mesh,
        rule: QuadratureRule,
        f: impl Fn([f64; 2]) -> Matrix2<f64>,
    ) -> Self {
        let mut values = Vec::with_capacity(mesh.n_triangles() * rule.len());
        for t in 0..mesh.n_triangles() {
            let p = mesh.triangle_points(t);
            for q in 0..rule.len() {
                values.push(f(rule.position(q, &p)));
            }
        }
        Self { rule, values }
    }

    /// Quadrature-weighted mean of the tensor over triangle `t` (Σ_q w_q D_q).
    #[inline]
    pub fn element_mean(&self, t: usize) -> Matrix2<f64> {
        let nq = self.rule.len();
        self.values[t * nq..(t + 1) * nq]
            .iter()
            .zip(&self.rule.weights)
            .fold(Matrix2::zeros(), |acc, (d, &w)| acc + d * w)
    }
}

/// Stiffness K = ∫ ∇φ_i · D ∇φ_j assembled into `values` (overwritten).
///
/// Element matrices are computed in parallel into `scratch` (one 3×3 per triangle, reused between
/// calls) and scattered serially into the shared pattern.
pub fn assemble_stiffness(
    mesh: &Mesh,
    elements: &[P1Triangle],
    pattern: &SparsityPattern,
    d: &TensorField,
    scratch: &mut Vec<[[f64; 3]; 3]>,
    values: &mut [f64],
) {
    scratch.resize(mesh.n_triangles(), [[0.0; 3]; 3]);
    scratch
        .par_iter_mut()
        .enumerate()
        .with_min_len(1024)
        .for_each(|(t, k)| *k = elements[t].stiffness(&d.element_mean(t)));
    values.fill(0.0);
    for (t, k) in scratch.iter().enumerate() {
        pattern.add_element(values, t, k);
    }
}

/// Consistent mass matrix ∫ φ_i φ_j into `values` (overwritten).
pub fn assemble_consistent_mass(
    elements: &[P1Triangle],
    pattern: &SparsityPattern,
    values: &mut [f64],
) {
    values.fill(0.0);
    for (t, e) in elements.iter().enumerate() {
        pattern.add_element(values, t, &consistent_mass(e.area));
    }
}

/// Lumped (row-sum) mass: |T|/3 to each vertex.
pub fn lumped_mass(mesh: &Mesh, elements: &[P1Triangle]) -> Vec<f64> {
    let mut m = vec![0.0; mesh.n_nodes()];
    for (t, e) in mesh.triangles.iter().zip(elements) {
        for &v in t {
            m[v] += e.area / 3.0;
        }
    }
    m
}

/// Load vector F_i = ∫_Ω f φ_i dX with quadrature `rule`, overwritten into `out`.
///
/// On each triangle T, ∫_T f φ_i ≈ |T| Σ_q w_q f(X_q) λ_i(q): f is evaluated at the physical
/// position X_q of each quadrature point, φ_i there is its barycentric coordinate λ_i(q), and the
/// weights (Σ w_q = 1) are scaled by the area |T|. The result is exact when f is a polynomial of
/// degree ≤ `rule.degree − 1`; otherwise the quadrature error is O(h^{degree+1}) per element.
///
/// # Panics
/// If `out.len()` differs from the number of nodes or `elements.len()` from the number of triangles.
pub fn assemble_load(
    mesh: &Mesh,
    elements: &[P1Triangle],
    rule: &QuadratureRule,
    f: impl Fn([f64; 2]) -> f64,
    out: &mut [f64],
) {
    assert_eq!(
        out.len(),
        mesh.n_nodes(),
        "load vector length must equal the number of nodes"
    );
    assert_eq!(
        elements.len(),
        mesh.n_triangles(),
        "one P1Triangle per mesh triangle"
    );
    out.fill(0.0);
    for (t, (tri, e)) in mesh.triangles.iter().zip(elements).enumerate() {
        let p = mesh.triangle_points(t);
        for (q, (l, &w)) in rule.points.iter().zip(&rule.weights).enumerate() {
            let fw = f(rule.position(q, &p)) * w * e.area;
            for i in 0..3 {
                out[tri[i]] += fw * l[i];
            }
        }
    }
}

/// P1 element geometry of every triangle of `mesh`.
pub fn p1_elements(mesh: &Mesh) -> Vec<P1Triangle> {
    (0..mesh.n_triangles())
        .map(|t| P1Triangle::new(&mesh.triangle_points(t)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::unstructured_rectangle;

    #[test]
    fn mass_integrates_one_and_stiffness_annihilates_constants() {
        let m = unstructured_rectangle(3.0, 2.0, 0.4).unwrap();
        let el = p1_elements(&m);
        let p = SparsityPattern::p1(&m);
        let mut mass = vec![0.0; p.nnz()];
        assemble_consistent_mass(&el, &p, &mut mass);
        assert!((mass.iter().sum::<f64>() - 6.0).abs() < 1e-12);
        assert!((lumped_mass(&m, &el).iter().sum::<f64>() - 6.0).abs() < 1e-12);
        let d = TensorField::from_fn(&m, QuadratureRule::triangle(2), |x| {
            Matrix2::new(1.0 + x[0], 0.2, 0.2, 2.0 + x[1])
        });
        let mut k = vec![0.0; p.nnz()];
        assemble_stiffness(&m, &el, &p, &d, &mut Vec::new(), &mut k);
        let ones = vec![1.0; p.n];
        let mut y = vec![0.0; p.n];
        p.mul_vec(&k, &ones, &mut y);
        assert!(y.iter().all(|v| v.abs() < 1e-12));
        // Energy of a linear function u = x with D: ∫ D_xx = ∫ (1 + x) = 6 + 9/2·2 = 15.
        let x: Vec<f64> = m.points.iter().map(|p| p[0]).collect();
        p.mul_vec(&k, &x, &mut y);
        let energy: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
        assert!((energy - 15.0).abs() < 1e-10, "{energy}");
    }

    #[test]
    fn load_vector_integrates_constants_and_linear_functions() {
        let (lx, ly) = (3.0, 2.0);
        let m = unstructured_rectangle(lx, ly, 0.4).unwrap();
        let el = p1_elements(&m);
        let mut f = vec![0.0; m.n_nodes()];
        // Σ_i ∫ 1·φ_i = ∫ 1 = |Ω| (the φ_i are a partition of unity); degree 1 is exact.
        assemble_load(&m, &el, &QuadratureRule::triangle(1), |_| 1.0, &mut f);
        assert!((f.iter().sum::<f64>() - lx * ly).abs() < 1e-12);
        // Σ_i ∫ x φ_i = ∫ x = lx²·ly/2, and node by node ∫ x φ_i = Σ_j M_ij x_j because x is P1
        // (x φ_i is quadratic, so the degree-2 rule is exact).
        assemble_load(&m, &el, &QuadratureRule::triangle(2), |x| x[0], &mut f);
        assert!((f.iter().sum::<f64>() - 0.5 * lx * lx * ly).abs() < 1e-12);
        let p = SparsityPattern::p1(&m);
        let mut mass = vec![0.0; p.nnz()];
        assemble_consistent_mass(&el, &p, &mut mass);
        let x: Vec<f64> = m.points.iter().map(|p| p[0]).collect();
        let mut mx = vec![0.0; p.n];
        p.mul_vec(&mass, &x, &mut mx);
        assert!(f.iter().zip(&mx).all(|(a, b)| (a - b).abs() < 1e-13));
        // The output is overwritten, not accumulated.
        assemble_load(&m, &el, &QuadratureRule::triangle(5), |_| 2.0, &mut f);
        assert!((f.iter().sum::<f64>() - 2.0 * lx * ly).abs() < 1e-12);
    }
}
