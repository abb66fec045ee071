//! The sparsity pattern of the normal equations and its symbolic factorisation.
use crate::graph::{loop_closures, PoseGraph};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymbolicCholesky, SymmetricOrdering};
use faer::sparse::{SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Par, Side};

/// Position of one 3×3 block of `H` in the value array.
#[derive(Debug, Clone, Copy)]
pub(super) enum Slot {
    /// The block involves the fixed pose: dropped.
    None,
    /// Diagonal block of variable `v`.
    Diag(usize),
    /// Off-diagonal block stored at column block `c`, `pos`-th neighbour; `transposed` when the edge's
    /// `from` variable is the column (the stored block is `H_ijᵀ`).
    Off { c: usize, pos: usize, transposed: bool },
}

/// The sparsity pattern of `H` for one graph shape, with its symbolic Cholesky factorisation.
pub(super) struct Pattern {
    pub(super) n_poses: usize,
    pub(super) fixed: usize,
    pub(super) endpoints: Vec<(usize, usize)>,
    /// Variable block of each pose (`usize::MAX` for the fixed one).
    pub(super) var: Vec<usize>,
    pub(super) col_ptr: Vec<usize>,
    /// The upper triangle of `H` (`col_ptr` again and the row indices), checked once.
    pub(super) structure: SymbolicSparseColMat<usize>,
    /// Neighbour count (blocks above the diagonal) of each column block.
    pub(super) n_above: Vec<usize>,
    /// Per edge: `(ii, jj, ij)` slots.
    pub(super) slots: Vec<(Slot, Slot, Slot)>,
    /// Per edge measured through a revisit's offset vertex `o` ([`Offset`](crate::graph::Offset)): the
    /// `(oo, io, jo)` slots (`i` = `from`, `j` = `to`); `None` for the others.
    pub(super) offset_slots: Vec<Option<[Slot; 3]>>,
    /// Per edge: its offset vertex, if any.
    pub(super) offset_vertices: Vec<Option<usize>>,
    /// Per edge: a loop closure ([`PoseGraph::loop_closures`]), guarded by DCS.
    pub(super) closure: Vec<bool>,
    /// Elimination order of the variable blocks (`order[k]` is eliminated `k`-th).
    pub(super) order: Vec<usize>,
    pub(super) symbolic: SymbolicCholesky<usize>,
    pub(super) mem: MemBuffer,
}

impl std::fmt::Debug for Pattern {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pattern")
            .field("n_poses", &self.n_poses)
            .field("n_edges", &self.endpoints.len())
            .field("nnz_upper", &self.structure.row_idx().len())
            .field("nnz_factor", &self.symbolic.len_val())
            .finish_non_exhaustive()
    }
}

impl Pattern {
    pub(super) fn matches(&self, graph: &PoseGraph) -> bool {
        self.n_poses == graph.poses.len()
            && self.fixed == graph.fixed
            && self.endpoints.len() == graph.edges.len()
            && self.endpoints.iter().zip(&graph.edges).all(|(&(a, b), e)| a == e.from && b == e.to)
            && self.offsets_match(graph)
    }

    /// Whether every edge of `graph` goes through the offset vertex its slots were made for.
    pub(super) fn offsets_match(&self, graph: &PoseGraph) -> bool {
        self.offset_slots.len() <= graph.edges.len()
            && self.offset_slots.iter().zip(&graph.edges).all(|(s, e)| s.is_some() == e.offset.is_some())
            && self.offset_vertices.iter().zip(&graph.edges).all(|(v, e)| *v == e.offset.map(|o| o.vertex))
    }

    /// The pattern of `graph`, ordered by AMD, or by `reuse` (a previous pattern's [`order`](Self::order),
    /// which must be a permutation of `0..reuse.len()` with `reuse.len()` ≤ the variable count). The
    /// variables are numbered in elimination order, so `H` is assembled already permuted and faer's
    /// factorisation and solves (identity ordering) permute nothing per iteration.
    pub(super) fn build(graph: &PoseGraph, reuse: Option<&[usize]>) -> Option<Pattern> {
        let n_poses = graph.poses.len();
        let (mut var, nv) = variables(graph);
        if nv == 0 {
            return None;
        }
        // AMD on the graph of 3×3 blocks (9× fewer entries than the scalar pattern, and a pose's three
        // columns stay together); or the caller's ordering of the first variables, the new ones appended
        // (eliminated last)
        let fwd: Vec<usize> = match reuse {
            Some(old) if old.len() <= nv => old.iter().copied().chain(old.len()..nv).collect(),
            _ => amd_order(&blocks_above(graph, &var, nv))?,
        };
        let mut position = vec![usize::MAX; nv];
        for (k, &v) in fwd.iter().enumerate() {
            position[v] = k;
        }
        if position.contains(&usize::MAX) {
            return None;
        }
        for v in var.iter_mut().filter(|v| **v != usize::MAX) {
            *v = position[*v];
        }
        let above = blocks_above(graph, &var, nv);
        let (col_ptr, row_idx) = upper_triangle(&above);
        let n = col_ptr.len() - 1;
        let slots = graph.edges.iter().map(|e| edge_slots(var[e.from], var[e.to], &above)).collect();
        let offset_slots = graph
            .edges
            .iter()
            .map(|e| {
                e.offset.map(|o| {
                    let (_, soo, sio) = edge_slots(var[e.from], var[o.vertex], &above);
                    let (_, _, sjo) = edge_slots(var[e.to], var[o.vertex], &above);
                    [soo, sio, sjo]
                })
            })
            .collect();
        let structure = SymbolicSparseColMat::new_checked(n, n, col_ptr.clone(), None, row_idx);
        let symbolic = factorize_symbolic_cholesky(
            structure.as_ref(),
            Side::Upper,
            SymmetricOrdering::Identity,
            Default::default(),
        )
        .ok()?;
        let req = StackReq::any_of(&[
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
            symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
        ]);
        let mem = MemBuffer::try_new(req).ok()?;
        Some(Pattern {
            n_poses,
            fixed: graph.fixed,
            endpoints: graph.edges.iter().map(|e| (e.from, e.to)).collect(),
            var,
            col_ptr,
            structure,
            n_above: above.iter().map(Vec::len).collect(),
            slots,
            offset_slots,
            offset_vertices: graph.edges.iter().map(|e| e.offset.map(|o| o.vertex)).collect(),
            closure: loop_closures(n_poses, &graph.edges),
            order: fwd,
            symbolic,
            mem,
        })
    }

