//! Where a DTW's cells take their costs from: computed on the spot, or kept in a matrix per
//! query and target that later passes over overlapping windows read back.
//!
//! A `STRETCH` search runs one [`super::dtw_starts`] pass per group it opens, and the groups
//! it opens cluster: on the benchmark's slowest query (1 M frames, n = 240) 2,706 passes
//! covered only a tenth as many distinct target frames as their spans add up to, because a
//! near-copy opens every group around it. Each cell costs `width` subtractions and squares
//! (hundreds of columns); the DP around it a few comparisons. Kept cells are the same `f32`
//! sums [`cost`] returns, so a pass reads exactly what it would have computed.

use super::{View, cost};
use std::sync::Mutex;
use std::sync::atomic::AtomicUsize;
use std::sync::atomic::Ordering::Relaxed;

/// The cost of aligning query row `i` with frame `j` of the series a pass runs over.
pub trait Cells {
    /// `cost(q.row(i), x.row(j))`, however it is found.
    fn cost(&mut self, i: usize, j: usize) -> f64;

    /// The costs of row `i` against frames `lo..lo + out.len()`, into `out`.
    fn row(&mut self, i: usize, lo: usize, out: &mut [f64]) {
        for (k, c) in out.iter_mut().enumerate() {
            *c = self.cost(i, lo + k);
        }
    }
}

/// Costs computed on the spot.
#[derive(Debug, Clone, Copy)]
pub struct Direct<'a> {
    /// The query's rows.
    pub q: View<'a>,
    /// The series the pass runs over.
    pub x: View<'a>,
}

impl Cells for Direct<'_> {
    #[inline]
    fn cost(&mut self, i: usize, j: usize) -> f64 {
        cost(self.q.row(i), self.x.row(j))
    }
}

/// Frames per block of a [`CostMatrix`]: memory is taken a block at a time, where passes go.
const BLOCK: usize = 64;

/// Every cost of one query against one whole target, filled as passes ask for them, in
/// blocks of `BLOCK` (64) frames made on first touch: a pass over a few hundred frames of a
/// long take takes memory for those frames only.
#[derive(Debug, Clone)]
pub struct CostMatrix {
    n: usize,
    /// Per block of frames: `n * BLOCK` costs, row-major, negative until computed (a cost
    /// is a sum of squares).
    blocks: Vec<Option<Box<[f32]>>>,
}

impl CostMatrix {
    /// An empty matrix for a query of `n` rows and a target of `frames` frames.
    pub fn new(n: usize, frames: usize) -> CostMatrix {
        CostMatrix {
            n,
            blocks: vec![None; frames.div_ceil(BLOCK)],
        }
    }

    /// The bytes one block of a matrix of `n` rows holds.
    pub fn block_bytes(n: usize) -> usize {
        n.saturating_mul(BLOCK * std::mem::size_of::<f32>())
    }

    /// The bytes of the blocks made so far.
    pub fn bytes(&self) -> usize {
        self.blocks.iter().flatten().count() * CostMatrix::block_bytes(self.n)
    }

    /// The cells of a pass over `x`, the target's frames from `offset` on, reading and
    /// filling this matrix; each block made takes [`CostMatrix::block_bytes`] from
    /// `budget`, and where it has run out the costs are computed on the spot.
    pub fn cells<'a>(
        &'a mut self,
        q: View<'a>,
        x: View<'a>,
        offset: usize,
        budget: &'a AtomicUsize,
    ) -> Kept<'a> {
        debug_assert!(offset + x.frames() <= self.blocks.len() * BLOCK);
        Kept {
            matrix: self,
            q,
            x,
            offset,
            budget,
        }
    }

    /// Block `b`, made if the budget allows.
    fn block(&mut self, b: usize, budget: &AtomicUsize) -> Option<&mut [f32]> {
        kept_slot(&mut self.blocks[b], self.n * BLOCK, budget)
    }
}

