//! Packing an FMU: `modelDescription.xml` (from the model's table, FMI 2.0
//! or 3.0) and the shared library as
//! `binaries/<platform>/<modelIdentifier>.so` (FMI 2.0 platform names such
//! as `linux64`, FMI 3.0 platform tuples such as `x86_64-linux`), in a zip
//! archive with stored (uncompressed) entries and fixed timestamps, so that
//! the same build packs to the same bytes.

use std::io::{self, Write};
use std::path::Path;

use crate::model::{ModelInfo, Standard};
use crate::xml::{model_description, model_description3};

/// The FMI 2.0 platform directory of this build (`linux64`, …).
pub fn platform() -> Option<&'static str> {
    match (std::env::consts::OS, std::env::consts::ARCH) {
        ("linux", "x86_64") => Some("linux64"),
        ("linux", "x86") => Some("linux32"),
        ("windows", "x86_64") => Some("win64"),
        ("macos", _) => Some("darwin64"),
        _ => None,
    }
}

/// The FMI 3.0 platform tuple of an FMI 2.0 platform folder (`linux64` →
/// `x86_64-linux`, `win64` → `x86_64-windows`).
pub fn platform3(platform: &str) -> &str {
    match platform {
        "linux64" => "x86_64-linux",
        "linux32" => "x86-linux",
        "win64" => "x86_64-windows",
        "win32" => "x86-windows",
        "darwin64" => "x86_64-darwin",
        other => other,
    }
}

/// The shared-library extension of this build.
pub fn library_extension() -> &'static str {
    std::env::consts::DLL_EXTENSION
}

/// CRC-32 (IEEE 802.3), as zip needs it.
pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// Writes a zip archive of `(name, contents)` entries, stored, dated
/// 1980-01-01.
pub fn write_zip(out: &mut impl Write, entries: &[(String, Vec<u8>)]) -> io::Result<()> {
    let too_big = || io::Error::new(io::ErrorKind::InvalidInput, "zip entry over 4 GiB");
    let mut central = Vec::new();
    let mut offset = 0u32;
    for (name, data) in entries {
        let size = u32::try_from(data.len()).map_err(|_| too_big())?;
        let crc = crc32(data);
        let name_len = u16::try_from(name.len()).map_err(|_| too_big())?;
        // Version 2.0, no flags, stored, time 00:00, date 1980-01-01.
        let common = |h: &mut Vec<u8>| {
            h.extend_from_slice(&20u16.to_le_bytes());
            h.extend_from_slice(&0u16.to_le_bytes());
            h.extend_from_slice(&0u16.to_le_bytes());
            h.extend_from_slice(&0u16.to_le_bytes());
            h.extend_from_slice(&0x21u16.to_le_bytes());
            h.extend_from_slice(&crc.to_le_bytes());
            h.extend_from_slice(&size.to_le_bytes());
            h.extend_from_slice(&size.to_le_bytes());
            h.extend_from_slice(&name_len.to_le_bytes());
            h.extend_from_slice(&0u16.to_le_bytes());
        };
        let mut local = Vec::new();
        local.extend_from_slice(&0x0403_4b50u32.to_le_bytes());
        common(&mut local);
        local.extend_from_slice(name.as_bytes());
        out.write_all(&local)?;
        out.write_all(data)?;
        central.extend_from_slice(&0x0201_4b50u32.to_le_bytes());
        central.extend_from_slice(&0x031eu16.to_le_bytes()); // made by: Unix, 3.0
        common(&mut central);
        central.extend_from_slice(&0u16.to_le_bytes()); // comment
        central.extend_from_slice(&0u16.to_le_bytes()); // disk
        central.extend_from_slice(&0u16.to_le_bytes()); // internal attributes
        let mode: u32 = if name.ends_with(".so") || name.ends_with(".dylib") {
            0o100755
        } else {
            0o100644
        };
        central.extend_from_slice(&(mode << 16).to_le_bytes());
        central.extend_from_slice(&offset.to_le_bytes());
        central.extend_from_slice(name.as_bytes());
        offset = offset
            .checked_add(u32::try_from(local.len() + data.len()).map_err(|_| too_big())?)
            .ok_or_else(too_big)?;
    }
    let count = u16::try_from(entries.len()).map_err(|_| too_big())?;
    let central_len = u32::try_from(central.len()).map_err(|_| too_big())?;
    out.write_all(&central)?;
    let mut end = Vec::new();
    end.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    end.extend_from_slice(&0u16.to_le_bytes());
    end.extend_from_slice(&0u16.to_le_bytes());
    end.extend_from_slice(&count.to_le_bytes());
    end.extend_from_slice(&count.to_le_bytes());
    end.extend_from_slice(&central_len.to_le_bytes());
    end.extend_from_slice(&offset.to_le_bytes());
    end.extend_from_slice(&0u16.to_le_bytes());
    out.write_all(&end)
}

