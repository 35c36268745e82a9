//! Sparse LU of a matrix with a symmetric pattern and non-symmetric values (the mixed-primal
//! mechanics' Jacobian), multifrontal on the supernodal structure of the Cholesky factor of
//! the pattern, in a fill-reducing symmetric order:
//!
//! $$ Π\, P A P^\top = L U, $$
//!
//! P the elimination order (nested dissection from the geometry, or AMD), L unit lower and U
//! upper triangular with the pattern of the Cholesky factor of P A Pᵀ and its transpose, and Π
//! row interchanges confined to the diagonal block of each supernode: partial pivoting inside
//! the block, none across blocks (the static pivoting of X. S. Li and J. W. Demmel, ACM TOMS 29
//! (2003) 110–140, without their perturbation of tiny pivots; the multifrontal method of I. S.
//! Duff and J. K. Reid, ACM TOMS 9 (1983) 302–325). Π is stored as one interchange per
//! supernode, applied when the solves reach it (the rows of L₂₁ are kept in their order before
//! the ancestors' interchanges). Rows never leave their supernode, so the fill is that of the
//! symmetric pattern, not the AᵀA bound of partial pivoting over whole columns. The price is
//! stability: a pivot that is small against the entries below its block is kept (an exactly
//! zero one is an error); the caller refines against the exact matrix
//! ([`super::sparse_direct`]), which removes the growth, and the order should eliminate every
//! zero diagonal (a pressure) after its couplings ([`delay_zero_diagonals`]).
//!
//! Supernode s holds the columns [bₛ, eₛ) of the order and below them the row pattern Rₛ. Its
//! front is the dense matrix on [bₛ, eₛ) ∪ Rₛ:
//!
//! $$ F_s = \begin{pmatrix} F_{11} & F_{12} \\ F_{21} & F_{22} \end{pmatrix}, \quad
//!    Π_s F_{11} = L_{11} U_{11},\; U_{12} = L_{11}^{-1} Π_s F_{12},\;
//!    L_{21} = F_{21} U_{11}^{-1},\; C_s = F_{22} − L_{21} U_{12}, $$
//!
//! assembled from the entries of A in its columns and rows and the contribution blocks C of its
//! children (extend-add); C_s goes to its parent. Supernodes are processed in a postorder of
//! their tree, so the children's blocks are the top of one stack.
//!
//! Parallelism: the tree is cut into a few subtrees of about equal work (the halves of a nested
//! dissection and their halves), factorised and solved as independent rayon tasks; their
//! ancestors, the largest fronts, follow with faer's parallel dense kernels (all of it on one
//! thread when `parallel` is off). The cut does not depend on the number of threads, so
//! neither does any bit of the factor or of a solve.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::factor::{lu_in_place, lu_in_place_scratch};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_unit_lower_triangular_in_place,
    solve_upper_triangular_in_place,
};
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::{amd, SupernodalThreshold};
use faer::sparse::SymbolicSparseColMatRef;
use faer::{Accum, MatMut, MatRef, Par, Side};

/// Subtrees factorised and solved as independent tasks: enough to balance two threads.
const TASKS: usize = 4;

/// At most this many tasks (each holds a workspace with an index map of the matrix size): a
/// forest of more roots, or a node with too many children, stays on one task list.
const MAX_TASKS: usize = 2 * TASKS;

/// Fronts with a Schur update (c · r²) or a block LU (c³) of at least this many
/// multiply-adds use rayon's pool for the dense kernels; smaller ones stay sequential, where
/// the pool's overhead would dominate.
const PARALLEL_WORK: usize = 1 << 22;

/// Why [`StaticPivotLu`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StaticPivotLuError {
    /// faer's symbolic analysis failed (out of memory, index overflow).
    #[error("symbolic analysis failed: {0}")]
    Symbolic(String),
    /// A pivot of the block factorisation is zero or not finite.
    #[error("zero or non-finite pivot {pivot} (elimination order)")]
    Singular {
        /// Pivot in the elimination order.
        pivot: usize,
    },
}

/// The symbolic structure shared by every thread of the factorisation.
struct Structure {
    n: usize,
    /// `order[k]`: the unknown eliminated k-th; `position` is its inverse.
    order: Vec<u32>,
    position: Vec<u32>,
    /// Columns of supernode s: `begin[s]..begin[s + 1]`.
    begin: Vec<usize>,
    /// Row pattern Rₛ below the block (elimination indices): `rows[rows_ptr[s]..rows_ptr[s + 1]]`.
    rows_ptr: Vec<usize>,
    rows: Vec<u32>,
    /// Each supernode's children, in the postorder.
    children_ptr: Vec<usize>,
    children: Vec<u32>,
    /// Supernode s's (c + r) × c panel [L₁₁\U₁₁; L₂₁] at `l_ptr[s]` of the L values, and its
    /// c × r block U₁₂ at `u_ptr[s]` of the U values, both column-major.
    l_ptr: Vec<usize>,
    u_ptr: Vec<usize>,
    /// Position of entry (j, i) of the CSR values for the entry (i, j).
    transpose: Vec<u32>,
    /// For a task's root, the task's index; `u32::MAX` otherwise.
    task_of_root: Vec<u32>,
}

impl Structure {
    fn columns(&self, s: usize) -> (usize, usize) {
        (self.begin[s], self.begin[s + 1])
    }

    fn rows(&self, s: usize) -> &[u32] {
        &self.rows[self.rows_ptr[s]..self.rows_ptr[s + 1]]
    }

    fn children(&self, s: usize) -> &[u32] {
        &self.children[self.children_ptr[s]..self.children_ptr[s + 1]]
    }

    /// Dense work of supernode s's front, c (c + r)² (a proxy for its flops).
    fn work(&self, s: usize) -> f64 {
        let (c, r) = (self.begin[s + 1] - self.begin[s], self.rows(s).len());
        c as f64 * ((c + r) as f64).powi(2)
    }
}

/// A subtree of the supernodal tree that one thread factorises: supernodes `first..=root`
/// (contiguous), visited in `postorder[postorder_range]`.
#[derive(Debug, Clone)]
struct Task {
    first: usize,
    root: usize,
    postorder: std::ops::Range<usize>,
    work: f64,
}

