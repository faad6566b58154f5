//! The host's modules form layers with no import cycles: each module's
//! `crate::` imports name only modules of earlier layers.

use std::collections::BTreeSet;
use std::path::Path;

/// The layers, lowest first; modules of one layer may not import each
/// other either.
const LAYERS: &[&[&str]] = &[
    &["error", "number"],
    &["output", "plot"],
    &["models"],
    &["learning"],
    &["link"],
    &["cli"],
    &["commands"],
];

fn layer_of(module: &str) -> usize {
    LAYERS
        .iter()
        .position(|l| l.contains(&module))
        .unwrap_or_else(|| panic!("module {module} is in no layer"))
}

/// The `crate::NAME` modules a source file (or directory) refers to.
fn imports(path: &Path) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut files = vec![path.to_path_buf()];
    if path.is_dir() {
        files = std::fs::read_dir(path)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "rs"))
            .collect();
    }
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        for (i, _) in text.match_indices("crate::") {
            let rest = &text[i + "crate::".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.insert(name);
            }
        }
    }
    out
}

#[test]
fn modules_import_only_from_lower_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    for layer in LAYERS {
        for module in *layer {
            let file = src.join(format!("{module}.rs"));
            let dir = src.join(module);
            assert!(file.is_file() || dir.is_dir(), "no module {module}");
            let mut found = if file.is_file() {
                imports(&file)
            } else {
                BTreeSet::new()
            };
            if dir.is_dir() {
                found.extend(imports(&dir));
            }
            for name in found {
                // Items of lib.rs itself (re-exports, macros).
                if !LAYERS.iter().any(|l| l.contains(&name.as_str())) {
                    continue;
                }
                if name == *module {
                    continue;
                }
                assert!(
                    layer_of(&name) < layer_of(module),
                    "{module} imports crate::{name}, which is not below it"
                );
            }
        }
    }
}