/// One of an FMU's binaries: its FMI platform folder (`linux64`,
/// `win64`), the file extension there (`so`, `dll`) and the shared library.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Binary {
    /// The folder under `binaries/`.
    pub platform: &'static str,
    /// The library's extension in it.
    pub extension: &'static str,
    /// The library.
    pub path: std::path::PathBuf,
}

/// The Rust target the Windows DLLs are cross-compiled for (mingw-w64).
pub const WINDOWS_TARGET: &str = "x86_64-pc-windows-gnu";

/// The entries of an FMU: the description, one binary per platform, a
/// model file's FMU its file (`resources/model.toml`), and a short
/// documentation page.
pub fn fmu_entries(
    info: &ModelInfo,
    standard: Standard,
    libraries: &[(&str, &str, Vec<u8>)],
) -> Vec<(String, Vec<u8>)> {
    let version = match standard {
        Standard::Fmi2 => "2.0",
        Standard::Fmi3 => "3.0",
    };
    let doc = format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{id}</title></head><body>\n<h1>{id}</h1>\n<p>{desc}</p>\n<p>FMI {version} co-simulation FMU built by mintime-fmu {ver}; see fmu/README.md of mintime.</p>\n</body></html>\n",
        id = info.identifier,
        desc = crate::xml::escape(&info.description),
        ver = env!("CARGO_PKG_VERSION"),
    );
    let description = match standard {
        Standard::Fmi2 => model_description(info),
        Standard::Fmi3 => model_description3(info),
    };
    let mut entries = vec![("modelDescription.xml".into(), description.into_bytes())];
    for (platform, extension, bytes) in libraries {
        let platform = match standard {
            Standard::Fmi2 => platform,
            Standard::Fmi3 => platform3(platform),
        };
        entries.push((
            format!("binaries/{platform}/{}.{extension}", info.identifier),
            bytes.clone(),
        ));
    }
    if let Some(text) = &info.model_file {
        entries.push((
            format!("resources/{}", crate::resources::MODEL_FILE),
            text.as_bytes().to_vec(),
        ));
    }
    entries.push(("documentation/index.html".into(), doc.into_bytes()));
    entries
}

/// This build's own binary: the shared library at `path`.
pub fn native(path: &Path) -> io::Result<Binary> {
    let platform = platform().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::Unsupported,
            "no FMI platform name for this build",
        )
    })?;
    Ok(Binary {
        platform,
        extension: library_extension(),
        path: path.to_path_buf(),
    })
}

/// Packs `info` as an FMI `standard` FMU with its `binaries` (one per
/// platform) into `out`.
pub fn write_fmu(
    info: &ModelInfo,
    standard: Standard,
    binaries: &[Binary],
    out: &Path,
) -> io::Result<()> {
    info.table.check().map_err(|e| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: {e}", info.identifier),
        )
    })?;
    let mut libraries = Vec::new();
    for b in binaries {
        libraries.push((b.platform, b.extension, std::fs::read(&b.path)?));
    }
    let mut bytes = Vec::new();
    write_zip(&mut bytes, &fmu_entries(info, standard, &libraries))?;
    let tmp = out.with_extension("fmu.tmp");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_and_zip_layout() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        let mut z = Vec::new();
        write_zip(
            &mut z,
            &[
                ("a.txt".into(), b"hello".to_vec()),
                ("b/c.so".into(), vec![0; 3]),
            ],
        )
        .unwrap();
        assert_eq!(&z[..4], &[0x50, 0x4b, 0x03, 0x04]);
        let end = &z[z.len() - 22..];
        assert_eq!(&end[..4], &[0x50, 0x4b, 0x05, 0x06]);
        assert_eq!(u16::from_le_bytes([end[10], end[11]]), 2);
    }
}
