//! Build script shared by every crate whose binaries or tests link libtorch (through tch).
//!
//! torch-sys puts an rpath on its own build artefacts only, so without this our binaries would
//! need `LD_LIBRARY_PATH`. `LIBTORCH` comes from `.cargo/config.toml` (`<repo>/libtorch`, filled by
//! `deploy/libtorch.sh`) or from the user's environment. The path is canonicalised so that a
//! `libtorch` symlink to a pip-installed torch (the CUDA opt-in) resolves to the real folder, where
//! the CUDA libraries' own `$ORIGIN`-relative paths work.
//!
//! The run path is relative to the binary (`$ORIGIN/…`), not absolute: a moved checkout, or a
//! copied `target/release` beside its `libtorch`, still runs. Binaries live in
//! `<target>/<profile>/` and tests in `<target>/<profile>/deps/`, so both depths are given. Only
//! when libtorch and the target folder share no ancestor (a libtorch elsewhere on the system) is
//! the absolute path used.
use std::env;
use std::path::{Component, Path, PathBuf};

/// `to` relative to `from` (both absolute, canonical), or None when they share no ancestor
/// below the root.
fn relative(from: &Path, to: &Path) -> Option<PathBuf> {
    let (f, t): (Vec<Component>, Vec<Component>) =
        (from.components().collect(), to.components().collect());
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    if common <= 1 {
        return None;
    }
    let mut rel = PathBuf::new();
    for _ in common..f.len() {
        rel.push("..");
    }
    for c in &t[common..] {
        rel.push(c.as_os_str());
    }
    Some(rel)
}

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    println!("cargo:rerun-if-changed=../deploy/rpath.rs");
    let Ok(dir) = env::var("LIBTORCH") else {
        println!(
            "cargo:warning=LIBTORCH is not set: binaries get no rpath to libtorch; run deploy/libtorch.sh"
        );
        return;
    };
    let lib = PathBuf::from(dir).join("lib");
    let Ok(lib) = lib.canonicalize() else {
        // torch-sys fails with its own message in this case; ours says what to do.
        println!(
            "cargo:warning=libtorch not found at {}: run deploy/libtorch.sh",
            lib.display()
        );
        return;
    };
    println!("cargo:rerun-if-changed={}", lib.display());
    // OUT_DIR is <target>/<profile>/build/<crate>-<hash>/out.
    let profile = env::var("OUT_DIR")
        .ok()
        .and_then(|out| PathBuf::from(out).ancestors().nth(3)?.canonicalize().ok());
    match profile.as_deref().and_then(|p| relative(p, &lib)) {
        Some(rel) => {
            let rel = rel.display();
            println!("cargo:rustc-link-arg=-Wl,-rpath,$ORIGIN/{rel}");
            println!("cargo:rustc-link-arg=-Wl,-rpath,$ORIGIN/../{rel}");
        }
        None => println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display()),
    }
    if lib.join("libtorch_cuda.so").exists() {
        // Nothing in our code names a symbol of libtorch_cuda.so, so the linker's --as-needed would
        // drop it and CUDA would silently be unavailable. Keep it.
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed,-ltorch_cuda,--as-needed");
    }
}
