//! The counting sort that the cell binning and every transposed index rest on.
//!
//! Given a key below `buckets` for each of `keys.len()` items, it lists the items bucket by bucket, each bucket
//! in increasing item index, with the offsets of the buckets. The result is defined without reference to how the
//! work is split, so the parallel form (parts of the items counted and scattered by different threads) gives the
//! same bits as the serial one on any number of threads.

use rayon::prelude::*;

/// Below this many items per part a split costs more (each part counts into its own `buckets` counters) than it
/// saves.
const MIN_PART: usize = 16_384;

/// Fills `start` (length `buckets + 1`) with the bucket offsets and `order` (length `keys.len()`) with the items
/// of each bucket in increasing index: bucket b's items are `order[start[b]..start[b + 1]]`.
///
/// Panics if a key is not below `buckets`.
pub(crate) fn counting_sort(
    keys: &[u32],
    buckets: usize,
    start: &mut Vec<u32>,
    order: &mut Vec<u32>,
) {
    let items = keys.len();
    assert!(items <= u32::MAX as usize, "item indices fit in u32");
    let parts = rayon::current_num_threads().min(items / MIN_PART).max(1);
    if parts == 1 {
        serial(keys, buckets, start, order);
        return;
    }
    let len = items.div_ceil(parts);
    // Each part's count per bucket, turned below into where that part's first item of the bucket goes.
    let mut next: Vec<Vec<u32>> = keys
        .par_chunks(len)
        .map(|part| {
            let mut count = vec![0u32; buckets];
            for &k in part {
                count[k as usize] += 1;
            }
            count
        })
        .collect();
    start.clear();
    start.resize(buckets + 1, 0);
    let mut at = 0u32;
    for b in 0..buckets {
        start[b] = at;
        // Bucket b's items in part order, so in increasing index.
        for count in next.iter_mut() {
            let c = count[b];
            count[b] = at;
            at += c;
        }
    }
    start[buckets] = at;
    order.clear();
    order.resize(items, 0);
    let out = Scatter(order.as_mut_ptr());
    keys.par_chunks(len)
        .zip(next.par_iter_mut())
        .enumerate()
        .for_each(|(p, (part, next))| {
            let first = p * len;
            for (t, &k) in part.iter().enumerate() {
                // SAFETY: every key is below `buckets` = next.len() (the count above indexed with it, checked).
                // Part p writes bucket b's positions from its offset on, as many as it counted there: the
                // positions of all (part, bucket) pairs are disjoint and below `items` = order.len(), so no two
                // threads write the same element and none writes out of bounds.
                unsafe {
                    let slot = next.get_unchecked_mut(k as usize);
                    out.write(*slot as usize, (first + t) as u32);
                    *slot += 1;
                }
            }
        });
}

/// [`counting_sort`] on one thread: the counts in `start` itself and one cursor per bucket, the fewest passes.
fn serial(keys: &[u32], buckets: usize, start: &mut Vec<u32>, order: &mut Vec<u32>) {
    start.clear();
    start.resize(buckets + 1, 0);
    for &k in keys {
        start[k as usize + 1] += 1;
    }
    for b in 0..buckets {
        start[b + 1] += start[b];
    }
    let mut next = start[..buckets].to_vec();
    order.clear();
    order.resize(keys.len(), 0);
    for (i, &k) in keys.iter().enumerate() {
        // SAFETY: k < buckets (the count above indexed start[k + 1], checked), and next[k] counts up from
        // start[k] to start[k + 1] <= keys.len() = order.len().
        unsafe {
            let slot = next.get_unchecked_mut(k as usize);
            *order.get_unchecked_mut(*slot as usize) = i as u32;
            *slot += 1;
        }
    }
}

/// The output of [`counting_sort`] as the parts' threads share it: each writes positions no other part writes.
struct Scatter(*mut u32);

// SAFETY: the parts write disjoint elements (see `counting_sort`), so sharing the pointer races on nothing.
unsafe impl Send for Scatter {}
unsafe impl Sync for Scatter {}

impl Scatter {
    /// # Safety
    /// `at` is in bounds of the output, and no other thread writes it.
    unsafe fn write(&self, at: usize, value: u32) {
        unsafe { *self.0.add(at) = value };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sort against its definition, serial and split into parts on several threads (keys from a fixed
    /// pseudo-random sequence, enough items for several parts).
    #[test]
    fn the_counting_sort_lists_each_bucket_in_increasing_index_whatever_the_threads() {
        let buckets = 1000;
        let mut x = 12345u64;
        let keys: Vec<u32> = (0..70_000)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((x >> 33) % buckets as u64) as u32
            })
            .collect();
        let mut expected_start = vec![0u32; buckets + 1];
        let mut expected = Vec::new();
        for b in 0..buckets {
            expected_start[b] = expected.len() as u32;
            expected.extend((0..keys.len() as u32).filter(|&i| keys[i as usize] == b as u32));
        }
        expected_start[buckets] = keys.len() as u32;
        for threads in [1, 2, 3, 4] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let (mut start, mut order) = (Vec::new(), Vec::new());
            pool.install(|| counting_sort(&keys, buckets, &mut start, &mut order));
            assert_eq!(start, expected_start, "offsets on {threads} threads");
            assert_eq!(order, expected, "order on {threads} threads");
        }
    }

    #[test]
    #[should_panic]
    fn a_key_past_the_buckets_is_refused() {
        counting_sort(&[0, 3], 3, &mut Vec::new(), &mut Vec::new());
    }
}