/// The work arrays of one thread.
struct Workspace {
    /// The front's last r columns (its first c are the L panel, written in place).
    right: Vec<f64>,
    /// Contribution blocks of the supernodes whose parent is still to come.
    stack: Vec<f64>,
    top: usize,
    /// Global elimination index → index in the current front.
    local: Vec<u32>,
    dense: MemBuffer,
    perm_fwd: Vec<u32>,
    perm_inv: Vec<u32>,
    gather: Vec<f64>,
    /// Local indices of a child's rows in its parent's front.
    child_local: Vec<u32>,
    /// A task's forward-solve updates of the top unknowns beyond its slice (empty on `main`).
    spill: Vec<f64>,
}

impl Workspace {
    /// Work arrays for the supernodes `nodes` visited in this order, with `spill` entries for
    /// the top unknowns.
    fn new(st: &Structure, nodes: &[u32], spill: usize) -> Self {
        let (mut right, mut block, mut held, mut peak) = (0usize, 0usize, 0usize, 0usize);
        let mut front_rows = 0usize;
        let cb = |s: usize| st.rows(s).len().pow(2);
        for &s in nodes {
            let s = s as usize;
            let (b, e) = st.columns(s);
            let (c, r) = (e - b, st.rows(s).len());
            right = right.max((c + r) * r);
            block = block.max(c.max(r));
            front_rows = front_rows.max(c + r);
            let consumed: usize = st
                .children(s)
                .iter()
                .filter(|&&k| st.task_of_root[k as usize] == u32::MAX)
                .map(|&k| cb(k as usize))
                .sum();
            held = held - consumed + cb(s);
            peak = peak.max(held);
        }
        Self {
            right: vec![0.0; right],
            stack: vec![0.0; peak],
            top: 0,
            local: vec![0; st.n],
            dense: MemBuffer::new(lu_in_place_scratch::<u32, f64>(
                block,
                block,
                Par::rayon(0),
                Default::default(),
            )),
            perm_fwd: vec![0; block],
            perm_inv: vec![0; block],
            gather: vec![0.0; block],
            child_local: vec![0; front_rows],
            spill: vec![0.0; spill],
        }
    }
}

/// The L values, U values and pivots of a contiguous range of supernodes, from supernode
/// `first` on (offsets relative to it).
struct FactorSlices<'a> {
    first: usize,
    l: &'a mut [f64],
    u: &'a mut [f64],
    pivots: &'a mut [u32],
}

/// The matrix being factorised: CSR arrays and values.
#[derive(Clone, Copy)]
struct Csr<'a> {
    row_ptr: &'a [u32],
    col_idx: &'a [u32],
    values: &'a [f64],
}

/// Symbolic structure and numeric factor of Π P A Pᵀ = L U for one symmetric pattern.
pub struct StaticPivotLu {
    st: Structure,
    /// Subtrees factorised in parallel, in increasing `first`; the remaining supernodes (their
    /// ancestors) follow in `top_postorder`, on `main`.
    tasks: Vec<Task>,
    task_workspaces: Vec<Workspace>,
    top_postorder: Vec<u32>,
    /// All supernodes in a postorder (the tasks' ranges index it).
    postorder: Vec<u32>,
    main: Workspace,
    /// The top supernodes in increasing order, their columns, and each column's index among
    /// them (`u32::MAX` for a task's column), and the top values read by the tasks' backward
    /// solves.
    top_supernodes: Vec<u32>,
    top_columns: Vec<u32>,
    top_index: Vec<u32>,
    top_values: Vec<f64>,
    l: Vec<f64>,
    u: Vec<f64>,
    /// Row interchanges Πₛ: block row i of Πₛ F is row `pivots[bₛ + i]` of F.
    pivots: Vec<u32>,
    y: Vec<f64>,
    parallel: bool,
}

impl std::fmt::Debug for StaticPivotLu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StaticPivotLu")
            .field("n", &self.st.n)
            .field("supernodes", &(self.st.begin.len() - 1))
            .field("tasks", &self.tasks.len())
            .field("nnz_factor", &self.nnz_factor())
            .finish()
    }
}

/// The supernodal tree of a symbolic Cholesky structure: (begin, rows_ptr, rows).
type Supernodes = (Vec<usize>, Vec<usize>, Vec<u32>);

fn supernodes(
    n: usize,
    row_ptr: &[u32],
    col_idx: &[u32],
    order: Option<(&[u32], &[u32])>,
) -> Result<(Supernodes, Vec<u32>), StaticPivotLuError> {
    if n == 0 {
        return Ok(((vec![0], vec![0], Vec::new()), Vec::new()));
    }
    let pattern = SymbolicSparseColMatRef::new_checked(n, n, row_ptr, None, col_idx);
    // Without an order, faer's AMD, passed as a custom one: faer's own AMD path may choose a
    // simplicial structure for tiny matrices, whatever the threshold.
    let amd: (Vec<u32>, Vec<u32>);
    let (fwd, inv) = match order {
        Some(o) => o,
        None => {
            let fwd = amd_order(n, row_ptr, col_idx)?;
            let inv = inverse(&fwd);
            amd = (fwd, inv);
            (&amd.0[..], &amd.1[..])
        }
    };
    let ordering = SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(fwd, inv, n));
    let symbolic = factorize_symbolic_cholesky(
        pattern,
        Side::Lower,
        ordering,
        CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        },
    )
    .map_err(|e| StaticPivotLuError::Symbolic(format!("{e:?}")))?;
    let fwd: Vec<u32> = match symbolic.perm() {
        Some(p) => p.arrays().0.to_vec(),
        None => (0..n as u32).collect(),
    };
    let SymbolicCholeskyRaw::Supernodal(sn) = symbolic.raw() else {
        unreachable!("the symbolic analysis is forced supernodal")
    };
    let ns = sn.n_supernodes();
    let begin: Vec<usize> = (0..ns)
        .map(|s| sn.supernode_begin()[s] as usize)
        .chain([n])
        .collect();
    let rows_ptr: Vec<usize> = sn
        .col_ptr_for_row_idx()
        .iter()
        .map(|&p| p as usize)
        .collect();
    let rows = sn.row_idx()[..rows_ptr[ns]].to_vec();
    Ok(((begin, rows_ptr, rows), fwd))
}

