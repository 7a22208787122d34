//! FMU packing, shared by `cargo run -p xtask -- fmu` and the Rust FMU tests (which pack the
//! library their own build produced, so they never test a stale FMU).

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

/// The models packed into FMUs (the model identifiers).
pub const MODELS: [&str; 2] = ["Truck", "LeadFollower"];
/// Road profiles bundled in every FMU's resources/ (the first is the default road_file).
pub const RESOURCES: [&str; 3] = [
    "scenarios/roads/vecto301_long_haul_10m.csv",
    "scenarios/roads/vecto301_regional_delivery_10m.csv",
    "scenarios/roads/LICENSE_VECTO_EUPL.txt",
];

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

/// `$CARGO_TARGET_DIR` (relative to the workspace root) or `<root>/target`.
pub fn target_dir(root: &Path) -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) => {
            let d = PathBuf::from(d);
            if d.is_absolute() {
                d
            } else {
                root.join(d)
            }
        }
        None => root.join("target"),
    }
}

fn add_file(
    zip: &mut zip::ZipWriter<std::fs::File>,
    name: &str,
    bytes: &[u8],
    executable: bool,
) -> Result<()> {
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .unix_permissions(if executable { 0o755 } else { 0o644 });
    zip.start_file(name, options)
        .with_context(|| format!("zip entry {name}"))?;
    zip.write_all(bytes)?;
    Ok(())
}

/// Writes the FMU archive `out` of `model`: `<root>/modelDescription/<model>.xml`, the shared
/// `library` as `binaries/linux64/<model>.so`, the [`RESOURCES`] and `documentation_html` as
/// `documentation/index.html`.
pub fn pack(
    root: &Path,
    model: &str,
    library: &Path,
    documentation_html: &[u8],
    out: &Path,
) -> Result<()> {
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("create {}", dir.display()))?;
    }
    let file = std::fs::File::create(out).with_context(|| format!("create {}", out.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let read = |p: &Path| std::fs::read(p).with_context(|| format!("read {}", p.display()));

    add_file(
        &mut zip,
        "modelDescription.xml",
        &read(&root.join("modelDescription").join(format!("{model}.xml")))?,
        false,
    )?;
    add_file(
        &mut zip,
        &format!("binaries/linux64/{model}.so"),
        &read(library)?,
        true,
    )?;
    for res in RESOURCES {
        let path = root.join(res);
        let name = path
            .file_name()
            .expect("file")
            .to_string_lossy()
            .into_owned();
        add_file(&mut zip, &format!("resources/{name}"), &read(&path)?, false)?;
    }
    add_file(
        &mut zip,
        "documentation/index.html",
        documentation_html,
        false,
    )?;
    zip.finish()?;
    Ok(())
}
