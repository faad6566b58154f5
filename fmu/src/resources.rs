//! An FMU's `resources/` folder, where a model file's FMUs carry the file
//! (`resources/model.toml`, [`MODEL_FILE`]): where the importer says the
//! folder is (FMI 2.0: a `file:` URI, `fmuResourceLocation`; FMI 3.0: a
//! path, `resourcePath`), and the model compiled from the file there, with
//! the same reader and compiler as every other front end
//! ([`mintime_modelfile::read`], [`mintime_modelfile::from_text`]).

use std::path::PathBuf;
use std::sync::Arc;

use mintime_core::registry::AnyModel;

use crate::model::Standard;

/// The model file's name inside `resources/`.
pub const MODEL_FILE: &str = "model.toml";

/// The folder an importer's resource location names. FMI 2.0 passes a URI
/// (`file:///tmp/x/resources`, `file:/tmp/x/resources`,
/// `file://localhost/…`, percent-encoded; on Windows `file:///C:/…`); a
/// plain path is taken as it is, as some importers pass one. FMI 3.0 passes
/// a path. An empty location is none.
pub fn directory(location: &str, standard: Standard) -> Result<Option<PathBuf>, String> {
    if location.is_empty() {
        return Ok(None);
    }
    let path = match (standard, location.strip_prefix("file:")) {
        (Standard::Fmi2, Some(rest)) => {
            let rest = match rest.strip_prefix("//") {
                // An authority: empty or `localhost` (this machine).
                Some(after) => match after.find('/') {
                    Some(0) => after,
                    Some(i) if after[..i].eq_ignore_ascii_case("localhost") => &after[i..],
                    _ => {
                        return Err(format!(
                            "fmuResourceLocation {location:?}: only file URIs of this machine are supported"
                        ))
                    }
                },
                None => rest,
            };
            let decoded = percent_decode(rest).ok_or_else(|| {
                format!("fmuResourceLocation {location:?}: a malformed %-escape or non-UTF-8 path")
            })?;
            // `/C:/…` is the drive path `C:/…`.
            let bytes = decoded.as_bytes();
            if cfg!(windows) && bytes.len() >= 3 && bytes[0] == b'/' && bytes[2] == b':' {
                decoded[1..].to_string()
            } else {
                decoded
            }
        }
        _ => location.to_string(),
    };
    Ok(Some(PathBuf::from(path)))
}

fn percent_decode(text: &str) -> Option<String> {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes.get(i + 1..i + 3)?;
            let hex = std::str::from_utf8(hex).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// A model file read from an FMU's resources: its model, and its text,
/// which the GUID covers.
pub type PackedModel = (&'static dyn AnyModel, Arc<str>);

/// The model of the model file in `folder`, or `None` when the folder holds
/// none. An unreadable or invalid file is an error naming file, line and
/// column.
pub fn model_file(folder: &std::path::Path) -> Result<Option<PackedModel>, String> {
    let path = folder.join(MODEL_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let text = mintime_modelfile::read(&path).map_err(|e| e.to_string())?;
    let entry = mintime_modelfile::from_text(&text, &path.display().to_string())
        .map_err(|e| e.to_string())?;
    Ok(Some((entry, text.into())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resource_locations() {
        let fmi2 = |l: &str| directory(l, Standard::Fmi2);
        assert_eq!(fmi2("").unwrap(), None);
        assert_eq!(
            fmi2("file:///tmp/a%20b/resources").unwrap(),
            Some(PathBuf::from("/tmp/a b/resources"))
        );
        assert_eq!(
            fmi2("file:/tmp/x/").unwrap(),
            Some(PathBuf::from("/tmp/x/"))
        );
        assert_eq!(
            fmi2("file://localhost/tmp/x").unwrap(),
            Some(PathBuf::from("/tmp/x"))
        );
        assert_eq!(
            fmi2("/tmp/plain").unwrap(),
            Some(PathBuf::from("/tmp/plain"))
        );
        assert!(fmi2("file://server/share/x")
            .unwrap_err()
            .contains("this machine"));
        assert!(fmi2("file:///tmp/%zz").unwrap_err().contains("%-escape"));
        assert!(fmi2("file:///tmp/%ff").unwrap_err().contains("non-UTF-8"));
        // FMI 3.0: a path, `%` and all.
        assert_eq!(
            directory("/tmp/50%25/", Standard::Fmi3).unwrap(),
            Some(PathBuf::from("/tmp/50%25/"))
        );
    }
}
