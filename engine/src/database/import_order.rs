//! The order an import writes its motions in, so that a new family's projection is fitted
//! on a sample of the whole import (docs/design.md 9.10).
//!
//! A family's projection (the R-tree keys' directions, [`crate::matching::projection`]) is
//! fitted on the motions of the batch that creates it, and serves every later motion of the
//! family. A library's files come sorted by name, and names group takes: the first batch of
//! CMU's files is a few takes of one subject, repeated, and directions fitted on those fit
//! the rest badly (on the 1 M-frame benchmark workload imported in name order, the tree
//! reached 29.4% of the superblocks where a spread first batch reaches 13.8%). So an import
//! writes first a batch spread evenly over its input, then the rest in their order. The
//! order is invisible otherwise: names, not positions, identify motions, and an import is
//! all or nothing.

/// The positions `0..n` with `first` of them, spread evenly over `0..n`, ahead of the rest
/// (each part in increasing order). With `first >= n` the order is unchanged.
///
/// ```
/// use mocapdb::database::import_order::spread_order;
/// assert_eq!(spread_order(10, 3), [0, 3, 6, 1, 2, 4, 5, 7, 8, 9]);
/// assert_eq!(spread_order(3, 5), [0, 1, 2]);
/// ```
pub fn spread_order(n: usize, first: usize) -> Vec<usize> {
    if first == 0 || first >= n {
        return (0..n).collect();
    }
    // `i * n / first` is strictly increasing in `i` because `n > first`: no position twice.
    let mut taken = vec![false; n];
    let mut out = Vec::with_capacity(n);
    for i in 0..first {
        let p = i * n / first;
        taken[p] = true;
        out.push(p);
    }
    out.extend((0..n).filter(|&p| !taken[p]));
    out
}

/// `items` reordered for an import in batches of about `batch` units (bytes, frames or
/// motions, as `size` measures an item): a first batch spread over all of them (about a
/// batch's share of the items), then the rest in their order.
///
/// ```
/// use mocapdb::database::import_order::for_import;
/// // Twelve files of 10 bytes in batches of 40 bytes: three batches, four files first.
/// let files: Vec<u32> = (0..12).collect();
/// let ordered = for_import(files, |_| 10, 40);
/// assert_eq!(ordered, [0, 3, 6, 9, 1, 2, 4, 5, 7, 8, 10, 11]);
/// ```
pub fn for_import<T>(items: Vec<T>, size: impl Fn(&T) -> u64, batch: u64) -> Vec<T> {
    let total: u64 = items.iter().map(&size).sum();
    let batches = usize::try_from(total.div_ceil(batch.max(1)))
        .unwrap_or(usize::MAX)
        .max(1);
    let order = spread_order(items.len(), items.len().div_ceil(batches));
    let mut slots: Vec<Option<T>> = items.into_iter().map(Some).collect();
    order
        .into_iter()
        .filter_map(|p| slots.get_mut(p).and_then(Option::take))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Every position once, the first part spread (no two of its picks closer than
        /// `n / first` rounded down), each part increasing.
        #[test]
        fn spread_order_is_a_permutation(n in 0usize..500, first in 0usize..600) {
            let order = spread_order(n, first);
            let mut sorted = order.clone();
            sorted.sort_unstable();
            prop_assert_eq!(sorted, (0..n).collect::<Vec<_>>());
            let head = if first == 0 || first >= n { n } else { first };
            prop_assert!(order[..head].windows(2).all(|w| w[0] < w[1]));
            prop_assert!(order[head..].windows(2).all(|w| w[0] < w[1]));
            if first > 0 && first < n {
                prop_assert!(order[..head].windows(2).all(|w| w[1] - w[0] >= n / first));
            }
        }
    }

    #[test]
    fn one_batch_keeps_the_order() {
        let items: Vec<u32> = (0..7).collect();
        assert_eq!(for_import(items.clone(), |_| 1, 100), items);
        assert_eq!(for_import(Vec::<u32>::new(), |_| 1, 100), Vec::<u32>::new());
    }

    #[test]
    fn sorted_takes_lead_with_every_take() {
        // 5 takes of 20 copies each, sorted by take as a directory listing is; batches of
        // 10 copies: the first batch holds copies of all five takes.
        let files: Vec<(usize, usize)> =
            (0..5).flat_map(|t| (0..20).map(move |c| (t, c))).collect();
        let ordered = for_import(files, |_| 1, 10);
        let mut takes: Vec<usize> = ordered[..10].iter().map(|f| f.0).collect();
        takes.dedup();
        assert_eq!(takes, [0, 1, 2, 3, 4]);
    }
}
