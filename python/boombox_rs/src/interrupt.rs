//! Long batch calls that stay interruptible: the work runs in chunks with the GIL released, and
//! between chunks the main thread takes the GIL back and runs Python's signal handlers, so Ctrl-C
//! raises `KeyboardInterrupt` within a fraction of a second instead of after the whole batch.

use std::ops::Range;
use std::time::{Duration, Instant};

use pyo3::prelude::*;

/// How long one chunk should take: signals are checked at least this often (and well within a
/// second as long as one item takes less than that).
const CHUNK_TIME: Duration = Duration::from_millis(200);

/// The next chunk size after `items` took `took`: grow while chunks are quick, shrink to fit
/// [`CHUNK_TIME`] when slow, never below `min`.
fn next_chunk(items: usize, took: Duration, min: usize) -> usize {
    let next = if took < CHUNK_TIME / 2 {
        items.saturating_mul(2)
    } else {
        let scaled = items as f64 * CHUNK_TIME.as_secs_f64() / took.as_secs_f64().max(1e-9);
        (scaled as usize).min(items)
    };
    next.max(min)
}

/// Runs `work` over consecutive ranges covering `0..n` in order, each with the GIL released,
/// starting with `min` items and sizing later ranges so that each takes about [`CHUNK_TIME`]
/// (but never fewer than `min` items: one per core keeps a parallel batch parallel).
/// After every range pending signals are handled: a `KeyboardInterrupt` (or any exception a
/// signal handler raises) stops the loop and is returned. An error from `work` stops it too and
/// is mapped with `to_py`.
pub fn chunked<E: Send>(
    py: Python<'_>,
    n: usize,
    min: usize,
    mut work: impl FnMut(Range<usize>) -> Result<(), E> + Send,
    to_py: impl Fn(E) -> PyErr,
) -> PyResult<()> {
    let mut start = 0;
    let min = min.max(1);
    let mut chunk = min;
    while start < n {
        let end = start.saturating_add(chunk).min(n);
        let began = Instant::now();
        py.detach(|| work(start..end)).map_err(&to_py)?;
        py.check_signals()?;
        chunk = next_chunk(end - start, began.elapsed(), min);
        start = end;
    }
    Ok(())
}

/// The smallest chunk of a parallel batch: one item per core.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_grow_when_quick_and_shrink_to_the_target_when_slow() {
        assert_eq!(next_chunk(4, Duration::from_millis(1), 1), 8);
        assert_eq!(next_chunk(100, CHUNK_TIME * 2, 1), 50);
        assert_eq!(next_chunk(1, Duration::from_secs(10), 1), 1);
        assert_eq!(next_chunk(10, CHUNK_TIME, 1), 10);
        assert_eq!(next_chunk(8, Duration::from_secs(10), 4), 4);
    }
}
