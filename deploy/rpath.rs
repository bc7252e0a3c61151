//! Build script shared by every crate whose binaries or tests link libtorch (through tch).
//!
//! torch-sys puts an rpath on its own build artefacts only, so without this our binaries would
//! need `LD_LIBRARY_PATH`. `LIBTORCH` comes from `.cargo/config.toml` (`<repo>/libtorch`, filled by
//! `deploy/libtorch.sh`) or from the user's environment. The path is canonicalised so that a
//! `libtorch` symlink to a pip-installed torch (the CUDA opt-in) resolves to the real folder, where
//! the CUDA libraries' own `$ORIGIN`-relative paths work.
use std::env;
use std::path::PathBuf;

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
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    if lib.join("libtorch_cuda.so").exists() {
        // Nothing in our code names a symbol of libtorch_cuda.so, so the linker's --as-needed would
        // drop it and CUDA would silently be unavailable. Keep it.
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed,-ltorch_cuda,--as-needed");
    }
}
