//! An actor keeps its heap (issue 37's soak): after [`keep_heap`], an episode's worth of
//! buffers (many allocations, as rapier's fill makes) is served from the resident reserve, so
//! the resident set neither rises while they live nor falls when they are freed.
//!
//! Without `keep_heap` the same buffers raise the resident set by their size and glibc gives
//! them back when they are freed (the soak's 7–16 MiB spikes). On the main thread: a plain
//! `fn main`, not libtest's threads (see Cargo.toml).
use pour_actor::process::{HEAP_RESERVE, keep_heap};

/// This process's resident set, bytes.
fn rss() -> usize {
    let statm = std::fs::read_to_string("/proc/self/statm").expect("statm");
    let pages: usize = statm.split_whitespace().nth(1).unwrap().parse().unwrap();
    pages * 4096
}

/// `total` bytes in buffers of 1 KiB to 2 MiB, every page written, like an episode's.
fn episode(total: usize) -> Vec<Vec<u8>> {
    let mut bufs = Vec::new();
    let mut size = 1024;
    let mut held = 0;
    while held < total {
        let mut b = vec![0u8; size];
        for page in b.chunks_mut(4096) {
            page[0] = 1;
        }
        held += size;
        bufs.push(b);
        size = if size >= 2 << 20 { 1024 } else { size * 2 };
    }
    bufs
}

fn main() {
    if !cfg!(all(target_os = "linux", target_env = "gnu")) {
        println!("heap_kept: glibc only; skipped");
        return;
    }
    let mib = |b: usize| b as f64 / (1 << 20) as f64;
    let before = rss();
    keep_heap();
    let reserved = rss();
    assert!(
        reserved >= before + HEAP_RESERVE * 9 / 10,
        "the reserve is not resident: {:.1} → {:.1} MiB",
        mib(before),
        mib(reserved)
    );
    let work = HEAP_RESERVE / 2;
    for round in 0..5 {
        let bufs = episode(work);
        let during = rss();
        drop(bufs);
        let after = rss();
        println!(
            "round {round}: {:.1} MiB at the reserve, {:.1} with an episode's {:.1} MiB, {:.1} freed",
            mib(reserved),
            mib(during),
            mib(work),
            mib(after)
        );
        assert!(
            during < reserved + (2 << 20),
            "round {round}: the episode's buffers raised the resident set {:.1} → {:.1} MiB",
            mib(reserved),
            mib(during)
        );
        assert!(
            after + (2 << 20) > during,
            "round {round}: freeing them gave memory back: {:.1} → {:.1} MiB",
            mib(during),
            mib(after)
        );
    }
    println!("heap_kept: ok");
}
