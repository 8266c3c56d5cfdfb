//! A slice cut into consecutive pieces of different lengths, as an indexed parallel iterator
//! that zips with `par_chunks_mut`: a grain chunk's wall-contact histories (or, for
//! polyhedra, its world vertices) are one piece of a table whose lengths vary from grain to
//! grain. Safe splitting (`split_at_mut` at the bounds), no allocation, and the pieces depend
//! only on the bounds, never on the thread count.

use rayon::iter::plumbing::{bridge, Consumer, Producer, ProducerCallback, UnindexedConsumer};
use rayon::prelude::*;

/// The pieces `slice[bounds[k] - bounds[0] .. bounds[k + 1] - bounds[0]]`, k = 0 ..
/// bounds.len() - 1. The bounds ascend from `bounds[0]` and span the slice exactly.
pub(crate) fn pieces_mut<'a, T: Send>(slice: &'a mut [T], bounds: &'a [u32]) -> Pieces<'a, T> {
    assert!(!bounds.is_empty(), "pieces need at least one bound");
    assert_eq!(
        (bounds[bounds.len() - 1] - bounds[0]) as usize,
        slice.len(),
        "the bounds span the slice"
    );
    Pieces { slice, bounds }
}

pub(crate) struct Pieces<'a, T> {
    slice: &'a mut [T],
    bounds: &'a [u32],
}

impl<'a, T: Send> ParallelIterator for Pieces<'a, T> {
    type Item = &'a mut [T];

    fn drive_unindexed<C: UnindexedConsumer<Self::Item>>(self, consumer: C) -> C::Result {
        bridge(self, consumer)
    }

    fn opt_len(&self) -> Option<usize> {
        Some(self.bounds.len() - 1)
    }
}

impl<T: Send> IndexedParallelIterator for Pieces<'_, T> {
    fn drive<C: Consumer<Self::Item>>(self, consumer: C) -> C::Result {
        bridge(self, consumer)
    }

    fn len(&self) -> usize {
        self.bounds.len() - 1
    }

    fn with_producer<CB: ProducerCallback<Self::Item>>(self, callback: CB) -> CB::Output {
        callback.callback(self)
    }
}

impl<'a, T: Send> Producer for Pieces<'a, T> {
    type Item = &'a mut [T];
    type IntoIter = PiecesIter<'a, T>;

    fn into_iter(self) -> Self::IntoIter {
        PiecesIter {
            slice: self.slice,
            bounds: self.bounds,
        }
    }

    fn split_at(self, index: usize) -> (Self, Self) {
        let (left, right) = self
            .slice
            .split_at_mut((self.bounds[index] - self.bounds[0]) as usize);
        (
            Pieces {
                slice: left,
                bounds: &self.bounds[..=index],
            },
            Pieces {
                slice: right,
                bounds: &self.bounds[index..],
            },
        )
    }
}

/// The sequential end of a split: the pieces one after the other, from either end.
pub(crate) struct PiecesIter<'a, T> {
    slice: &'a mut [T],
    bounds: &'a [u32],
}

impl<'a, T> Iterator for PiecesIter<'a, T> {
    type Item = &'a mut [T];

    fn next(&mut self) -> Option<Self::Item> {
        if self.bounds.len() < 2 {
            return None;
        }
        let n = (self.bounds[1] - self.bounds[0]) as usize;
        let (head, tail) = std::mem::take(&mut self.slice).split_at_mut(n);
        self.slice = tail;
        self.bounds = &self.bounds[1..];
        Some(head)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.bounds.len().saturating_sub(1);
        (n, Some(n))
    }
}

impl<T> DoubleEndedIterator for PiecesIter<'_, T> {
    fn next_back(&mut self) -> Option<Self::Item> {
        let m = self.bounds.len();
        if m < 2 {
            return None;
        }
        let n = (self.bounds[m - 1] - self.bounds[m - 2]) as usize;
        let slice = std::mem::take(&mut self.slice);
        let cut = slice.len() - n;
        let (head, tail) = slice.split_at_mut(cut);
        self.slice = head;
        self.bounds = &self.bounds[..m - 1];
        Some(tail)
    }
}

impl<T> ExactSizeIterator for PiecesIter<'_, T> {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pieces_are_the_bounded_ranges_in_order_whatever_the_split() {
        let bounds = [5u32, 5, 8, 9, 15, 15, 20];
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        for min_len in [1, 2, 6] {
            let mut v: Vec<u32> = (5..20).collect();
            let seen: Vec<(usize, Vec<u32>)> = pool.install(|| {
                pieces_mut(&mut v, &bounds)
                    .with_min_len(min_len)
                    .enumerate()
                    .map(|(k, p)| {
                        p.iter_mut().for_each(|x| *x += 100);
                        (k, p.to_vec())
                    })
                    .collect()
            });
            assert_eq!(seen.len(), 6);
            for (k, p) in &seen {
                let want: Vec<u32> = (bounds[*k]..bounds[k + 1]).map(|x| x + 100).collect();
                assert_eq!(p, &want, "piece {k}");
            }
            assert!(
                v.iter().zip(105..120).all(|(a, b)| *a == b),
                "each element once"
            );
        }
        // the sequential iterator from both ends
        let mut v: Vec<u32> = (5..20).collect();
        let mut it = Pieces {
            slice: &mut v,
            bounds: &bounds,
        }
        .into_iter();
        assert_eq!(it.len(), 6);
        assert_eq!(it.next_back().unwrap().to_vec(), vec![15, 16, 17, 18, 19]);
        assert_eq!(it.next().unwrap().len(), 0);
        assert_eq!(it.next().unwrap().to_vec(), vec![5, 6, 7]);
        assert_eq!(it.next_back().unwrap().len(), 0);
        assert_eq!(it.len(), 2);
    }
}
