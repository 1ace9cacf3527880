//! A streaming batch loader: a seeded shuffle of indices per epoch, each batch's items loaded
//! and featurised in parallel (rayon), the next batch prepared on a thread while the current
//! one trains. Only the batch in training and the one being prepared are in memory, whatever
//! the dataset's size.

use std::sync::Arc;
use std::sync::mpsc;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Why an item could not be loaded; the loader skips it and reports the whole chain.
#[derive(Debug, thiserror::Error)]
pub enum ItemError {
    /// A scenario could not be read or featurised.
    #[error("scenario {id}")]
    Scenario {
        /// The scenario id.
        id: String,
        /// The reader's or the features' error (names the file and the field).
        #[source]
        source: jalmtp_data::DataError,
    },
    /// The index is past the end of the source.
    #[error("index {index} out of range ({len} items)")]
    OutOfRange {
        /// The index asked for.
        index: usize,
        /// Items in the source.
        len: usize,
    },
    /// Any other reason (sources outside jalmtp's datasets).
    #[error("{0}")]
    Other(String),
}

/// `err` and its causes on one line, `a: b: c`, for the skip reasons the loader reports.
pub(crate) fn error_chain(err: &dyn std::error::Error) -> String {
    let mut out = err.to_string();
    let mut cause = err.source();
    while let Some(c) = cause {
        out.push_str(": ");
        out.push_str(&c.to_string());
        cause = c.source();
    }
    out
}

/// Random access to training items (scenarios, feature records, ...).
pub trait ItemSource: Send + Sync + 'static {
    /// One loaded item.
    type Item: Send + 'static;
    /// Number of items.
    fn len(&self) -> usize;
    /// Whether there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Loads item `index` (`index < len()`); the error names the item and keeps the cause.
    fn get(&self, index: usize) -> Result<Self::Item, ItemError>;
    /// A name for item `index` in messages (a scenario id); the index by default.
    fn id(&self, index: usize) -> String {
        format!("#{index}")
    }
}

