//! Project tasks: `cargo run -p xtask -- <task>`.
//!
//! - `fmu`: builds the FMU library in release mode, checks that `modelDescription/*.xml` agree
//!   with the variable tables, and packs `<target>/fmu/Truck.fmu` and `<target>/fmu/LeadFollower.fmu`
//!   (`<target>` is `$CARGO_TARGET_DIR` or `target/`).
//! - `model-description`: regenerates `modelDescription/*.xml` from the variable tables.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};

const MODELS: [&str; 2] = ["Truck", "LeadFollower"];
/// Road profiles bundled in every FMU's resources/ (the first is the default road_file).
const RESOURCES: [&str; 3] = [
    "scenarios/roads/vecto301_long_haul_10m.csv",
    "scenarios/roads/vecto301_regional_delivery_10m.csv",
    "scenarios/roads/LICENSE_VECTO_EUPL.txt",
];

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

fn target_dir(root: &Path) -> PathBuf {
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

fn run(cmd: &mut Command) -> Result<()> {
    let status = cmd
        .status()
        .with_context(|| format!("cannot run {cmd:?}"))?;
    if !status.success() {
        bail!("{cmd:?} failed with {status}");
    }
    Ok(())
}

fn cargo() -> Command {
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
}

fn build_release(root: &Path) -> Result<()> {
    run(cargo()
        .current_dir(root)
        .args(["build", "--release", "-p", "leadpredict-fmu"]))
}

fn model_description_tool(target: &Path) -> PathBuf {
    target.join("release").join("fmu-model-description")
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

fn pack(root: &Path, target: &Path, doc_dir: &Path, model: &str) -> Result<PathBuf> {
    let out_dir = target.join("fmu");
    std::fs::create_dir_all(&out_dir)?;
    let out = out_dir.join(format!("{model}.fmu"));
    let file = std::fs::File::create(&out).with_context(|| format!("create {}", out.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let read = |p: &Path| std::fs::read(p).with_context(|| format!("read {}", p.display()));

    add_file(
        &mut zip,
        "modelDescription.xml",
        &read(&root.join("modelDescription").join(format!("{model}.xml")))?,
        false,
    )?;
    let library = target.join("release").join("libleadpredict_fmu.so");
    add_file(
        &mut zip,
        &format!("binaries/linux64/{model}.so"),
        &read(&library)?,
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
        &read(&doc_dir.join(format!("{model}.html")))?,
        false,
    )?;
    zip.finish()?;
    Ok(out)
}

fn fmu() -> Result<()> {
    let root = workspace_root();
    let target = target_dir(&root);
    build_release(&root)?;
    let tool = model_description_tool(&target);
    run(Command::new(&tool)
        .arg("--check")
        .arg(root.join("modelDescription")))
    .context("modelDescription/*.xml and the variable tables disagree")?;
    let doc_dir = target.join("fmu").join("documentation");
    run(Command::new(&tool).arg("--doc").arg(&doc_dir))?;
    for model in MODELS {
        let out = pack(&root, &target, &doc_dir, model)?;
        println!("packed {}", out.display());
    }
    Ok(())
}

fn model_description() -> Result<()> {
    let root = workspace_root();
    run(cargo()
        .current_dir(&root)
        .args([
            "run",
            "-q",
            "-p",
            "leadpredict-fmu",
            "--bin",
            "fmu-model-description",
            "--",
        ])
        .arg(root.join("modelDescription")))
}

fn main() {
    let task = std::env::args().nth(1).unwrap_or_default();
    let result = match task.as_str() {
        "fmu" => fmu(),
        "model-description" => model_description(),
        _ => {
            eprintln!("usage: cargo run -p xtask -- <fmu | model-description>");
            std::process::exit(2);
        }
    };
    if let Err(e) = result {
        eprintln!("xtask {task}: {e:#}");
        std::process::exit(1);
    }
}
