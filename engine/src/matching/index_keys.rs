//! The R-tree keys of superblocks, and the query's lower bound on a key (docs/design.md 9.10).
//!
//! A superblock `h` of a motion holds the windows starting in segments `[8h, 8h + 8)`. The
//! `b`-th block of `m` frames of any such window lies in segments `[8h + b, 8h + b + 8]`
//! (section 9.8). Its key is a box in `1 + 3 D` dimensions, `D` the family's projected
//! dimensions ([`super::projection`]):
//!
//! ```text
//! dim 0                  the family id (lo = hi): keys of other families never mix with a query's
//! dims 1 .. 1+D          block 0: the projected frames of segments [8h,     8h + 8]
//! dims 1+D .. 1+2D       block 1: the projected frames of segments [8h + 1, 8h + 9]
//! dims 1+2D .. 1+3D      tail:    the projected frames of segments [8h + 2, 8h + 8 + TAIL_BLOCK]
//! ```
//!
//! so blocks 0 and 1 of every window below face a box of their own frames, and blocks 2 to
//! [`TAIL_BLOCK`] face the tail box, which holds all of theirs. For a query block `b` with
//! envelope hull `E_b` (the LB_Keogh envelope, unweighted, hulled over the block's frames)
//! and its projection `P E_b` (per direction, the interval of `p . e` over the box), every
//! window below a key with box `K` has
//!
//! ```text
//! DTW^2 >= LB_Keogh^2 >= sum_b count_b sum_k wmin_k gap(K_bk, (P E_b)_k)^2
//! ```
//!
//! (section 9.10 gives the argument): a true lower bound, and so is the same sum against a
//! branch's box, which holds every key below it. Blocks past `TAIL_BLOCK` are left out (the
//! bound stays valid, only looser).

use super::projection::Projection;
use crate::matching::segment::SUPER_SEGMENTS;

/// Blocks with a box of their own in a key.
pub const KEY_BLOCKS: usize = 2;
/// The last block the tail box covers.
pub const TAIL_BLOCK: usize = 8;

/// Dimensions of the keys of a family with `d` projected dimensions.
pub fn key_dims(d: usize) -> usize {
    1 + (KEY_BLOCKS + 1) * d
}

/// Superblocks of a motion of `frames` frames with segments of `m` frames.
pub fn superblocks(frames: usize, m: usize) -> usize {
    frames.div_ceil(m.max(1)).div_ceil(SUPER_SEGMENTS)
}

/// `v` rounded down to an `f32` (so a box of rounded values still holds `v`).
fn down(v: f64) -> f32 {
    let f = v as f32;
    if f64::from(f) > v { f.next_down() } else { f }
}

/// `v` rounded up to an `f32`.
fn up(v: f64) -> f32 {
    let f = v as f32;
    if f64::from(f) < v { f.next_up() } else { f }
}

/// Every superblock's key (interleaved `lo, hi` per dimension, the R-tree's layout), one
/// after another, for a motion whose frames `projected` (frame-major, `d` values each) are
/// in family `family`.
pub fn superblock_keys(family: u32, projected: &[f64], d: usize, m: usize) -> Vec<f32> {
    let frames = projected.len().checked_div(d).unwrap_or(0);
    let m = m.max(1);
    let segments = frames.div_ceil(m);
    let dims = key_dims(d);
    let mut out = Vec::with_capacity(superblocks(frames, m) * dims * 2);
    let hull = |first_seg: usize, last_seg: usize, out: &mut Vec<f32>| {
        let (a, b) = (
            (first_seg.min(segments - 1)) * m,
            ((last_seg.min(segments - 1) + 1) * m).min(frames),
        );
        for k in 0..d {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for t in a..b {
                let v = projected[t * d + k];
                lo = lo.min(v);
                hi = hi.max(v);
            }
            out.push(down(lo));
            out.push(up(hi));
        }
    };
    for h in 0..superblocks(frames, m) {
        let first = h * SUPER_SEGMENTS;
        out.push(family as f32);
        out.push(family as f32);
        hull(first, first + SUPER_SEGMENTS, &mut out);
        hull(first + 1, first + 1 + SUPER_SEGMENTS, &mut out);
        hull(
            first + KEY_BLOCKS,
            first + SUPER_SEGMENTS + TAIL_BLOCK,
            &mut out,
        );
    }
    out
}

/// What a query knows of one family for bounding its keys: the projected envelope of each
/// bounded block and each direction's least weight.
#[derive(Debug, Clone)]
pub struct FamilyQuery {
    /// The family.
    pub family: u32,
    /// Projected dimensions `D`.
    dims: usize,
    /// Frames per bounded block.
    count: Vec<f64>,
    /// Per bounded block `b` and direction `k`: the projected envelope `[lo, hi]`.
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// Per direction: the least query weight over its columns.
    wmin: Vec<f64>,
}

