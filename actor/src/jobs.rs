//! Running independent episodes on several threads with results identical to one thread:
//! [`parallel_map`] hands out indices in order and gives the results back in index order.
use std::num::NonZeroUsize;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::thread;

/// The default number of jobs: the cores available to this process (1 if unknown).
pub fn available_jobs() -> NonZeroUsize {
    thread::available_parallelism().unwrap_or(NonZeroUsize::MIN)
}

/// Computes `work(&mut state, i)` for every `i` in `0..n` on up to `jobs` threads, each with
/// its own `state` made by `init` (an environment, a policy), and returns the results in index
/// order. `done(i, &result)` runs on the calling thread in index order, as soon as the results
/// up to `i` are in (progress lines, per-episode output), so its output does not depend on
/// `jobs` either. Indices are handed out one at a time from a shared counter, so a thread that
/// finishes early takes the next. The first error (of `init` or `work`) stops the handing out
/// and is returned once the running items have finished.
pub fn parallel_map<S, T, E>(
    n: usize,
    jobs: NonZeroUsize,
    init: impl Fn() -> Result<S, E> + Sync,
    work: impl Fn(&mut S, usize) -> Result<T, E> + Sync,
    mut done: impl FnMut(usize, &T),
) -> Result<Vec<T>, E>
where
    T: Send,
    E: Send,
{
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<Result<(usize, T), E>>();
    thread::scope(|scope| {
        for _ in 0..jobs.get().min(n) {
            let (tx, next, init, work) = (tx.clone(), &next, &init, &work);
            scope.spawn(move || {
                let mut state = match init() {
                    Ok(s) => s,
                    Err(e) => {
                        next.store(n, Ordering::Relaxed);
                        let _ = tx.send(Err(e));
                        return;
                    }
                };
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        return;
                    }
                    let r = work(&mut state, i);
                    if r.is_err() {
                        next.store(n, Ordering::Relaxed);
                    }
                    // The receiver lives until every sender is gone.
                    let _ = tx.send(r.map(|t| (i, t)));
                }
            });
        }
        drop(tx);
        let mut pending: Vec<Option<T>> = (0..n).map(|_| None).collect();
        let mut results = Vec::with_capacity(n);
        let mut error = None;
        for message in rx {
            match message {
                Ok((i, t)) => pending[i] = Some(t),
                Err(e) => {
                    error.get_or_insert(e);
                }
            }
            while let Some(t) = pending.get_mut(results.len()).and_then(Option::take) {
                done(results.len(), &t);
                results.push(t);
            }
        }
        match error {
            Some(e) => Err(e),
            None => Ok(results),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jobs(n: usize) -> NonZeroUsize {
        NonZeroUsize::new(n).unwrap()
    }

    #[test]
    fn results_and_callbacks_come_in_index_order_for_any_jobs() {
        for j in [1, 2, 3, 8] {
            let mut seen = Vec::new();
            let out = parallel_map(
                20,
                jobs(j),
                || Ok::<_, ()>(0u32),
                |count, i| {
                    *count += 1;
                    // Later indices finish sooner, so completion order differs from index order.
                    thread::sleep(std::time::Duration::from_micros(((20 - i) * 50) as u64));
                    Ok(i * i)
                },
                |i, t| seen.push((i, *t)),
            )
            .unwrap();
            assert_eq!(out, (0..20).map(|i| i * i).collect::<Vec<_>>());
            assert_eq!(seen, (0..20).map(|i| (i, i * i)).collect::<Vec<_>>());
        }
    }

    #[test]
    fn an_error_of_a_worker_is_returned() {
        for j in [1, 2, 4] {
            let r = parallel_map(
                10,
                jobs(j),
                || Ok(()),
                |_, i| {
                    if i == 3 {
                        Err(format!("item {i}"))
                    } else {
                        Ok(i)
                    }
                },
                |_, _| {},
            );
            assert_eq!(r, Err("item 3".to_string()));
            let r = parallel_map(
                10,
                jobs(j),
                || Err::<(), _>("no state".to_string()),
                |_, i| Ok(i),
                |_, _| {},
            );
            assert_eq!(r, Err("no state".to_string()));
        }
    }

    #[test]
    fn nothing_to_do_gives_nothing() {
        let r = parallel_map(0, jobs(4), || Ok::<_, ()>(()), |_, i| Ok(i), |_, _| {});
        assert_eq!(r, Ok(vec![]));
    }
}