/// faer's approximate-minimum-degree order of a symmetric CSR pattern (`order[k]` the unknown
/// eliminated k-th).
///
/// # Errors
/// [`StaticPivotLuError::Symbolic`] when faer runs out of memory.
pub fn amd_order(
    n: usize,
    row_ptr: &[u32],
    col_idx: &[u32],
) -> Result<Vec<u32>, StaticPivotLuError> {
    let pattern = SymbolicSparseColMatRef::new_checked(n, n, row_ptr, None, col_idx);
    let (mut fwd, mut inv) = (vec![0u32; n], vec![0u32; n]);
    let mut mem = MemBuffer::try_new(amd::order_scratch::<u32>(n, col_idx.len()))
        .map_err(|e| StaticPivotLuError::Symbolic(format!("{e:?}")))?;
    amd::order(
        &mut fwd,
        &mut inv,
        pattern,
        Default::default(),
        MemStack::new(&mut mem),
    )
    .map_err(|e| StaticPivotLuError::Symbolic(format!("{e:?}")))?;
    Ok(fwd)
}

/// The inverse of a permutation.
pub fn inverse(order: &[u32]) -> Vec<u32> {
    let mut position = vec![0u32; order.len()];
    for (k, &i) in order.iter().enumerate() {
        position[i as usize] = k as u32;
    }
    position
}

/// `order` with every unknown flagged in `zero_diagonal` moved to just after the last of its
/// unflagged neighbours in the pattern (when that one comes later; those moved behind the same
/// unknown in increasing index), keeping the relative order otherwise. A zero diagonal (a
/// pressure of a saddle point) is then a pivot only once its couplings have been eliminated:
/// its pivot is the Schur complement −B K⁻¹ Bᵀ on them, not a structural zero that pivoting
/// inside its supernode may be unable to avoid.
pub fn delay_zero_diagonals(
    order: &[u32],
    row_ptr: &[u32],
    col_idx: &[u32],
    zero_diagonal: &[bool],
) -> Vec<u32> {
    let position = inverse(order);
    let mut keyed: Vec<(u32, bool, u32)> = order
        .iter()
        .map(|&i| {
            let iu = i as usize;
            if !zero_diagonal[iu] {
                return (position[iu], false, i);
            }
            let last = col_idx[row_ptr[iu] as usize..row_ptr[iu + 1] as usize]
                .iter()
                .filter(|&&j| !zero_diagonal[j as usize])
                .map(|&j| position[j as usize])
                .max();
            (last.unwrap_or(0).max(position[iu]), true, i)
        })
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, _, i)| i).collect()
}

/// Parent of every supernode (`u32::MAX` for a root), children lists (CSR) and a postorder.
type Tree = (Vec<u32>, Vec<usize>, Vec<u32>, Vec<u32>);

fn tree(begin: &[usize], rows_ptr: &[usize], rows: &[u32]) -> Tree {
    let ns = begin.len() - 1;
    let n = begin[ns];
    let mut owner = vec![0u32; n];
    for s in 0..ns {
        owner[begin[s]..begin[s + 1]].fill(s as u32);
    }
    let parent: Vec<u32> = (0..ns)
        .map(|s| {
            if rows_ptr[s + 1] > rows_ptr[s] {
                owner[rows[rows_ptr[s]] as usize]
            } else {
                u32::MAX
            }
        })
        .collect();
    let mut children_ptr = vec![0usize; ns + 1];
    for &p in parent.iter().filter(|&&p| p != u32::MAX) {
        children_ptr[p as usize + 1] += 1;
    }
    for s in 0..ns {
        children_ptr[s + 1] += children_ptr[s];
    }
    let mut fill = children_ptr.clone();
    let mut children = vec![0u32; children_ptr[ns]];
    for (s, &p) in parent.iter().enumerate() {
        if p != u32::MAX {
            children[fill[p as usize]] = s as u32;
            fill[p as usize] += 1;
        }
    }
    // Iterative depth-first postorder from every root.
    let mut postorder = Vec::with_capacity(ns);
    let mut walk: Vec<(u32, usize)> = Vec::new();
    for root in (0..ns).filter(|&s| parent[s] == u32::MAX) {
        walk.push((root as u32, 0));
        while let Some(&mut (s, ref mut next)) = walk.last_mut() {
            let s = s as usize;
            if children_ptr[s] + *next < children_ptr[s + 1] {
                let child = children[children_ptr[s] + *next];
                *next += 1;
                walk.push((child, 0));
            } else {
                postorder.push(s as u32);
                walk.pop();
            }
        }
    }
    (parent, children_ptr, children, postorder)
}

/// Position of entry (j, i) for every stored entry (i, j) of a symmetric CSR pattern.
fn transpose_positions(n: usize, row_ptr: &[u32], col_idx: &[u32]) -> Vec<u32> {
    let mut next: Vec<u32> = row_ptr[..n].to_vec();
    let mut transpose = vec![0u32; col_idx.len()];
    // Row i's entries in increasing column j; entry (j, i) is the next unclaimed one of row j,
    // because rows are visited in increasing i and row j's columns increase.
    for i in 0..n {
        for p in row_ptr[i] as usize..row_ptr[i + 1] as usize {
            let j = col_idx[p] as usize;
            transpose[p] = next[j];
            next[j] += 1;
        }
    }
    transpose
}

/// Subtrees for the threads: starting from the roots, the subtree of most work is replaced by
/// its children until there are [`TASKS`] (at most [`MAX_TASKS`]). The split does not depend
/// on the thread count, so neither do the factor and the solves (one thread runs the tasks one
/// after the other). Empty when a subtree's supernodes are not a contiguous range (they are
/// for nested-dissection orders; the factor's storage is split by ranges).
fn split_tasks(st: &Structure, parent: &[u32], postorder: &[u32]) -> Vec<Task> {
    let ns = parent.len();
    let mut size = vec![1usize; ns];
    let mut work: Vec<f64> = (0..ns).map(|s| st.work(s)).collect();
    let mut first: Vec<usize> = (0..ns).collect();
    let mut position = vec![0usize; ns];
    for (k, &s) in postorder.iter().enumerate() {
        let s = s as usize;
        position[s] = k;
        for &c in st.children(s) {
            let c = c as usize;
            size[s] += size[c];
            work[s] += work[c];
            first[s] = first[s].min(first[c]);
        }
    }
    let mut roots: Vec<usize> = (0..ns).filter(|&s| parent[s] == u32::MAX).collect();
    if roots.len() > MAX_TASKS {
        return Vec::new();
    }
    while roots.len() < TASKS {
        let Some((k, &t)) = roots
            .iter()
            .enumerate()
            .max_by(|a, b| work[*a.1].total_cmp(&work[*b.1]))
        else {
            break;
        };
        if st.children(t).is_empty() || roots.len() + st.children(t).len() > MAX_TASKS + 1 {
            break;
        }
        roots.swap_remove(k);
        roots.extend(st.children(t).iter().map(|&c| c as usize));
    }
    if roots.len() < 2 || roots.iter().any(|&t| first[t] + size[t] != t + 1) {
        return Vec::new();
    }
    roots.sort_unstable_by_key(|&t| first[t]);
    roots
        .into_iter()
        .map(|t| Task {
            first: first[t],
            root: t,
            postorder: position[t] + 1 - size[t]..position[t] + 1,
            work: work[t],
        })
        .collect()
}