/// The permutation of `0..n` used in epoch `epoch` (0-based): a pure function of
/// `(seed, epoch)`, so a resumed run sees the same order without saving RNG state.
pub fn epoch_permutation(seed: u64, epoch: usize, n: usize) -> Vec<usize> {
    // Mix the epoch into the seed (splitmix64 constant) so consecutive epochs are unrelated.
    let mixed = seed ^ (epoch as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    let mut rng = ChaCha8Rng::seed_from_u64(mixed);
    let mut idx: Vec<usize> = (0..n).collect();
    idx.shuffle(&mut rng);
    idx
}

/// How each epoch draws from the parts of a combined training set (simulated and real
/// folders, say) when they should not count in proportion to their sizes: part `i` gives
/// `share_i / sum(shares)` of the epoch's items. An epoch has as many items as the parts
/// together; a part draws its items as successive seeded permutations of itself (each of its
/// items once before any twice), and the epoch's items are then shuffled together. Like
/// [`epoch_permutation`], the order is a pure function of `(seed, epoch)`, so resume stays
/// exact.
#[derive(Debug, Clone, PartialEq)]
pub struct Mix {
    lens: Vec<usize>,
    counts: Vec<usize>,
}

impl Mix {
    /// The mix of parts of `lens` items at `shares`: one share per part, finite and >= 0, not
    /// all 0; a part with share 0 is left out of training. Errors say what is wrong.
    pub fn new(lens: &[usize], shares: &[f64]) -> Result<Mix, String> {
        crate::run_config::check_shares(lens, shares)?;
        let sum: f64 = shares.iter().sum();
        let total: usize = lens.iter().sum();
        // Largest-remainder rounding: the counts sum to `total` exactly.
        let exact: Vec<f64> = shares.iter().map(|s| s / sum * total as f64).collect();
        let mut counts: Vec<usize> = exact.iter().map(|e| e.floor() as usize).collect();
        let mut rest: Vec<usize> = (0..lens.len()).collect();
        rest.sort_by(|&a, &b| {
            let fa = exact[a] - exact[a].floor();
            let fb = exact[b] - exact[b].floor();
            fb.total_cmp(&fa).then(a.cmp(&b))
        });
        let short = total - counts.iter().sum::<usize>();
        for &i in rest.iter().take(short) {
            counts[i] += 1;
        }
        Ok(Mix {
            lens: lens.to_vec(),
            counts,
        })
    }

    /// Items drawn from each part per epoch.
    pub fn counts(&self) -> &[usize] {
        &self.counts
    }

    /// Items per epoch (the parts' total).
    pub fn len(&self) -> usize {
        self.lens.iter().sum()
    }

    /// Whether an epoch has no item.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The order of epoch `epoch`: indices into the combined set (part `i` holds the indices
    /// after the parts before it).
    pub fn epoch_order(&self, seed: u64, epoch: usize) -> Vec<usize> {
        let mut drawn = Vec::with_capacity(self.len());
        let mut offset = 0;
        for (part, (&len, &count)) in self.lens.iter().zip(&self.counts).enumerate() {
            let mut left = count;
            let mut round = 0u64;
            while left > 0 && len > 0 {
                // A stream per (part, round), unrelated to the plain epoch permutation.
                let s = seed
                    ^ ((part as u64 + 1) << 48)
                    ^ (round + 1).wrapping_mul(0xD1B5_4A32_D192_ED03);
                let take = left.min(len);
                let perm = epoch_permutation(s, epoch, len);
                drawn.extend(perm.into_iter().take(take).map(|i| offset + i));
                left -= take;
                round += 1;
            }
            offset += len;
        }
        let shuffle = epoch_permutation(seed, epoch, drawn.len());
        shuffle.into_iter().map(|j| drawn[j]).collect()
    }
}

/// A batch with the indices it was made of and the items that could not be loaded.
#[derive(Debug)]
pub struct LoadedBatch<B> {
    /// Position of the batch in its epoch (0-based).
    pub position: usize,
    /// The collated batch; `None` when no item of it could be loaded.
    pub batch: Option<B>,
    /// Number of items in `batch`.
    pub size: usize,
    /// The ids ([`ItemSource::id`]) of the items in `batch`, in batch order, so an error
    /// about the batch (a non-finite loss) can name them.
    pub ids: Vec<String>,
    /// Items skipped: (index, reason).
    pub skipped: Vec<(usize, String)>,
    /// Set when loading the batch panicked (a bug in a reader or the features, not bad
    /// data): the loader stops after this batch and the caller must fail with this message.
    pub failure: Option<String>,
}

type Collate<I, B> = dyn Fn(Vec<I>) -> Result<B, String> + Send + Sync;

/// Turns an [`ItemSource`] into batches.
pub struct BatchLoader<S: ItemSource, B> {
    source: Arc<S>,
    collate: Arc<Collate<S::Item, B>>,
    batch_size: usize,
    drop_last: bool,
    limit: Option<usize>,
    mix: Option<Mix>,
}

impl<S: ItemSource, B: Send + 'static> BatchLoader<S, B> {
    /// A loader of `batch_size` items per batch, collated by `collate`.
    pub fn new(
        source: S,
        batch_size: usize,
        collate: impl Fn(Vec<S::Item>) -> Result<B, String> + Send + Sync + 'static,
    ) -> Self {
        BatchLoader {
            source: Arc::new(source),
            collate: Arc::new(collate),
            batch_size: batch_size.max(1),
            drop_last: false,
            limit: None,
            mix: None,
        }
    }

    /// Draws each epoch from the source's parts at the [`Mix`]'s shares (ignored by
    /// [`BatchLoader::sequential`]); the mix must cover the whole source, so it replaces any
    /// [`BatchLoader::limit`].
    pub fn mix(mut self, mix: Option<Mix>) -> Self {
        if mix.is_some() {
            self.limit = None;
        }
        self.mix = mix;
        self
    }

    /// Drops the last incomplete batch of each epoch.
    pub fn drop_last(mut self, drop_last: bool) -> Self {
        self.drop_last = drop_last;
        self
    }

    /// Uses only the first `limit` items.
    pub fn limit(mut self, limit: Option<usize>) -> Self {
        self.limit = limit;
        self
    }

    /// Number of items used.
    pub fn len(&self) -> usize {
        let n = self.source.len();
        self.limit.map_or(n, |l| l.min(n))
    }

    /// Whether no item is used.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Batch size.
    pub fn batch_size(&self) -> usize {
        self.batch_size
    }

    /// Batches per epoch.
    pub fn batches_per_epoch(&self) -> usize {
        if self.drop_last {
            self.len() / self.batch_size
        } else {
            self.len().div_ceil(self.batch_size)
        }
    }

    fn chunks(&self, order: Vec<usize>) -> Vec<Vec<usize>> {
        let mut chunks: Vec<Vec<usize>> =
            order.chunks(self.batch_size).map(|c| c.to_vec()).collect();
        if self.drop_last && chunks.last().is_some_and(|c| c.len() < self.batch_size) {
            chunks.pop();
        }
        chunks
    }

    /// The batches of `order` (indices into the source), starting at batch `skip`. With
    /// `prefetch`, the next batch is prepared on a thread while the caller works on the
    /// current one; dropping the iterator stops the thread.
    pub fn batches(
        &self,
        order: Vec<usize>,
        skip: usize,
        prefetch: bool,
    ) -> Box<dyn Iterator<Item = LoadedBatch<B>> + Send> {
        let chunks: Vec<(usize, Vec<usize>)> = self
            .chunks(order)
            .into_iter()
            .enumerate()
            .skip(skip)
            .collect();
        let source = Arc::clone(&self.source);
        let collate = Arc::clone(&self.collate);
        let make = move |(position, idx): (usize, Vec<usize>)| {
            // A panic while loading must not end the epoch silently (the channel would just
            // close): it becomes a `failure` the trainer turns into an error.
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                load_batch(&*source, &*collate, position, &idx)
            }))
            .unwrap_or_else(|p| {
                let msg = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                LoadedBatch {
                    position,
                    batch: None,
                    size: 0,
                    ids: Vec::new(),
                    skipped: Vec::new(),
                    failure: Some(format!("loading batch {position} panicked: {msg}")),
                }
            })
        };
        if !prefetch {
            let mut failed = false;
            return Box::new(chunks.into_iter().map_while(move |c| {
                if failed {
                    return None;
                }
                let b = make(c);
                failed = b.failure.is_some();
                Some(b)
            }));
        }
        // A bounded channel of 1: at most one batch waits while one trains.
        let (tx, rx) = mpsc::sync_channel(1);
        std::thread::spawn(move || {
            for c in chunks {
                let b = make(c);
                let failed = b.failure.is_some();
                if tx.send(b).is_err() || failed {
                    break;
                }
            }
        });
        Box::new(rx.into_iter())
    }

    /// The batches of one epoch in index order (validation).
    pub fn sequential(&self, prefetch: bool) -> Box<dyn Iterator<Item = LoadedBatch<B>> + Send> {
        self.batches((0..self.len()).collect(), 0, prefetch)
    }

    /// The batches of training epoch `epoch` (0-based) for `seed`, from batch `skip` on.
    pub fn epoch(
        &self,
        seed: u64,
        epoch: usize,
        skip: usize,
        prefetch: bool,
    ) -> Box<dyn Iterator<Item = LoadedBatch<B>> + Send> {
        let order = match &self.mix {
            Some(m) if m.len() == self.source.len() => m.epoch_order(seed, epoch),
            // The permutation is over the used prefix 0..n; indices map to source indices.
            _ => epoch_permutation(seed, epoch, self.len()),
        };
        self.batches(order, skip, prefetch)
    }
}

