//! A target's rows: the weighted frame-major series the distance kernels read, either held
//! whole in memory or built from column-major values on the map, one chunk of frames at a
//! time, the first time a window needs them.
//!
//! The kernels compare frame-major rows of `sqrt(w_c)`-scaled columns, while a database
//! stores each motion's features column-major and unweighted (one layout serves every
//! weighting and every column subset). A whole weighted copy of every motion costs as much
//! memory as the selected columns and, on the first query after a commit, most of the
//! query's time, although the index plan reads only the windows it cannot prune (under a
//! tenth of the data on the benchmarks). [`ChunkedRows`] keeps the values on the map and
//! builds a chunk's rows only when a window inside it is read: the cost and the memory
//! follow what the index reads, not the database size.
//!
//! A chunk `k` holds frames `[k C, (k + 1) C + V)` (`C` = [`CHUNK_FRAMES`], `V` =
//! [`CHUNK_OVERLAP`]), so every window starting in it that is at most `V + 1` frames long
//! lies inside it and is one contiguous slice. A longer window reads the whole series,
//! built once on first use. Chunks are computed with the same products as a whole copy
//! (`motion::interleave`), so every kernel sees the same bits either way.

use crate::error::Error;
use crate::matching::distance::{Series, View};
use crate::model::motion::interleave;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

/// Frames per chunk. Through the product (one-shot `mocapdb query` processes, the dbpath
/// benchmark's 20 queries, alternating binaries, design 9.10), chunks of 256 frames made
/// 21-27% fewer page faults than chunks of 2,048 and took 12-20% less time in all at 1 M and
/// 3 M frames, the answers byte for byte the same; 128 made more faults again (the overlap
/// dominates), and warm shells were within the noise. (On the in-memory benchmarks, where
/// every take is read or rows are built for whole takes, the share of whole copies built was
/// 72.1%, 60.5%, 59.2% and 59.2% at 256, 512, 1,024 and 2,048 frames on W-real.)
pub const CHUNK_FRAMES: usize = 256;

/// Frames a chunk extends past its share by default ([`ChunkedRows::new`]), so windows of up
/// to this many frames (plus one) never straddle two chunks. A search chunks with the
/// overlap its query reads ([`overlap_for`]).
pub const CHUNK_OVERLAP: usize = 512;

/// The chunk overlap for reads of up to `longest` consecutive frames: `2^j - 1 >= longest -
/// 1`, at least 127. A chunk holds its share and this many frames more, so the overlap is
/// most of a chunk's rows: a query of 60 frames built chunks of 768 frames with the default
/// overlap, and 383 with its own, which made 11% fewer page faults in one-shot queries
/// (design 9.10). Powers of two, so that a shell's cached rows serve queries of other
/// lengths up to theirs.
pub fn overlap_for(longest: usize) -> usize {
    longest
        .max(128)
        .checked_next_power_of_two()
        .map_or(usize::MAX, |p| p - 1)
}

/// What a target's rows are read from.
#[derive(Debug, Clone, Copy)]
pub enum Rows<'a> {
    /// A weighted series in memory.
    Whole(&'a Series),
    /// Column-major values, weighted chunk by chunk on first use.
    Chunked(&'a ChunkedRows),
}

impl<'a> From<&'a Series> for Rows<'a> {
    fn from(s: &'a Series) -> Rows<'a> {
        Rows::Whole(s)
    }
}

impl<'a> From<&'a ChunkedRows> for Rows<'a> {
    fn from(c: &'a ChunkedRows) -> Rows<'a> {
        Rows::Chunked(c)
    }
}

impl<'a> Rows<'a> {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        match self {
            Rows::Whole(s) => s.frames(),
            Rows::Chunked(c) => c.frames,
        }
    }

    /// Columns per frame.
    pub fn width(&self) -> usize {
        match self {
            Rows::Whole(s) => s.width,
            Rows::Chunked(c) => c.cols.len(),
        }
    }

    /// The frames `[start, start + len)`, frame-major (panics past the end, like a slice).
    pub fn window(&self, start: usize, len: usize) -> View<'a> {
        match self {
            Rows::Whole(s) => s.window(start, len),
            Rows::Chunked(c) => c.window(start, len),
        }
    }

    /// The whole series as a copy kept by the caller, not by the rows (`None` for rows held
    /// whole already): for a pass that reads every frame once and must let them go after,
    /// such as a batch of the scan plan. A column that fails to read gives NaN rows and is
    /// reported to the rows' [`Failure`], as for every read.
    pub fn detached(&self) -> Option<Series> {
        match self {
            Rows::Whole(_) => None,
            Rows::Chunked(c) => Some(match c.whole.get() {
                Some(s) => s.clone(),
                None => Series::new(c.cols.len(), c.build(0, c.frames)),
            }),
        }
    }

    /// The longest read that is one slice of a chunk, less one (`None`: every read is one
    /// slice of the whole series); a longer read builds the whole series.
    pub fn overlap(&self) -> Option<usize> {
        match self {
            Rows::Whole(_) => None,
            Rows::Chunked(c) => Some(c.overlap),
        }
    }

    /// The whole series (built on first use for chunked rows): for the passes that read
    /// every frame, such as the scan plan's sliding envelopes.
    pub fn whole(&self) -> &'a Series {
        match self {
            Rows::Whole(s) => s,
            Rows::Chunked(c) => c.whole(),
        }
    }
}