    /// Index of entry `(a, b)` of the diagonal block of `v` (upper triangle, `a ≤ b`).
    pub(super) fn diag_index(&self, v: usize, a: usize, b: usize) -> usize {
        self.col_ptr[3 * v + b] + 3 * self.n_above[v] + a
    }

    pub(super) fn add_block(&self, values: &mut [f64], slot: Slot, m: &[[f64; 3]; 3]) {
        match slot {
            Slot::None => {}
            Slot::Diag(v) => {
                for (a, row) in m.iter().enumerate() {
                    for (b, &x) in row.iter().enumerate().skip(a) {
                        values[self.diag_index(v, a, b)] += x;
                    }
                }
            }
            Slot::Off { c, pos, transposed } => {
                #[allow(clippy::needless_range_loop)] // b indexes both the column and m's second axis
                for b in 0..3 {
                    let base = self.col_ptr[3 * c + b] + 3 * pos;
                    for a in 0..3 {
                        values[base + a] += if transposed { m[b][a] } else { m[a][b] };
                    }
                }
            }
        }
    }
}

/// The variable block of each pose (`usize::MAX` for the fixed one), numbered in pose order, and their
/// count.
fn variables(graph: &PoseGraph) -> (Vec<usize>, usize) {
    let mut var = vec![usize::MAX; graph.poses.len()];
    let mut nv = 0;
    for (k, v) in var.iter_mut().enumerate() {
        if k != graph.fixed {
            *v = nv;
            nv += 1;
        }
    }
    (var, nv)
}

/// Per variable block `c`: the blocks `r < c` an edge joins it to (the upper triangle's block rows),
/// sorted, without repeats.
fn blocks_above(graph: &PoseGraph, var: &[usize], nv: usize) -> Vec<Vec<usize>> {
    let mut above: Vec<Vec<usize>> = vec![Vec::new(); nv];
    for e in &graph.edges {
        let mut pair = |a: usize, b: usize| {
            if a != usize::MAX && b != usize::MAX && a != b {
                above[a.max(b)].push(a.min(b));
            }
        };
        pair(var[e.from], var[e.to]);
        if let Some(o) = e.offset {
            pair(var[e.from], var[o.vertex]);
            pair(var[e.to], var[o.vertex]);
        }
    }
    for list in &mut above {
        list.sort_unstable();
        list.dedup();
    }
    above
}

/// The AMD elimination order of the block graph `above` (`fwd[k]` is eliminated `k`-th).
fn amd_order(above: &[Vec<usize>]) -> Option<Vec<usize>> {
    let nv = above.len();
    let mut block_ptr = Vec::with_capacity(nv + 1);
    let mut block_idx = Vec::new();
    block_ptr.push(0);
    for (c, list) in above.iter().enumerate() {
        block_idx.extend_from_slice(list);
        block_idx.push(c);
        block_ptr.push(block_idx.len());
    }
    let (mut fwd, mut inv) = (vec![0usize; nv], vec![0usize; nv]);
    let blocks = SymbolicSparseColMatRef::new_checked(nv, nv, &block_ptr, None, &block_idx);
    let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(nv, block_idx.len())).ok()?;
    amd::order(&mut fwd, &mut inv, blocks, amd::Control::default(), MemStack::new(&mut mem)).ok()?;
    Some(fwd)
}

/// The scalar upper triangle of `H` (column pointers, row indices) from its blocks: each column of block
/// `c` holds the three rows of every block above, then the diagonal block's rows up to the diagonal.
fn upper_triangle(above: &[Vec<usize>]) -> (Vec<usize>, Vec<usize>) {
    let mut col_ptr = Vec::with_capacity(3 * above.len() + 1);
    let mut row_idx = Vec::new();
    col_ptr.push(0);
    for (c, list) in above.iter().enumerate() {
        for b in 0..3 {
            for &r in list {
                row_idx.extend([3 * r, 3 * r + 1, 3 * r + 2]);
            }
            row_idx.extend((0..=b).map(|a| 3 * c + a));
            col_ptr.push(row_idx.len());
        }
    }
    (col_ptr, row_idx)
}

/// The `(ii, jj, ij)` slots of an edge between variable blocks `a` and `b`.
fn edge_slots(a: usize, b: usize, above: &[Vec<usize>]) -> (Slot, Slot, Slot) {
    let diag = |v: usize| if v == usize::MAX { Slot::None } else { Slot::Diag(v) };
    if a == b {
        return (diag(a), Slot::None, Slot::None);
    }
    let off = if a == usize::MAX || b == usize::MAX {
        Slot::None
    } else {
        let (r, c) = (a.min(b), a.max(b));
        let pos = above[c].binary_search(&r).unwrap_or(0);
        Slot::Off { c, pos, transposed: a > b }
    };
    (diag(a), diag(b), off)
}