fn load_batch<S: ItemSource, B>(
    source: &S,
    collate: &Collate<S::Item, B>,
    position: usize,
    idx: &[usize],
) -> LoadedBatch<B> {
    let loaded: Vec<(usize, Result<S::Item, ItemError>)> =
        idx.par_iter().map(|&i| (i, source.get(i))).collect();
    let mut items = Vec::with_capacity(idx.len());
    let mut ids = Vec::with_capacity(idx.len());
    let mut skipped = Vec::new();
    for (i, r) in loaded {
        match r {
            Ok(item) => {
                items.push(item);
                ids.push(source.id(i));
            }
            Err(e) => skipped.push((i, error_chain(&e))),
        }
    }
    let size = items.len();
    if items.is_empty() {
        return LoadedBatch {
            position,
            batch: None,
            size: 0,
            ids,
            skipped,
            failure: None,
        };
    }
    match collate(items) {
        Ok(b) => LoadedBatch {
            position,
            batch: Some(b),
            size,
            ids,
            skipped,
            failure: None,
        },
        Err(e) => {
            // A batch that cannot be collated is skipped as a whole, every index named.
            skipped.extend(
                idx.iter()
                    .map(|&i| (i, format!("batch collation failed: {e}"))),
            );
            LoadedBatch {
                position,
                batch: None,
                size: 0,
                ids: Vec::new(),
                skipped,
                failure: None,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Numbers(usize);
    impl ItemSource for Numbers {
        type Item = usize;
        fn len(&self) -> usize {
            self.0
        }
        fn get(&self, i: usize) -> Result<usize, ItemError> {
            if i == 3 {
                Err(ItemError::Other("item 3 is bad".into()))
            } else {
                Ok(i)
            }
        }
    }

    #[test]
    fn permutation_is_seeded_and_differs_per_epoch() {
        let a = epoch_permutation(1, 0, 50);
        assert_eq!(a, epoch_permutation(1, 0, 50));
        assert_ne!(a, epoch_permutation(1, 1, 50));
        assert_ne!(a, epoch_permutation(2, 0, 50));
        let mut s = a.clone();
        s.sort();
        assert_eq!(s, (0..50).collect::<Vec<_>>());
    }

    #[test]
    fn batches_cover_the_epoch_skip_bad_items_and_resume_mid_epoch() {
        let l = BatchLoader::new(Numbers(10), 4, Ok::<Vec<usize>, String>);
        assert_eq!(l.batches_per_epoch(), 3);
        for prefetch in [false, true] {
            let all: Vec<_> = l.epoch(5, 2, 0, prefetch).collect();
            assert_eq!(all.len(), 3);
            let mut seen: Vec<usize> = all
                .iter()
                .flat_map(|b| b.batch.clone().unwrap_or_default())
                .collect();
            let skipped: Vec<usize> = all
                .iter()
                .flat_map(|b| b.skipped.iter().map(|s| s.0))
                .collect();
            assert_eq!(skipped, vec![3]);
            seen.sort();
            assert_eq!(seen, vec![0, 1, 2, 4, 5, 6, 7, 8, 9]);
            // Resuming at batch 1 yields the same later batches.
            let rest: Vec<_> = l.epoch(5, 2, 1, prefetch).collect();
            assert_eq!(rest.len(), 2);
            assert_eq!(rest[0].position, 1);
            assert_eq!(rest[0].batch, all[1].batch);
            assert_eq!(rest[1].batch, all[2].batch);
        }
    }

    #[test]
    fn drop_last_and_limit() {
        let l = BatchLoader::new(Numbers(10), 4, Ok::<Vec<usize>, String>)
            .drop_last(true)
            .limit(Some(9));
        assert_eq!(l.len(), 9);
        assert_eq!(l.batches_per_epoch(), 2);
        let seq: Vec<_> = l.sequential(false).collect();
        assert_eq!(seq.len(), 2);
        assert_eq!(seq[0].batch, Some(vec![0, 1, 2]));
    }

    struct Panics;
    impl ItemSource for Panics {
        type Item = usize;
        fn len(&self) -> usize {
            8
        }
        fn get(&self, i: usize) -> Result<usize, ItemError> {
            if i >= 4 {
                panic!("reader bug")
            }
            Ok(i)
        }
    }

    #[test]
    fn a_panicking_source_reports_a_failure_and_stops() {
        let l = BatchLoader::new(Panics, 4, Ok::<Vec<usize>, String>);
        for prefetch in [false, true] {
            let b: Vec<_> = l.sequential(prefetch).collect();
            assert_eq!(b.len(), 2);
            assert!(b[0].failure.is_none());
            assert!(b[1].failure.as_deref().unwrap().contains("reader bug"));
        }
    }

    #[test]
    fn collation_failure_skips_the_batch() {
        let l = BatchLoader::new(Numbers(4), 4, |_: Vec<usize>| {
            Err::<(), _>("shapes differ".to_string())
        });
        let b: Vec<_> = l.sequential(true).collect();
        assert!(b[0].batch.is_none());
        assert!(b[0].skipped.iter().any(|s| s.1.contains("shapes differ")));
    }
}

#[cfg(test)]
mod mix_tests {
    use super::*;

    #[test]
    fn epochs_draw_each_part_at_its_share() {
        // 100 simulated + 10 real items, half of each epoch real.
        let mix = Mix::new(&[100, 10], &[1.0, 1.0]).unwrap();
        assert_eq!(mix.counts(), [55, 55]);
        let order = mix.epoch_order(7, 0);
        assert_eq!(order.len(), 110);
        let real = order.iter().filter(|&&i| i >= 100).count();
        assert_eq!(real, 55);
        // Every real item appears 5 or 6 times (whole rounds first), every index is in range.
        let mut seen = [0usize; 110];
        for &i in &order {
            seen[i] += 1;
        }
        assert!(
            seen[100..].iter().all(|&c| c == 5 || c == 6),
            "{:?}",
            &seen[100..]
        );
        assert!(seen[..100].iter().all(|&c| c <= 1));
        // A pure function of (seed, epoch); other epochs and seeds differ.
        assert_eq!(order, mix.epoch_order(7, 0));
        assert_ne!(order, mix.epoch_order(7, 1));
        assert_ne!(order, mix.epoch_order(8, 0));
        // Items of the two parts are shuffled together, not one part after the other.
        let first_half_real = order[..55].iter().filter(|&&i| i >= 100).count();
        assert!((10..45).contains(&first_half_real), "{first_half_real}");
    }

    #[test]
    fn shares_round_to_the_epoch_size_and_zero_leaves_a_part_out() {
        let mix = Mix::new(&[3, 3, 3], &[1.0, 1.0, 1.0]).unwrap();
        assert_eq!(mix.counts().iter().sum::<usize>(), 9);
        let mix = Mix::new(&[5, 5], &[0.0, 2.0]).unwrap();
        assert_eq!(mix.counts(), [0, 10]);
        assert!(mix.epoch_order(1, 0).iter().all(|&i| i >= 5));
        let mix = Mix::new(&[7, 2, 1], &[0.2, 0.3, 0.5]).unwrap();
        assert_eq!(mix.counts(), [2, 3, 5]);
    }

    #[test]
    fn bad_shares_are_named() {
        assert!(
            Mix::new(&[3, 3], &[1.0])
                .unwrap_err()
                .contains("1 share(s) for 2")
        );
        assert!(Mix::new(&[3], &[f64::NAN]).unwrap_err().contains("finite"));
        assert!(Mix::new(&[3], &[-1.0]).unwrap_err().contains(">= 0"));
        assert!(
            Mix::new(&[3, 3], &[0.0, 0.0])
                .unwrap_err()
                .contains("all be 0")
        );
        assert!(
            Mix::new(&[0, 3], &[1.0, 1.0])
                .unwrap_err()
                .contains("no items")
        );
    }
}