/// Column-major values that stay where they are (a map, usually): every column, each
/// `frames` long, one after another.
pub trait ColumnValues: Send + Sync + std::fmt::Debug {
    /// The number of values.
    fn len(&self) -> usize;
    /// True if there is no value.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Values `[at, at + n)`. Reading may fail (a page of a file whose checksum does not
    /// match); the rows that needed them then report it through their [`Failure`].
    fn read(&self, at: usize, n: usize) -> Result<&[f32], Error>;
}

impl ColumnValues for Vec<f32> {
    fn len(&self) -> usize {
        self.as_slice().len()
    }

    fn read(&self, at: usize, n: usize) -> Result<&[f32], Error> {
        at.checked_add(n)
            .and_then(|end| self.get(at..end))
            .ok_or_else(|| Error::Request(format!("values {at}+{n} of {}", self.as_slice().len())))
    }
}

impl ColumnValues for mocapdb_storage::MappedF32 {
    fn len(&self) -> usize {
        self.values().len()
    }

    fn read(&self, at: usize, n: usize) -> Result<&[f32], Error> {
        at.checked_add(n)
            .and_then(|end| self.values().get(at..end))
            .ok_or_else(|| Error::Request(format!("values {at}+{n} of {}", self.values().len())))
    }
}

impl ColumnValues for mocapdb_storage::LazyF32 {
    fn len(&self) -> usize {
        mocapdb_storage::LazyF32::len(self)
    }

    fn read(&self, at: usize, n: usize) -> Result<&[f32], Error> {
        Ok(mocapdb_storage::LazyF32::read(self, at, n)?)
    }
}

/// The first error any lazily read data of a search met. Rows that fail to read hand out
/// NaN rows instead (the kernels have no error path) and record the error here; the search
/// stops at its next step and returns the error, never an answer built on those rows.
#[derive(Debug, Default)]
pub struct Failure {
    set: AtomicBool,
    first: Mutex<Option<Error>>,
    /// Set from outside (Ctrl-C): the search stops as it does on a failed read.
    cancel: Option<std::sync::Arc<AtomicBool>>,
}

impl Failure {
    /// A failure slot that also reads as set once `cancel` is (see
    /// [`crate::database::MotionDb::interrupt_flag`]).
    pub fn cancellable(cancel: std::sync::Arc<AtomicBool>) -> Failure {
        Failure {
            cancel: Some(cancel),
            ..Failure::default()
        }
    }

    /// Records `e` (the first error is kept).
    pub fn fail(&self, e: Error) {
        let mut first = self.first.lock().unwrap_or_else(|p| p.into_inner());
        if first.is_none() {
            *first = Some(e);
        }
        self.set.store(true, Ordering::Release);
    }

    /// True once something failed, or the search was cancelled.
    pub fn is_set(&self) -> bool {
        self.set.load(Ordering::Acquire)
            || self
                .cancel
                .as_ref()
                .is_some_and(|c| c.load(Ordering::Relaxed))
    }

    /// The first error, taken out (`None` if nothing failed, or if it was taken already).
    pub fn take(&self) -> Option<Error> {
        self.first.lock().unwrap_or_else(|p| p.into_inner()).take()
    }
}