impl FamilyQuery {
    /// The family's bound data for a query: `q` its unweighted rows over the family's
    /// columns (frame-major, `width` values per frame, NaN where the query lacks a column),
    /// `blocks[b]` the rows `lo..=hi` of the query whose values window block `b`'s envelope
    /// can hold (a superset is fine: the bound only loosens) and the block's frame count,
    /// `weights` the query's weight of each family column (0 where not weighted). Blocks
    /// past [`TAIL_BLOCK`] are ignored.
    pub fn new(
        family: u32,
        projection: &Projection,
        q: &[f32],
        width: usize,
        blocks: &[(usize, usize, f64)],
        weights: &[f32],
    ) -> FamilyQuery {
        let d = projection.dims();
        let blocks = &blocks[..blocks.len().min(TAIL_BLOCK + 1)];
        let mut out = FamilyQuery {
            family,
            dims: d,
            count: blocks.iter().map(|b| b.2).collect(),
            lo: Vec::with_capacity(blocks.len() * d),
            hi: Vec::with_capacity(blocks.len() * d),
            wmin: Vec::with_capacity(d),
        };
        for dir in &projection.directions {
            let w = dir
                .columns
                .iter()
                .map(|&c| weights.get(c as usize).map_or(0.0, |&w| f64::from(w)))
                .fold(f64::INFINITY, f64::min);
            out.wmin.push(if w.is_finite() { w.max(0.0) } else { 0.0 });
        }
        let frames = q.len().checked_div(width).unwrap_or(0);
        for &(first, last, _) in blocks {
            let rows = first..(last + 1).min(frames);
            for (k, dir) in projection.directions.iter().enumerate() {
                let (mut lo, mut hi) = (0.0f64, 0.0f64);
                for (&c, &p) in dir.columns.iter().zip(&dir.coefficients) {
                    let c = c as usize;
                    let (mut cl, mut ch) = (f64::INFINITY, f64::NEG_INFINITY);
                    for t in rows.clone() {
                        let v = f64::from(q.get(t * width + c).copied().unwrap_or(f32::NAN));
                        cl = cl.min(v);
                        ch = ch.max(v);
                    }
                    if !(cl.is_finite() && ch.is_finite()) || c >= width {
                        // A column the query cannot bound (absent, or no row): the direction
                        // says nothing.
                        out.wmin[k] = 0.0;
                        continue;
                    }
                    let (x, y) = (p * cl, p * ch);
                    lo += x.min(y);
                    hi += x.max(y);
                }
                out.lo.push(lo);
                out.hi.push(hi);
            }
        }
        out
    }

    /// True if no direction carries weight: such a family's keys bound nothing.
    pub fn is_blind(&self) -> bool {
        self.wmin.iter().all(|&w| w == 0.0) || self.count.is_empty()
    }

    /// The squared lower bound of every window below a key (or branch) box `b` (interleaved
    /// `lo, hi`, [`key_dims`] dimensions), in the query's weighted squared distance units.
    pub fn bound_sq(&self, b: &[f32]) -> f64 {
        let d = self.dims;
        let gap = |slot: usize, k: usize, block: usize| {
            let i = 2 * (1 + slot * d + k);
            let (kl, kh) = (f64::from(b[i]), f64::from(b[i + 1]));
            let (ql, qh) = (self.lo[block * d + k], self.hi[block * d + k]);
            (ql - kh).max(kl - qh).max(0.0)
        };
        let mut sum = 0.0;
        for (block, &count) in self.count.iter().enumerate() {
            let slot = block.min(KEY_BLOCKS);
            let mut s = 0.0;
            for k in 0..d {
                let w = self.wmin[k];
                if w > 0.0 {
                    let g = gap(slot, k, block);
                    s += w * g * g;
                }
            }
            sum += count * s;
        }
        sum
    }
}

/// The bound of a key or branch box for a query over several families: each family whose id
/// lies in the box's family range contributes its own bound, and the box's bound is the
/// least of them (every key below is of one of them); `None` if none is in range (nothing
/// below can match). Squared distance units.
pub fn bound_sq(families: &[FamilyQuery], b: &[f32]) -> Option<f64> {
    let (flo, fhi) = (b[0], b[1]);
    families
        .iter()
        .filter(|f| (f.family as f32) >= flo && (f.family as f32) <= fhi)
        .map(|f| f.bound_sq(b))
        .reduce(f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::projection::Direction;

    #[test]
    fn keys_hold_every_frame_their_blocks_reach() {
        let p = Projection {
            directions: vec![
                Direction {
                    group: 0,
                    columns: vec![0, 1],
                    coefficients: vec![0.6, 0.8],
                },
                Direction {
                    group: 1,
                    columns: vec![2],
                    coefficients: vec![1.0],
                },
            ],
        };
        let frames = 700;
        let values: Vec<f32> = (0..3 * frames)
            .map(|i| ((i * 7919) % 1000) as f32 * 0.01)
            .collect();
        let proj = p.project(&values, frames);
        let m = 16;
        let keys = superblock_keys(3, &proj, 2, m);
        let dims = key_dims(2);
        assert_eq!(keys.len(), superblocks(frames, m) * dims * 2);
        for (h, key) in keys.chunks(dims * 2).enumerate() {
            assert_eq!((key[0], key[1]), (3.0, 3.0));
            for s in h * 128..((h + 1) * 128).min(frames) {
                for b in 0..=TAIL_BLOCK {
                    let slot = b.min(KEY_BLOCKS);
                    for t in (s + b * m..s + (b + 1) * m).filter(|&t| t < frames) {
                        for k in 0..2 {
                            let v = proj[t * 2 + k];
                            let (lo, hi) =
                                (key[2 * (1 + slot * 2 + k)], key[2 * (1 + slot * 2 + k) + 1]);
                            assert!(
                                f64::from(lo) <= v && v <= f64::from(hi),
                                "h {h} s {s} b {b}"
                            );
                        }
                    }
                }
            }
        }
    }
}