/// The values kept in `slot`: on first use made as `len` values of -1 (none computed yet,
/// every kept value being a sum of squares or a gap), if `budget` still holds their bytes,
/// which it then loses; `None` once it does not. The one place the cost matrices and the
/// index plan's box gaps take memory from a search's shared budget.
pub fn kept_slot<'s, T: Copy + From<i8>>(
    slot: &'s mut Option<Box<[T]>>,
    len: usize,
    budget: &AtomicUsize,
) -> Option<&'s mut [T]> {
    if slot.is_none() {
        let bytes = len.saturating_mul(std::mem::size_of::<T>());
        budget
            .fetch_update(Relaxed, Relaxed, |left| left.checked_sub(bytes))
            .ok()?;
        *slot = Some(vec![T::from(-1); len].into_boxed_slice());
    }
    slot.as_deref_mut()
}

/// Costs read from, or computed into, a [`CostMatrix`].
#[derive(Debug)]
pub struct Kept<'a> {
    matrix: &'a mut CostMatrix,
    q: View<'a>,
    x: View<'a>,
    offset: usize,
    budget: &'a AtomicUsize,
}

impl Cells for Kept<'_> {
    #[inline]
    fn cost(&mut self, i: usize, j: usize) -> f64 {
        let frame = self.offset + j;
        let (q, x) = (self.q, self.x);
        let Some(block) = self.matrix.block(frame / BLOCK, self.budget) else {
            return cost(q.row(i), x.row(j));
        };
        let cell = &mut block[i * BLOCK + frame % BLOCK];
        if *cell >= 0.0 {
            return f64::from(*cell);
        }
        let c = cost(q.row(i), x.row(j));
        // `cost` sums in f32 and widens: narrowing back is exact.
        *cell = c as f32;
        c
    }

    fn row(&mut self, i: usize, lo: usize, out: &mut [f64]) {
        let (q, x) = (self.q, self.x);
        let mut k = 0;
        while k < out.len() {
            let frame = self.offset + lo + k;
            let (b, at) = (frame / BLOCK, frame % BLOCK);
            let run = (BLOCK - at).min(out.len() - k);
            let Some(block) = self.matrix.block(b, self.budget) else {
                for (d, c) in out[k..k + run].iter_mut().enumerate() {
                    *c = cost(q.row(i), x.row(lo + k + d));
                }
                k += run;
                continue;
            };
            let kept = &mut block[i * BLOCK + at..][..run];
            for (d, (cell, c)) in kept.iter_mut().zip(&mut out[k..k + run]).enumerate() {
                if *cell < 0.0 {
                    *cell = cost(q.row(i), x.row(lo + k + d)) as f32;
                }
                *c = f64::from(*cell);
            }
            k += run;
        }
    }
}