impl<'a> FactorSlices<'a> {
    /// The slices before supernode `s` and from it on.
    fn split_at(self, st: &Structure, s: usize) -> (Self, Self) {
        let (l0, l1) = self.l.split_at_mut(st.l_ptr[s] - st.l_ptr[self.first]);
        let (u0, u1) = self.u.split_at_mut(st.u_ptr[s] - st.u_ptr[self.first]);
        let (p0, p1) = self.pivots.split_at_mut(st.begin[s] - st.begin[self.first]);
        (
            Self {
                first: self.first,
                l: l0,
                u: u0,
                pivots: p0,
            },
            Self {
                first: s,
                l: l1,
                u: u1,
                pivots: p1,
            },
        )
    }
}

/// Assembles, factorises and stores supernode s: the entries of A in its rows and columns,
/// the children's contribution blocks (from `ws`'s stack, or from the finished task of a
/// child that was a task's root), the block LU, U₁₂ and L₂₁ into `out`, and its own
/// contribution block onto `ws`'s stack.
fn factor_supernode(
    st: &Structure,
    s: usize,
    a: Csr<'_>,
    ws: &mut Workspace,
    out: &mut FactorSlices<'_>,
    finished: &[Workspace],
    parallel: bool,
) -> Result<(), StaticPivotLuError> {
    let (b, e) = st.columns(s);
    let rows = st.rows(s);
    let (c, r) = (e - b, rows.len());
    let m = c + r;
    for k in b..e {
        ws.local[k] = (k - b) as u32;
    }
    for (i, &k) in rows.iter().enumerate() {
        ws.local[k as usize] = (c + i) as u32;
    }
    let lo = st.l_ptr[s] - st.l_ptr[out.first];
    let panel = &mut out.l[lo..lo + m * c];
    panel.fill(0.0);
    let right = &mut ws.right[..m * r];
    right.fill(0.0);
    let local = &ws.local;
    let add = |panel: &mut [f64], right: &mut [f64], i: usize, j: usize, v: f64| {
        let (li, lj) = (local[i] as usize, local[j] as usize);
        if lj < c {
            panel[li + m * lj] += v;
        } else {
            right[li + m * (lj - c)] += v;
        }
    };
    // Entries of A in the block's rows (columns ≥ b) and, below the block, in its columns.
    for k in b..e {
        let i = st.order[k] as usize;
        for p in a.row_ptr[i] as usize..a.row_ptr[i + 1] as usize {
            let kc = st.position[a.col_idx[p] as usize] as usize;
            if kc >= b {
                add(panel, right, k, kc, a.values[p]);
            }
            if kc >= e {
                add(panel, right, kc, k, a.values[st.transpose[p] as usize]);
            }
        }
    }
    // Extend-add of the children's blocks (pushed in the children's order). The front's
    // indices increase with the elimination order, so a child's rows map to increasing local
    // indices, those in the block first.
    for &child in st.children(s).iter().rev() {
        let child = child as usize;
        let child_rows = st.rows(child);
        let rc = child_rows.len();
        let block = match st.task_of_root[child] {
            u32::MAX => {
                ws.top -= rc * rc;
                &ws.stack[ws.top..ws.top + rc * rc]
            }
            task => &finished[task as usize].stack[..rc * rc],
        };
        let to = &mut ws.child_local[..rc];
        for (t, &k) in to.iter_mut().zip(child_rows) {
            *t = ws.local[k as usize];
        }
        let in_block = to.partition_point(|&t| (t as usize) < c);
        for (jb, &lj) in to.iter().enumerate() {
            let (dest, col) = if jb < in_block {
                (&mut *panel, m * lj as usize)
            } else {
                (&mut *right, m * (lj as usize - c))
            };
            let dest = &mut dest[col..col + m];
            for (&li, &v) in to.iter().zip(&block[rc * jb..rc * (jb + 1)]) {
                dest[li as usize] += v;
            }
        }
    }
    let right = &mut ws.right[..m * r];
    let blocks = FrontBlocks { c, r, parallel };
    blocks
        .factor(
            panel,
            right,
            &mut ws.perm_fwd[..c],
            &mut ws.perm_inv[..c],
            &mut ws.gather[..c],
            &mut ws.dense,
        )
        .map_err(|k| StaticPivotLuError::Singular { pivot: b + k })?;
    let pb = b - st.begin[out.first];
    out.pivots[pb..pb + c].copy_from_slice(&ws.perm_fwd[..c]);
    let uo = st.u_ptr[s] - st.u_ptr[out.first];
    let u = &mut out.u[uo..uo + c * r];
    for j in 0..r {
        u[j * c..(j + 1) * c].copy_from_slice(&right[m * j..m * j + c]);
        ws.stack[ws.top + j * r..ws.top + (j + 1) * r]
            .copy_from_slice(&right[m * j + c..m * (j + 1)]);
    }
    ws.top += r * r;
    Ok(())
}

/// Sizes of one front: c pivots, r rows below; `parallel`: may use rayon's pool.
struct FrontBlocks {
    c: usize,
    r: usize,
    parallel: bool,
}

