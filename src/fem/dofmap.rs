//! Sparsity of a mixed (multi-field) operator from per-element degree-of-freedom lists.
//!
//! [`ElementSparsity`] is the general counterpart of the P1 [`SparsityPattern`](super::SparsityPattern):
//! every element lists `m` global dofs (for Taylor–Hood P2/P1 mechanics, 12 displacement dofs and
//! 3 pressure dofs), the compressed-row pattern is the union of the element couplings (symmetric,
//! sorted columns, diagonal present), and each element keeps the m² positions of its element matrix
//! in the value array, so reassembly (every Newton iteration) is a scatter with no search.

use rayon::prelude::*;

/// Compressed-row pattern of an operator assembled from dense element matrices.
#[derive(Debug, Clone)]
pub struct ElementSparsity {
    /// Number of rows (= dofs).
    pub n: usize,
    /// Dofs per element.
    pub m: usize,
    /// Row starts, length n + 1.
    pub row_ptr: Vec<u32>,
    /// Column indices, sorted within each row.
    pub col_idx: Vec<u32>,
    /// Global dofs of every element, `m` per element.
    pub element_dofs: Vec<u32>,
    /// Value-array slot of entry (i, j) of element e at `e·m² + i·m + j`.
    pub slots: Vec<u32>,
}

impl ElementSparsity {
    /// Builds the pattern for `n` dofs from `element_dofs` (m consecutive entries per element).
    ///
    /// # Panics
    /// If `element_dofs.len()` is not a multiple of `m`, a dof is ≥ n, or the pattern exceeds
    /// u32 indexing (more than 4·10⁹ entries).
    pub fn new(n: usize, m: usize, element_dofs: Vec<u32>) -> Self {
        assert!(m > 0 && element_dofs.len().is_multiple_of(m));
        let n_el = element_dofs.len() / m;
        // Rows collect their column lists from the elements touching them.
        let mut counts = vec![0u32; n + 1];
        for &d in &element_dofs {
            assert!((d as usize) < n, "dof {d} out of range {n}");
            counts[d as usize + 1] += m as u32;
        }
        for i in 0..n {
            counts[i + 1] += counts[i];
        }
        let mut raw = vec![0u32; counts[n] as usize];
        let mut fill = counts.clone();
        for e in 0..n_el {
            let dofs = &element_dofs[e * m..(e + 1) * m];
            for &r in dofs {
                let at = fill[r as usize] as usize;
                raw[at..at + m].copy_from_slice(dofs);
                fill[r as usize] += m as u32;
            }
        }
        // Sort and deduplicate every row in parallel, then compact.
        let mut rows: Vec<&mut [u32]> = Vec::with_capacity(n);
        let mut rest = raw.as_mut_slice();
        for i in 0..n {
            let len = (counts[i + 1] - counts[i]) as usize;
            let (row, tail) = rest.split_at_mut(len);
            rows.push(row);
            rest = tail;
        }
        let lens: Vec<usize> = rows
            .par_iter_mut()
            .map(|row| {
                row.sort_unstable();
                let mut w = 0;
                for k in 0..row.len() {
                    if k == 0 || row[k] != row[w - 1] {
                        row[w] = row[k];
                        w += 1;
                    }
                }
                w
            })
            .collect();
        let mut row_ptr = Vec::with_capacity(n + 1);
        row_ptr.push(0u32);
        let total: usize = lens.iter().sum();
        assert!(
            total < u32::MAX as usize,
            "pattern too large for u32 indices"
        );
        let mut col_idx = Vec::with_capacity(total);
        for (i, &len) in lens.iter().enumerate() {
            let s = counts[i] as usize;
            col_idx.extend_from_slice(&raw[s..s + len]);
            row_ptr.push(col_idx.len() as u32);
        }
        drop(raw);
        let mut slots = vec![0u32; n_el * m * m];
        slots.par_chunks_mut(m * m).enumerate().for_each(|(e, s)| {
            let dofs = &element_dofs[e * m..(e + 1) * m];
            for (i, &r) in dofs.iter().enumerate() {
                let (a, b) = (
                    row_ptr[r as usize] as usize,
                    row_ptr[r as usize + 1] as usize,
                );
                let cols = &col_idx[a..b];
                for (j, &c) in dofs.iter().enumerate() {
                    let k = cols.binary_search(&c).expect("coupling is in the pattern");
                    s[i * m + j] = (a + k) as u32;
                }
            }
        });
        Self {
            n,
            m,
            row_ptr,
            col_idx,
            element_dofs,
            slots,
        }
    }

    /// Number of elements.
    pub fn n_elements(&self) -> usize {
        self.element_dofs.len() / self.m
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.col_idx.len()
    }

    /// Global dofs of element `e`.
    pub fn dofs(&self, e: usize) -> &[u32] {
        &self.element_dofs[e * self.m..(e + 1) * self.m]
    }

    /// Position of entry (r, c) in the value array, if stored.
    pub fn find(&self, r: usize, c: usize) -> Option<usize> {
        let (a, b) = (self.row_ptr[r] as usize, self.row_ptr[r + 1] as usize);
        self.col_idx[a..b]
            .binary_search(&(c as u32))
            .ok()
            .map(|k| a + k)
    }

    /// y = A x for the matrix with `values` in this pattern (rows in parallel).
    ///
    /// # Panics
    /// If the lengths do not match the pattern.
    pub fn mul_vec(&self, values: &[f64], x: &[f64], y: &mut [f64]) {
        assert!(values.len() == self.nnz() && x.len() == self.n && y.len() == self.n);
        y.par_iter_mut().enumerate().for_each(|(i, yi)| {
            let (s, e) = (self.row_ptr[i] as usize, self.row_ptr[i + 1] as usize);
            *yi = self.col_idx[s..e]
                .iter()
                .zip(&values[s..e])
                .map(|(&c, v)| v * x[c as usize])
                .sum();
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two overlapping "elements" on 4 dofs: the pattern is the union of their couplings, the
    /// slots scatter to the right entries and mul_vec agrees with the dense product.
    #[test]
    fn pattern_slots_and_product() {
        let p = ElementSparsity::new(4, 3, vec![0, 1, 2, 2, 1, 3]);
        assert_eq!(p.row_ptr, vec![0, 3, 7, 11, 14]);
        assert_eq!(p.find(0, 3), None);
        let mut values = vec![0.0; p.nnz()];
        let mut dense = [[0.0; 4]; 4];
        for e in 0..2 {
            for i in 0..3 {
                for j in 0..3 {
                    let v = (1 + e * 9 + i * 3 + j) as f64;
                    values[p.slots[e * 9 + i * 3 + j] as usize] += v;
                    dense[p.dofs(e)[i] as usize][p.dofs(e)[j] as usize] += v;
                }
            }
        }
        let x = [1.0, -2.0, 0.5, 3.0];
        let mut y = [0.0; 4];
        p.mul_vec(&values, &x, &mut y);
        for i in 0..4 {
            let d: f64 = (0..4).map(|j| dense[i][j] * x[j]).sum();
            assert!((y[i] - d).abs() < 1e-12);
        }
    }
}