/// Columns `cols` of column-major `values`, column `k` scaled by `scales[k]`, read as
/// frame-major rows built a chunk at a time (see the module docs).
#[derive(Debug)]
pub struct ChunkedRows {
    values: Box<dyn ColumnValues>,
    failure: Arc<Failure>,
    chunk: usize,
    overlap: usize,
    frames: usize,
    /// Shared with the other targets of a search on the same columns.
    cols: Arc<[usize]>,
    scales: Arc<[f32]>,
    chunks: Vec<OnceLock<Vec<f32>>>,
    whole: OnceLock<Series>,
}

impl ChunkedRows {
    /// Rows of `cols` (each scaled by its entry of `scales`) of `values`, which holds whole
    /// columns of `frames` values each. `None` if a column lies past the values' end or the
    /// scales do not match the columns.
    pub fn new(
        values: Box<dyn ColumnValues>,
        frames: usize,
        cols: impl Into<Arc<[usize]>>,
        scales: impl Into<Arc<[f32]>>,
    ) -> Option<ChunkedRows> {
        Self::with_chunks(values, frames, cols, scales, CHUNK_FRAMES, CHUNK_OVERLAP)
    }

    /// [`ChunkedRows::new`] with chunks of `chunk` frames (at least 1) extended by `overlap`.
    pub fn with_chunks(
        values: Box<dyn ColumnValues>,
        frames: usize,
        cols: impl Into<Arc<[usize]>>,
        scales: impl Into<Arc<[f32]>>,
        chunk: usize,
        overlap: usize,
    ) -> Option<ChunkedRows> {
        let (cols, scales) = (cols.into(), scales.into());
        let chunk = chunk.max(1);
        let have = values.len();
        let fits = cols.iter().all(|&c| {
            c.checked_add(1)
                .and_then(|e| e.checked_mul(frames))
                .is_some_and(|end| end <= have)
        });
        if !fits || cols.len() != scales.len() {
            return None;
        }
        let chunks = (0..frames.div_ceil(chunk))
            .map(|_| OnceLock::new())
            .collect();
        Some(ChunkedRows {
            values,
            failure: Arc::default(),
            chunk,
            overlap,
            frames,
            cols,
            scales,
            chunks,
            whole: OnceLock::new(),
        })
    }

    /// Reports read errors to `slot` (shared by the rows of one search) instead of a slot of
    /// their own.
    pub fn reporting_to(mut self, slot: Arc<Failure>) -> ChunkedRows {
        self.failure = slot;
        self
    }

    /// The slot read errors go to.
    pub fn failure(&self) -> &Arc<Failure> {
        &self.failure
    }