impl FrontBlocks {
    /// Dense partial-pivoting LU of the front's c × c block, then U₁₂, L₂₁ and the Schur
    /// complement in place: `panel` = [F₁₁; F₂₁] (m × c), `right` = [F₁₂; F₂₂] (m × r).
    /// Returns the local index of a zero or non-finite pivot.
    fn factor(
        &self,
        panel: &mut [f64],
        right: &mut [f64],
        perm_fwd: &mut [u32],
        perm_inv: &mut [u32],
        gather: &mut [f64],
        dense: &mut MemBuffer,
    ) -> Result<(), usize> {
        let (c, r) = (self.c, self.r);
        let m = c + r;
        let par = if self.parallel && (c * r * r >= PARALLEL_WORK || c * c * c >= PARALLEL_WORK) {
            Par::rayon(0)
        } else {
            Par::Seq
        };
        let (mut f11, mut f21) =
            MatMut::from_column_major_slice_mut(panel, m, c).split_at_row_mut(c);
        let (mut f12, mut f22) =
            MatMut::from_column_major_slice_mut(right, m, r).split_at_row_mut(c);
        lu_in_place(
            f11.rb_mut(),
            perm_fwd,
            perm_inv,
            par,
            MemStack::new(dense),
            Default::default(),
        );
        if let Some(k) = (0..c).find(|&k| {
            let d = f11[(k, k)];
            d == 0.0 || !d.is_finite()
        }) {
            return Err(k);
        }
        if r == 0 {
            return Ok(());
        }
        // Π F₁₂: block row i is row perm_fwd[i].
        for j in 0..r {
            let mut col = f12.rb_mut().col_mut(j);
            for (g, &p) in gather.iter_mut().zip(perm_fwd.iter()) {
                *g = col[p as usize];
            }
            for (i, &g) in gather.iter().enumerate() {
                col[i] = g;
            }
        }
        solve_unit_lower_triangular_in_place(f11.rb(), f12.rb_mut(), par);
        solve_lower_triangular_in_place(f11.rb().transpose(), f21.rb_mut().transpose_mut(), par);
        matmul(f22.rb_mut(), Accum::Add, f21.rb(), f12.rb(), -1.0, par);
        Ok(())
    }
}

/// The tasks of `tasks`, split in two of about equal work and run with `rayon::join` (one
/// after the other without `parallel`).
fn run_tasks(
    st: &Structure,
    a: Csr<'_>,
    tasks: &[Task],
    workspaces: &mut [Workspace],
    postorder: &[u32],
    out: FactorSlices<'_>,
    parallel: bool,
) -> Result<(), StaticPivotLuError> {
    if let [task] = tasks {
        let (ws, mut out) = (&mut workspaces[0], out);
        ws.top = 0;
        for &s in &postorder[task.postorder.clone()] {
            factor_supernode(st, s as usize, a, ws, &mut out, &[], false)?;
        }
        return Ok(());
    }
    let total: f64 = tasks.iter().map(|t| t.work).sum();
    let mut mid = tasks.len() - 1;
    let mut acc = 0.0;
    for (k, t) in tasks.iter().enumerate() {
        acc += t.work;
        if acc >= 0.5 * total {
            mid = (k + 1).clamp(1, tasks.len() - 1);
            break;
        }
    }
    let (left, right) = out.split_at(st, tasks[mid].first);
    let (wl, wr) = workspaces.split_at_mut(mid);
    let run_left = || run_tasks(st, a, &tasks[..mid], wl, postorder, left, parallel);
    let run_right = || run_tasks(st, a, &tasks[mid..], wr, postorder, right, parallel);
    let (rl, rr) = if parallel {
        rayon::join(run_left, run_right)
    } else {
        (run_left(), run_right())
    };
    rl.and(rr)
}

impl StaticPivotLu {
    /// Symbolic analysis of a symmetric CSR pattern (strictly increasing columns, diagonal
    /// present; checked by the caller) in the elimination order `order` (`order[k]` the unknown
    /// eliminated k-th, with its inverse), or faer's AMD without one; the tree is cut into the
    /// tasks. `parallel`: run the tasks and the largest fronts' dense kernels on rayon's pool.
    ///
    /// # Errors
    /// [`StaticPivotLuError::Symbolic`] when faer's analysis fails.
    pub fn new(
        n: usize,
        row_ptr: &[u32],
        col_idx: &[u32],
        order: Option<(&[u32], &[u32])>,
        parallel: bool,
    ) -> Result<Self, StaticPivotLuError> {
        let ((begin, rows_ptr, rows), fwd) = supernodes(n, row_ptr, col_idx, order)?;
        let (parent, children_ptr, children, postorder) = tree(&begin, &rows_ptr, &rows);
        let ns = begin.len() - 1;
        let (mut l_ptr, mut u_ptr) = (vec![0usize; ns + 1], vec![0usize; ns + 1]);
        for s in 0..ns {
            let (c, r) = (begin[s + 1] - begin[s], rows_ptr[s + 1] - rows_ptr[s]);
            l_ptr[s + 1] = l_ptr[s] + (c + r) * c;
            u_ptr[s + 1] = u_ptr[s] + c * r;
        }
        let mut st = Structure {
            n,
            position: inverse(&fwd),
            order: fwd,
            begin,
            rows_ptr,
            rows,
            children_ptr,
            children,
            l_ptr,
            u_ptr,
            transpose: transpose_positions(n, row_ptr, col_idx),
            task_of_root: vec![u32::MAX; ns],
        };
        let tasks = split_tasks(&st, &parent, &postorder);
        let mut in_task = vec![false; ns];
        for (k, t) in tasks.iter().enumerate() {
            st.task_of_root[t.root] = k as u32;
            in_task[t.first..=t.root].fill(true);
        }
        let top_postorder: Vec<u32> = postorder
            .iter()
            .copied()
            .filter(|&s| !in_task[s as usize])
            .collect();
        let mut top_supernodes = top_postorder.clone();
        top_supernodes.sort_unstable();
        let top_columns: Vec<u32> = top_supernodes
            .iter()
            .flat_map(|&s| st.begin[s as usize] as u32..st.begin[s as usize + 1] as u32)
            .collect();
        let mut top_index = vec![u32::MAX; n];
        for (j, &k) in top_columns.iter().enumerate() {
            top_index[k as usize] = j as u32;
        }
        let task_workspaces = tasks
            .iter()
            .map(|t| Workspace::new(&st, &postorder[t.postorder.clone()], top_columns.len()))
            .collect();
        let main = Workspace::new(&st, &top_postorder, 0);
        let l = vec![0.0; st.l_ptr[ns]];
        let u = vec![0.0; st.u_ptr[ns]];
        Ok(Self {
            l,
            u,
            pivots: vec![0; n],
            y: vec![0.0; n],
            st,
            tasks,
            task_workspaces,
            top_postorder,
            postorder,
            main,
            top_values: vec![0.0; top_columns.len()],
            top_supernodes,
            top_columns,
            top_index,
            parallel,
        })
    }

