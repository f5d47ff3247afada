//! Gives the cdylib the SONAME `libbtvol.so.<major>` (ELF platforms), so programs linked
//! against it record that name and an installed `libbtvol.so.0 -> libbtvol.so.0.x.y`
//! chain resolves as for any C library. CMake stages and installs those names
//! (CMakeLists.txt: `build/btvol-lib/`). `cargo build` alone leaves only
//! `target/*/libbtvol.so`: a program linked against it records `libbtvol.so.0` and needs
//! that name beside it at run time (link the staged or installed library instead).
fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if matches!(
        os.as_str(),
        "linux" | "android" | "freebsd" | "netbsd" | "openbsd" | "dragonfly" | "illumos"
    ) {
        let major = std::env::var("CARGO_PKG_VERSION_MAJOR").unwrap_or_else(|_| "0".into());
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libbtvol.so.{major}");
    }
}