/// A pass's cells: kept in a matrix where there is one, else computed on the spot.
#[derive(Debug)]
pub enum Costs<'a> {
    /// Read from and filled into a matrix.
    Kept(Kept<'a>),
    /// Computed on the spot.
    Direct(Direct<'a>),
}

impl<'a> Costs<'a> {
    /// The cells of query `q` against `x`, the target's frames from `offset` on, in
    /// `matrix` (the target's) if given, its blocks made while `budget` lasts.
    pub fn new(
        matrix: Option<&'a mut CostMatrix>,
        q: View<'a>,
        x: View<'a>,
        offset: usize,
        budget: &'a AtomicUsize,
    ) -> Self {
        match matrix {
            Some(m) => Costs::Kept(m.cells(q, x, offset, budget)),
            None => Costs::Direct(Direct { q, x }),
        }
    }
}

impl Cells for Costs<'_> {
    #[inline]
    fn cost(&mut self, i: usize, j: usize) -> f64 {
        match self {
            Costs::Kept(k) => k.cost(i, j),
            Costs::Direct(d) => d.cost(i, j),
        }
    }

    fn row(&mut self, i: usize, lo: usize, out: &mut [f64]) {
        match self {
            Costs::Kept(k) => k.row(i, lo, out),
            Costs::Direct(d) => d.row(i, lo, out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::distance::Series;

    #[test]
    fn kept_costs_are_the_costs_bit_for_bit_and_blocks_come_out_of_the_budget() {
        let row = |s: usize| (0..5).map(move |c| ((s * 7 + c * 3) % 11) as f32 * 0.37 - 1.3);
        let q = Series::new(5, (0..4).flat_map(row).collect());
        let x = Series::new(5, (0..200).flat_map(row).collect());
        let one = CostMatrix::block_bytes(4);
        // Room for two blocks: the third block touched is computed on the spot.
        let budget = AtomicUsize::new(2 * one + 1);
        let mut m = CostMatrix::new(4, 200);
        for pass in 0..2 {
            let mut kept = m.cells(q.view(), x.window(60, 140), 60, &budget);
            for (i, j) in [(0, 0), (3, 13), (2, 5), (0, 0), (1, 130), (2, 70)] {
                let direct = cost(q.row(i), x.row(60 + j));
                assert_eq!(kept.cost(i, j).to_bits(), direct.to_bits(), "pass {pass}");
            }
        }
        assert_eq!(
            m.bytes(),
            2 * one,
            "frames 60-63 and 64-127; 190 found no room"
        );
        assert_eq!(budget.load(Relaxed), 1);
        let kept: usize = m
            .blocks
            .iter()
            .flatten()
            .map(|b| b.iter().filter(|&&c| c >= 0.0).count())
            .sum();
        assert_eq!(
            kept, 3,
            "(0, 60), (3, 73) and (2, 65); not (1, 190) nor (2, 130)"
        );
    }

    #[test]
    fn a_row_read_across_blocks_is_the_costs_whether_kept_or_not() {
        let row = |s: usize| (0..9).map(move |c| ((s * 5 + c * 7) % 13) as f32 * 0.21 - 1.1);
        let q = Series::new(9, (0..3).flat_map(row).collect());
        let x = Series::new(9, (0..300).flat_map(row).collect());
        // One block of room: the first touched (frames 0-63) is kept, the rest computed on
        // the spot.
        let budget = AtomicUsize::new(CostMatrix::block_bytes(3));
        let mut m = CostMatrix::new(3, 300);
        for (i, lo, len) in [(1, 10, 150), (1, 10, 150), (2, 0, 200), (0, 120, 9)] {
            let mut out = vec![f64::NAN; len];
            m.cells(q.view(), x.window(40, 260), 40, &budget)
                .row(i, lo, &mut out);
            let mut direct = vec![f64::NAN; len];
            Direct {
                q: q.view(),
                x: x.window(40, 260),
            }
            .row(i, lo, &mut direct);
            let bits = |v: &[f64]| v.iter().map(|c| c.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&out), bits(&direct), "row {i} from {lo}");
        }
        assert_eq!(m.bytes(), CostMatrix::block_bytes(3));
    }
}

/// One cost matrix per target of a search, each made on first use, their blocks within one
/// budget: what the DTWs of overlapping windows of a target share when nothing else keeps
/// their costs (a negative area clause's distances, whose columns are not the query's).
#[derive(Debug)]
pub struct KeptCosts {
    matrices: Vec<Mutex<Option<CostMatrix>>>,
    budget: AtomicUsize,
}

impl KeptCosts {
    /// No matrices yet for `targets` targets, whose blocks may take `bytes` in all.
    pub fn new(targets: usize, bytes: usize) -> KeptCosts {
        KeptCosts {
            matrices: (0..targets).map(|_| Mutex::new(None)).collect(),
            budget: AtomicUsize::new(bytes),
        }
    }

    /// `f` of the cells of query `q` against `x`, target `t`'s frames from `offset` (of
    /// `frames` in all), kept in that target's matrix; computed on the spot where another
    /// thread holds it, the budget is spent, or `t` is past the targets.
    pub fn with_cells<R>(
        &self,
        t: usize,
        frames: usize,
        q: View<'_>,
        x: View<'_>,
        offset: usize,
        f: impl FnOnce(&mut Costs<'_>) -> R,
    ) -> R {
        let mut guard = self.matrices.get(t).and_then(|m| m.try_lock().ok());
        let matrix = guard
            .as_deref_mut()
            .map(|m| m.get_or_insert_with(|| CostMatrix::new(q.frames(), frames)));
        let mut cells = Costs::new(matrix, q, x, offset, &self.budget);
        f(&mut cells)
    }
}
