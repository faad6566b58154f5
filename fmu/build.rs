//! Generates the FMI 2.0 bindings: bindgen over the official headers in
//! `include/` (FMI 2.0.4, 2-Clause BSD, as shipped by the `fmi-sys` crate),
//! written into `OUT_DIR` and included by `src/fmi2.rs`. Only types and
//! `#define` constants are generated: the functions are ours to define, and
//! every one is checked against its `fmi2…TYPE` at compile time.
//!
//! bindgen needs libclang (Debian: `apt-get install libclang-dev`).

use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=include/fmi2Functions.h");
    println!("cargo:rerun-if-changed=include/fmi2FunctionTypes.h");
    println!("cargo:rerun-if-changed=include/fmi2TypesPlatform.h");
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    let bindings = bindgen::Builder::default()
        .header("include/fmi2Functions.h")
        .allowlist_type("fmi2.*")
        .allowlist_var("fmi2.*")
        .prepend_enum_name(false)
        .generate_comments(false)
        .formatter(bindgen::Formatter::None)
        .generate()
        .unwrap_or_else(|e| {
            panic!("bindgen over include/fmi2Functions.h failed ({e}); is libclang installed (apt-get install libclang-dev)?")
        });
    bindings
        .write_to_file(out.join("fmi2.rs"))
        .expect("writing the FMI 2.0 bindings into OUT_DIR");
}