    /// Frames `[start, start + len)`.
    fn window(&self, start: usize, len: usize) -> View<'_> {
        let w = self.cols.len();
        let k = start / self.chunk;
        let first = k * self.chunk;
        let end = (first + self.chunk + self.overlap).min(self.frames);
        match self.chunks.get(k) {
            Some(chunk) if start + len <= end => {
                let rows = chunk.get_or_init(|| self.build(first, end));
                View {
                    width: w,
                    data: &rows[(start - first) * w..(start + len - first) * w],
                }
            }
            _ => self.whole().window(start, len),
        }
    }

    /// Every frame, built once.
    fn whole(&self) -> &Series {
        self.whole
            .get_or_init(|| Series::new(self.cols.len(), self.build(0, self.frames)))
    }

    /// Frame-major rows of frames `[a, b)`, NaN if a column fails to read (see [`Failure`]).
    fn build(&self, a: usize, b: usize) -> Vec<f32> {
        let columns: Result<Vec<(&[f32], f32)>, Error> = self
            .cols
            .iter()
            .zip(self.scales.iter())
            .map(|(&c, &s)| Ok((self.values.read(c * self.frames + a, b - a)?, s)))
            .collect();
        match columns {
            Ok(columns) => interleave(b - a, &columns),
            Err(e) => {
                self.failure.fail(e);
                vec![f32::NAN; (b - a) * self.cols.len()]
            }
        }
    }

    /// Bytes of rows built so far (chunks and the whole series).
    pub fn built_bytes(&self) -> usize {
        let chunks: usize = self
            .chunks
            .iter()
            .filter_map(|c| c.get())
            .map(Vec::len)
            .sum();
        let whole = self.whole.get().map_or(0, |s| s.data.len());
        (chunks + whole) * std::mem::size_of::<f32>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn columns(frames: usize, count: usize) -> Vec<f32> {
        (0..frames * count)
            .map(|i| ((i * 7919) % 1013) as f32 * 0.37 - 50.0)
            .collect()
    }

    #[test]
    fn every_window_has_the_whole_copys_bits() {
        // Several chunks, and longer than the longest window below.
        let frames = 4 * CHUNK_FRAMES + 3100;
        let values = columns(frames, 5);
        let (cols, scales) = (vec![4, 0, 2], vec![0.5, 1.0, 0.3]);
        let whole = Series::new(
            3,
            interleave(
                frames,
                &cols
                    .iter()
                    .zip(&scales)
                    .map(|(&c, &s)| (&values[c * frames..(c + 1) * frames], s))
                    .collect::<Vec<_>>(),
            ),
        );
        let rows = ChunkedRows::new(Box::new(values), frames, cols, scales).unwrap();
        let chunked = Rows::from(&rows);
        assert_eq!(chunked.frames(), frames);
        assert_eq!(chunked.width(), 3);
        for len in [1, 4, 60, 240, CHUNK_OVERLAP + 1, CHUNK_OVERLAP + 2, 3000] {
            for start in (0..=frames - len).step_by(97).chain([frames - len]) {
                let want = whole.window(start, len);
                let got = chunked.window(start, len);
                assert_eq!(got.width, 3);
                let same = want
                    .data
                    .iter()
                    .zip(got.data)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
                assert!(same && want.data.len() == got.data.len(), "{start} {len}");
            }
        }
        assert_eq!(chunked.whole().data, whole.data);
    }

    #[test]
    fn only_read_chunks_are_built() {
        let frames = 4 * CHUNK_FRAMES;
        let rows =
            ChunkedRows::new(Box::new(columns(frames, 2)), frames, vec![1], vec![1.0]).unwrap();
        assert_eq!(rows.built_bytes(), 0);
        Rows::from(&rows).window(CHUNK_FRAMES + 10, 100);
        assert_eq!(rows.built_bytes(), (CHUNK_FRAMES + CHUNK_OVERLAP) * 4);
        Rows::from(&rows).window(CHUNK_FRAMES + 20, 200);
        assert_eq!(rows.built_bytes(), (CHUNK_FRAMES + CHUNK_OVERLAP) * 4);
    }

    #[test]
    fn a_searchs_overlap_holds_its_longest_read_in_one_chunk() {
        assert_eq!(overlap_for(0), 127);
        assert_eq!(overlap_for(128), 127);
        assert_eq!(overlap_for(129), 255);
        assert_eq!(overlap_for(255), 255);
        assert_eq!(overlap_for(303), 511);
        assert_eq!(overlap_for(usize::MAX), usize::MAX);
        for longest in [1, 76, 128, 129, 255, 256, 303, 1500] {
            let v = overlap_for(longest);
            assert!(v + 1 >= longest && v >= 127);
            let frames = 3 * CHUNK_FRAMES + v + 10;
            let rows = ChunkedRows::with_chunks(
                Box::new(columns(frames, 1)),
                frames,
                vec![0],
                vec![1.0],
                CHUNK_FRAMES,
                v,
            )
            .unwrap();
            // The read that starts last in a chunk, `longest` frames, is a slice of it.
            Rows::from(&rows).window(2 * CHUNK_FRAMES - 1, longest);
            assert_eq!(rows.built_bytes(), (CHUNK_FRAMES + v) * 4, "{longest}");
            assert_eq!(Rows::from(&rows).overlap(), Some(v));
        }
    }

    #[test]
    fn columns_past_the_values_are_refused() {
        let v = columns(10, 2);
        assert!(ChunkedRows::new(Box::new(v.clone()), 10, vec![2], vec![1.0]).is_none());
        assert!(ChunkedRows::new(Box::new(v.clone()), 10, vec![1], vec![]).is_none());
        assert!(ChunkedRows::new(Box::new(v), 10, vec![1, 0], vec![1.0, 2.0]).is_some());
    }
}
