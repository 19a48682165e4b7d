//! Train/validation/test splits (70/20/10) and 5-fold cross-validation indices.
//!
//! A seeded permutation of all tosses: the first 10 % are the test set, used by every fold; the
//! default split takes the next 20 % as validation and the rest (70 %) for training; fold k of
//! the 5-fold scheme validates on the k-th fifth of the remaining 90 % and trains on the others.

use crate::dataset::DataError;
use crate::npz::NpzWriter;
use std::path::Path;
use tossnet_sim::rng::Rng;

/// Number of cross-validation folds.
pub const FOLDS: usize = 5;

/// Index sets of one split.
#[derive(Clone, Debug, PartialEq)]
pub struct Split {
    /// Training tosses.
    pub train: Vec<usize>,
    /// Validation tosses.
    pub val: Vec<usize>,
    /// Test tosses.
    pub test: Vec<usize>,
}

fn permutation(n: usize, seed: u64) -> Vec<usize> {
    let mut rng = Rng::derive(seed, u64::MAX - 7);
    let mut p: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        let j = rng.below(i + 1);
        p.swap(i, j);
    }
    p
}

fn sorted(mut v: Vec<usize>) -> Vec<usize> {
    v.sort_unstable();
    v
}

/// The 70/20/10 split of `n` tosses.
pub fn default_split(n: usize, seed: u64) -> Split {
    let p = permutation(n, seed);
    let n_test = n / 10;
    let n_val = n / 5;
    Split {
        test: sorted(p[..n_test].to_vec()),
        val: sorted(p[n_test..n_test + n_val].to_vec()),
        train: sorted(p[n_test + n_val..].to_vec()),
    }
}

/// Fold `k` (0-based) of the 5-fold scheme over the non-test 90 %.
pub fn fold_split(n: usize, seed: u64, k: usize) -> Split {
    assert!(k < FOLDS);
    let p = permutation(n, seed);
    let n_test = n / 10;
    let rest = &p[n_test..];
    let bounds: Vec<usize> = (0..=FOLDS).map(|f| f * rest.len() / FOLDS).collect();
    let val = rest[bounds[k]..bounds[k + 1]].to_vec();
    let train = rest[..bounds[k]]
        .iter()
        .chain(&rest[bounds[k + 1]..])
        .copied()
        .collect();
    Split {
        test: sorted(p[..n_test].to_vec()),
        val: sorted(val),
        train: sorted(train),
    }
}

/// Write `splits.npz` (int64 index arrays) next to the shards.
pub fn write_splits(dir: &Path, n: usize, seed: u64) -> Result<(), DataError> {
    let mut w = NpzWriter::new();
    let to = |v: &[usize]| v.iter().map(|&i| i as i64).collect::<Vec<_>>();
    let d = default_split(n, seed);
    w.add_i64("train", &[d.train.len()], &to(&d.train))?;
    w.add_i64("val", &[d.val.len()], &to(&d.val))?;
    w.add_i64("test", &[d.test.len()], &to(&d.test))?;
    for k in 0..FOLDS {
        let f = fold_split(n, seed, k);
        w.add_i64(&format!("fold{k}_train"), &[f.train.len()], &to(&f.train))?;
        w.add_i64(&format!("fold{k}_val"), &[f.val.len()], &to(&f.val))?;
    }
    w.write_atomic(&dir.join("splits.npz"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_split_is_a_70_20_10_partition() {
        let s = default_split(1000, 3);
        assert_eq!((s.train.len(), s.val.len(), s.test.len()), (700, 200, 100));
        let mut all: Vec<usize> = s
            .train
            .iter()
            .chain(&s.val)
            .chain(&s.test)
            .copied()
            .collect();
        all.sort_unstable();
        assert_eq!(all, (0..1000).collect::<Vec<_>>());
        assert_eq!(s, default_split(1000, 3));
        assert_ne!(s, default_split(1000, 4));
    }

    #[test]
    fn folds_share_test_and_partition_the_rest() {
        let n = 1003;
        let mut vals = Vec::new();
        for k in 0..FOLDS {
            let f = fold_split(n, 9, k);
            assert_eq!(f.test, default_split(n, 9).test);
            assert_eq!(f.train.len() + f.val.len() + f.test.len(), n);
            assert!(f.val.iter().all(|i| f.train.binary_search(i).is_err()));
            vals.extend(f.val);
        }
        vals.sort_unstable();
        let mut rest: Vec<usize> = (0..n)
            .filter(|i| default_split(n, 9).test.binary_search(i).is_err())
            .collect();
        rest.sort_unstable();
        assert_eq!(vals, rest);
    }
}
