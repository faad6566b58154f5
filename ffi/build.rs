//! Gives `libmintime.so` its SONAME, from the package version.
//!
//! Rule (ffi/README.md, "Versions"): the SONAME names the part of the
//! version within which releases keep the ABI, as Cargo's compatibility
//! rule does for the Rust API: `libmintime.so.MAJOR` from 1.0 on, and
//! `libmintime.so.0.MINOR` before (0.2.x is `libmintime.so.0.2`). A change
//! that breaks the ABI bumps that part of the version.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let major = std::env::var("CARGO_PKG_VERSION_MAJOR").expect("CARGO_PKG_VERSION_MAJOR");
    let minor = std::env::var("CARGO_PKG_VERSION_MINOR").expect("CARGO_PKG_VERSION_MINOR");
    let abi = if major == "0" {
        format!("0.{minor}")
    } else {
        major
    };
    // ELF targets only: Mach-O and PE name their libraries otherwise.
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    let elf = [
        "linux",
        "android",
        "freebsd",
        "netbsd",
        "openbsd",
        "dragonfly",
        "solaris",
        "illumos",
    ];
    if elf.contains(&os.as_str()) {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libmintime.so.{abi}");
    }
}