    /// Entries of L and U stored (dense supernodal blocks included).
    pub fn nnz_factor(&self) -> usize {
        self.l.len() + self.u.len()
    }

    /// Numeric factorisation of the matrix with CSR `values` on the analysed pattern: the
    /// tasks' subtrees (in parallel with `parallel`), then their ancestors.
    ///
    /// # Errors
    /// [`StaticPivotLuError::Singular`] for a zero or non-finite pivot.
    pub fn factorize(
        &mut self,
        row_ptr: &[u32],
        col_idx: &[u32],
        values: &[f64],
    ) -> Result<(), StaticPivotLuError> {
        debug_assert_eq!(
            col_idx.len(),
            self.st.transpose.len(),
            "the analysed pattern"
        );
        let a = Csr {
            row_ptr,
            col_idx,
            values,
        };
        let st = &self.st;
        if !self.tasks.is_empty() {
            let out = FactorSlices {
                first: 0,
                l: &mut self.l,
                u: &mut self.u,
                pivots: &mut self.pivots,
            };
            let first = self.tasks[0].first;
            let (_, out) = out.split_at(st, first);
            run_tasks(
                st,
                a,
                &self.tasks,
                &mut self.task_workspaces,
                &self.postorder,
                out,
                self.parallel,
            )?;
        }
        let mut out = FactorSlices {
            first: 0,
            l: &mut self.l,
            u: &mut self.u,
            pivots: &mut self.pivots,
        };
        self.main.top = 0;
        for &s in &self.top_postorder {
            factor_supernode(
                st,
                s as usize,
                a,
                &mut self.main,
                &mut out,
                &self.task_workspaces,
                self.parallel,
            )?;
        }
        Ok(())
    }
}

/// The factor as the solves read it.
#[derive(Clone, Copy)]
struct FactorRef<'a> {
    st: &'a Structure,
    l: &'a [f64],
    u: &'a [f64],
    pivots: &'a [u32],
}

impl FactorRef<'_> {
    fn panel(&self, s: usize) -> (MatRef<'_, f64>, MatRef<'_, f64>) {
        let (b, e) = self.st.columns(s);
        let (c, r) = (e - b, self.st.rows(s).len());
        MatRef::from_column_major_slice(&self.l[self.st.l_ptr[s]..self.st.l_ptr[s + 1]], c + r, c)
            .split_at_row(c)
    }

    /// Forward step of supernode s on `y` (elimination indices from `base`): y_b ← L₁₁⁻¹ Πₛ y_b,
    /// and `gather[..r]` ← L₂₁ y_b, the updates to subtract from the rows Rₛ.
    fn forward(&self, s: usize, y: &mut [f64], base: usize, gather: &mut [f64]) {
        let (b, e) = self.st.columns(s);
        let (c, r) = (e - b, self.st.rows(s).len());
        let yb = &mut y[b - base..e - base];
        for (g, &p) in gather.iter_mut().zip(&self.pivots[b..e]) {
            *g = yb[p as usize];
        }
        yb.copy_from_slice(&gather[..c]);
        let (l11, l21) = self.panel(s);
        solve_unit_lower_triangular_in_place(
            l11,
            MatMut::from_column_major_slice_mut(yb, c, 1),
            Par::Seq,
        );
        if r > 0 {
            matmul(
                MatMut::from_column_major_slice_mut(&mut gather[..r], r, 1),
                Accum::Replace,
                l21,
                MatRef::from_column_major_slice(yb, c, 1),
                1.0,
                Par::Seq,
            );
        }
    }

    /// Backward step of supernode s: y_b ← U₁₁⁻¹ (y_b − U₁₂ y_R), with y_R read by `read(k)`.
    fn backward(
        &self,
        s: usize,
        y: &mut [f64],
        base: usize,
        gather: &mut [f64],
        read: impl Fn(&[f64], usize) -> f64,
    ) {
        let (b, e) = self.st.columns(s);
        let rows = self.st.rows(s);
        let (c, r) = (e - b, rows.len());
        if r > 0 {
            let t = &mut gather[..r];
            for (g, &k) in t.iter_mut().zip(rows) {
                *g = read(y, k as usize);
            }
            let u12 = MatRef::from_column_major_slice(
                &self.u[self.st.u_ptr[s]..self.st.u_ptr[s + 1]],
                c,
                r,
            );
            matmul(
                MatMut::from_column_major_slice_mut(&mut y[b - base..e - base], c, 1),
                Accum::Add,
                u12,
                MatRef::from_column_major_slice(t, r, 1),
                -1.0,
                Par::Seq,
            );
        }
        solve_upper_triangular_in_place(
            self.panel(s).0,
            MatMut::from_column_major_slice_mut(&mut y[b - base..e - base], c, 1),
            Par::Seq,
        );
    }
}

/// Runs `f(task, its state, its unknowns, their first index)` for every task (in parallel with
/// `parallel`), with `y` holding the unknowns from `base` on: task k's slice runs from its first
/// column to the next task's (the tasks' ranges are disjoint and sorted).
fn for_each_task<T: Send>(
    st: &Structure,
    tasks: &[Task],
    state: &mut [T],
    y: &mut [f64],
    base: usize,
    parallel: bool,
    f: &(impl Fn(&Task, &mut T, &mut [f64], usize) + Sync),
) {
    if let [task] = tasks {
        f(task, &mut state[0], y, base);
        return;
    }
    let mid = tasks.len() / 2;
    let cut = st.begin[tasks[mid].first] - base;
    let (yl, yr) = y.split_at_mut(cut);
    let (sl, sr) = state.split_at_mut(mid);
    let mut run_left = || for_each_task(st, &tasks[..mid], sl, yl, base, parallel, f);
    let mut run_right = || for_each_task(st, &tasks[mid..], sr, yr, base + cut, parallel, f);
    if parallel {
        rayon::join(run_left, run_right);
    } else {
        run_left();
        run_right();
    }
}

