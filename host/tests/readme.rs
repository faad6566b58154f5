//! The README's command examples (```console blocks), run and compared
//! with trycmd: `[..]` in a line and `...` lines stand for what varies.
//! A figure the README prints that the binary no longer prints fails here.

#[test]
fn readme_examples_match_the_binary() {
    // From the repository root, as a user types them (`--model-file
    // models/…`).
    std::env::set_current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/..")).unwrap();
    trycmd::TestCases::new()
        .register_bin("mintime", trycmd::cargo::cargo_bin!("mintime"))
        .case("README.md");
}