impl StaticPivotLu {
    /// Solves A x = b in place (`x` holds b on entry) with the last factorisation: y = P b;
    /// forward with Πₛ and L, the tasks' subtrees in parallel (each updating the unknowns of its
    /// slice directly and collecting its updates of the top unknowns beyond it, subtracted in
    /// task order), then the top supernodes; backward with U in the reverse order; x = Pᵀ y. The
    /// result does not depend on the thread count.
    pub fn solve_in_place(&mut self, x: &mut [f64]) {
        let st = &self.st;
        assert_eq!(x.len(), st.n, "right-hand side length");
        let f = FactorRef {
            st,
            l: &self.l,
            u: &self.u,
            pivots: &self.pivots,
        };
        let y = &mut self.y;
        for (yk, &i) in y.iter_mut().zip(&st.order) {
            *yk = x[i as usize];
        }
        let (top_columns, top_index) = (&self.top_columns, &self.top_index);
        let first = self.tasks.first().map_or(0, |t| st.begin[t.first]);
        let forward_task = |task: &Task, ts: &mut Workspace, yt: &mut [f64], base: usize| {
            ts.spill.fill(0.0);
            let end = base + yt.len();
            for s in task.first..=task.root {
                f.forward(s, yt, base, &mut ts.gather);
                for (&k, &v) in st.rows(s).iter().zip(&ts.gather) {
                    let k = k as usize;
                    if k < end {
                        yt[k - base] -= v;
                    } else {
                        ts.spill[top_index[k] as usize] += v;
                    }
                }
            }
        };
        if !self.tasks.is_empty() {
            let ys = &mut y[first..];
            for_each_task(
                st,
                &self.tasks,
                &mut self.task_workspaces,
                ys,
                first,
                self.parallel,
                &forward_task,
            );
            for ts in &self.task_workspaces {
                for (&k, &v) in top_columns.iter().zip(&ts.spill) {
                    y[k as usize] -= v;
                }
            }
        }
        let gather = &mut self.main.gather;
        for &s in &self.top_supernodes {
            let s = s as usize;
            f.forward(s, y, 0, gather);
            for (&k, &v) in st.rows(s).iter().zip(gather.iter()) {
                y[k as usize] -= v;
            }
        }
        for &s in self.top_supernodes.iter().rev() {
            f.backward(s as usize, y, 0, gather, |y, k| y[k]);
        }
        if !self.tasks.is_empty() {
            for (t, &k) in self.top_values.iter_mut().zip(top_columns) {
                *t = y[k as usize];
            }
            let top_values = &self.top_values;
            let backward_task = |task: &Task, ts: &mut Workspace, yt: &mut [f64], base: usize| {
                let end = base + yt.len();
                for s in (task.first..=task.root).rev() {
                    f.backward(s, yt, base, &mut ts.gather, |yt, k| {
                        if k < end {
                            yt[k - base]
                        } else {
                            top_values[top_index[k] as usize]
                        }
                    });
                }
            };
            let ys = &mut y[first..];
            for_each_task(
                st,
                &self.tasks,
                &mut self.task_workspaces,
                ys,
                first,
                self.parallel,
                &backward_task,
            );
        }
        for (yk, &i) in y.iter().zip(&st.order) {
            x[i as usize] = *yk;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random non-symmetric matrix on the symmetric pattern of a 2D 5-point grid (nx × ny),
    /// with every k-th diagonal zero (a saddle-like structure) and a dominant rest.
    fn grid_matrix(
        nx: usize,
        ny: usize,
        zero_every: usize,
        seed: u64,
    ) -> (Vec<u32>, Vec<u32>, Vec<f64>) {
        let n = nx * ny;
        let mut h = seed | 1;
        let mut rand = move || {
            h ^= h << 13;
            h ^= h >> 7;
            h ^= h << 17;
            (h >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut row_ptr, mut col_idx, mut values) = (vec![0u32], Vec::new(), Vec::new());
        for i in 0..n {
            let (x, y) = (i % nx, i / nx);
            let mut cols = vec![i];
            if x > 0 {
                cols.push(i - 1);
            }
            if x + 1 < nx {
                cols.push(i + 1);
            }
            if y > 0 {
                cols.push(i - nx);
            }
            if y + 1 < ny {
                cols.push(i + nx);
            }
            cols.sort_unstable();
            for j in cols {
                col_idx.push(j as u32);
                let v = if j == i {
                    if zero_every > 0 && i % zero_every == 3 {
                        0.0
                    } else {
                        4.0 + rand()
                    }
                } else {
                    -1.0 + 0.8 * rand()
                };
                values.push(v);
            }
            row_ptr.push(col_idx.len() as u32);
        }
        (row_ptr, col_idx, values)
    }

    fn max_error(x: &[f64], exact: &[f64]) -> f64 {
        x.iter()
            .zip(exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }

    fn mul(row_ptr: &[u32], col_idx: &[u32], values: &[f64], x: &[f64]) -> Vec<f64> {
        (0..row_ptr.len() - 1)
            .map(|i| {
                (row_ptr[i] as usize..row_ptr[i + 1] as usize)
                    .map(|p| values[p] * x[col_idx[p] as usize])
                    .sum()
            })
            .collect()
    }

    #[test]
    fn solves_non_symmetric_systems_on_a_symmetric_pattern() {
        // AMD, and the grid's own order for zero diagonals: each is then eliminated after its
        // left and lower neighbours, so that its pivot is not structurally zero.
        for (nx, ny, zero_every, amd) in [
            (1, 1, 0, true),
            (7, 5, 0, true),
            (40, 30, 0, true),
            (40, 30, 7, false),
        ] {
            let (row_ptr, col_idx, values) = grid_matrix(nx, ny, zero_every, 42 + nx as u64);
            let n = nx * ny;
            let x_exact: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
            let b = mul(&row_ptr, &col_idx, &values, &x_exact);
            let identity: Vec<u32> = (0..n as u32).collect();
            let order = (!amd).then_some((&identity[..], &identity[..]));
            let mut lu = StaticPivotLu::new(n, &row_ptr, &col_idx, order, true).unwrap();
            lu.factorize(&row_ptr, &col_idx, &values).unwrap();
            let mut x = b.clone();
            lu.solve_in_place(&mut x);
            let err = max_error(&x, &x_exact);
            // A well-conditioned matrix of size ≤ 1200: the backward error of LU is a modest
            // multiple of ε, the forward error ≲ κ ε.
            assert!(err < 1e-10, "{nx}×{ny}: max error {err:e}");
        }
    }

    /// Nested dissection of the nx × ny grid's nodes (its cells as elements).
    fn grid_nested_dissection(nx: usize, ny: usize) -> Vec<u32> {
        let points: Vec<[f64; 2]> = (0..nx * ny)
            .map(|i| [(i % nx) as f64, (i / nx) as f64])
            .collect();
        let mut cells = Vec::new();
        for y in 0..ny - 1 {
            for x in 0..nx - 1 {
                let i = y * nx + x;
                cells.extend([i, i + 1, i + nx, i + nx + 1]);
            }
        }
        let (order, _) = crate::fem::ordering::nested_dissection(&points, &cells, 4, 8);
        order.into_iter().map(|i| i as u32).collect()
    }

    // With a nested-dissection order the subtrees are factorised and solved in parallel; the
    // solution is bitwise the same as on one thread (the tasks do not depend on the thread
    // count, and every supernode is computed by the same operations whichever thread runs it).
    // The 170 × 170 grid's top separator (about 170 pivots, c³ ≥ PARALLEL_WORK) runs faer's
    // parallel dense kernels; its zero diagonals are delayed behind their neighbours. A second
    // factorisation with other values and two solves on it check the reuse of the storage.
    #[test]
    fn parallel_subtrees_give_the_one_thread_factor() {
        let (nx, ny) = (170, 170);
        let n = nx * ny;
        let (row_ptr, col_idx, values) = grid_matrix(nx, ny, 7, 5);
        let zero: Vec<bool> = (0..n).map(|i| i % 7 == 3).collect();
        let nd = grid_nested_dissection(nx, ny);
        let order = delay_zero_diagonals(&nd, &row_ptr, &col_idx, &zero);
        let position = inverse(&order);
        let x_exact: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let scaled: Vec<f64> = values.iter().map(|v| 2.0 * v).collect();
        let solve = || {
            let mut lu =
                StaticPivotLu::new(n, &row_ptr, &col_idx, Some((&order, &position)), true).unwrap();
            let mut solutions = Vec::new();
            for vals in [&scaled, &values] {
                lu.factorize(&row_ptr, &col_idx, vals).unwrap();
                for k in [1.0, -3.0] {
                    let xk: Vec<f64> = x_exact.iter().map(|v| k * v).collect();
                    let mut x = mul(&row_ptr, &col_idx, vals, &xk);
                    lu.solve_in_place(&mut x);
                    // A random diagonally weighted grid matrix with zero diagonals, of
                    // moderate condition: the bound of the test above with margin.
                    assert!(
                        max_error(&x, &xk) < 1e-9,
                        "max error {:e}",
                        max_error(&x, &xk)
                    );
                    solutions.push(x);
                }
            }
            let largest = lu.top_supernodes.iter().map(|&s| {
                let (c, r) = (
                    lu.st.begin[s as usize + 1] - lu.st.begin[s as usize],
                    lu.st.rows(s as usize).len(),
                );
                (c * r * r).max(c * c * c)
            });
            assert!(largest.max().unwrap() >= PARALLEL_WORK);
            (lu.tasks.len(), solutions)
        };
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let (tasks_1, x_1) = one.install(solve);
        let (tasks_2, x_2) = two.install(solve);
        assert_eq!(tasks_1, tasks_2);
        assert!(tasks_2 >= 2, "{tasks_2} tasks");
        assert_eq!(x_1, x_2);
    }

    // The empty matrix, a pattern of many disconnected blocks (a forest of more roots than
    // tasks: one task list), and a singular matrix (a zero block) reported as such.
    #[test]
    fn empty_disconnected_and_singular_matrices() {
        let mut lu = StaticPivotLu::new(0, &[0], &[], None, true).unwrap();
        lu.factorize(&[0], &[], &[]).unwrap();
        lu.solve_in_place(&mut []);
        // 40 blocks [[2, 1], [1, 3]] on the diagonal.
        let blocks = 40;
        let n = 2 * blocks;
        let (mut row_ptr, mut col_idx, mut values) = (vec![0u32], Vec::new(), Vec::new());
        for i in 0..n {
            let (a, b) = ((i - i % 2) as u32, (i - i % 2 + 1) as u32);
            col_idx.extend([a, b]);
            values.extend(if i % 2 == 0 { [2.0, 1.0] } else { [1.0, 3.0] });
            row_ptr.push(col_idx.len() as u32);
        }
        let mut lu = StaticPivotLu::new(n, &row_ptr, &col_idx, None, true).unwrap();
        assert!(lu.tasks.is_empty());
        lu.factorize(&row_ptr, &col_idx, &values).unwrap();
        let mut x = vec![1.0; n];
        lu.solve_in_place(&mut x);
        // [[2, 1], [1, 3]] (x, y) = (1, 1): x = 2/5, y = 1/5, exact to rounding.
        for (i, v) in x.iter().enumerate() {
            let want = if i % 2 == 0 { 0.4 } else { 0.2 };
            assert!((v - want).abs() < 1e-15, "{i}: {v}");
        }
        // Block 7 (rows 14 and 15, entries 28..32) set to zero.
        let mut singular = values.clone();
        singular[28..32].fill(0.0);
        assert!(matches!(
            lu.factorize(&row_ptr, &col_idx, &singular),
            Err(StaticPivotLuError::Singular { .. })
        ));
    }

    // A zero diagonal goes behind the last of its unflagged neighbours; flagged unknowns never
    // count as neighbours, and the others keep their order.
    #[test]
    fn zero_diagonals_are_delayed_behind_their_couplings() {
        // Path 0 – 1 – 2 – 3 – 4, unknowns 0 and 3 flagged.
        let row_ptr = [0u32, 2, 5, 8, 11, 13];
        let col_idx = [0u32, 1, 0, 1, 2, 1, 2, 3, 2, 3, 4, 3, 4];
        let zero = [true, false, false, true, false];
        let order = delay_zero_diagonals(&[0, 1, 2, 3, 4], &row_ptr, &col_idx, &zero);
        assert_eq!(order, [1, 0, 2, 4, 3]);
        let order = delay_zero_diagonals(&[4, 3, 2, 1, 0], &row_ptr, &col_idx, &zero);
        assert_eq!(order, [4, 2, 3, 1, 0]);
    }
}
