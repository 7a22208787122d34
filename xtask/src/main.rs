//! Project tasks: `cargo run -p xtask -- <task>`.
//!
//! - `fmu [--portable]`: builds the FMU library in release mode, checks that
//!   `modelDescription/*.xml` agree with the variable tables, and packs `<target>/fmu/Truck.fmu`
//!   and `<target>/fmu/LeadFollower.fmu` (`<target>` is `$CARGO_TARGET_DIR` or `target/`).
//!   `--portable` packs a library linked against glibc 2.17 instead of the build machine's, built
//!   with `cargo zigbuild` (needs `cargo install cargo-zigbuild` and `pip install ziglang`).
//! - `model-description`: regenerates `modelDescription/*.xml` from the variable tables.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};
use xtask::{pack, target_dir, workspace_root, MODELS};

/// The target of `--portable`: x86-64 Linux with the glibc 2.17 symbol versions (CentOS 7 era).
const PORTABLE_TARGET: &str = "x86_64-unknown-linux-gnu.2.17";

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

/// Builds the FMU library with zig as the linker against an old glibc; returns its path.
fn build_portable(root: &Path, target: &Path) -> Result<PathBuf> {
    run(cargo().current_dir(root).args([
        "zigbuild",
        "--release",
        "-p",
        "leadpredict-fmu",
        "--lib",
        "--target",
        PORTABLE_TARGET,
    ]))
    .context("the portable build needs `cargo install cargo-zigbuild` and `pip install ziglang`")?;
    // cargo-zigbuild strips the glibc suffix from the target directory name.
    let triple = PORTABLE_TARGET
        .split_once(".2")
        .map_or(PORTABLE_TARGET, |(t, _)| t);
    Ok(target
        .join(triple)
        .join("release")
        .join("libleadpredict_fmu.so"))
}

fn model_description_tool(target: &Path) -> PathBuf {
    target.join("release").join("fmu-model-description")
}

fn fmu(portable: bool) -> Result<()> {
    let root = workspace_root();
    let target = target_dir(&root);
    build_release(&root)?;
    let library = if portable {
        build_portable(&root, &target)?
    } else {
        target.join("release").join("libleadpredict_fmu.so")
    };
    let tool = model_description_tool(&target);
    run(Command::new(&tool)
        .arg("--check")
        .arg(root.join("modelDescription")))
    .context("modelDescription/*.xml and the variable tables disagree")?;
    let doc_dir = target.join("fmu").join("documentation");
    run(Command::new(&tool).arg("--doc").arg(&doc_dir))?;
    for model in MODELS {
        let doc_path = doc_dir.join(format!("{model}.html"));
        let doc =
            std::fs::read(&doc_path).with_context(|| format!("read {}", doc_path.display()))?;
        let out = target.join("fmu").join(format!("{model}.fmu"));
        pack(&root, model, &library, &doc, &out)?;
        println!("packed {} ({})", out.display(), library.display());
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
    let args: Vec<String> = std::env::args().skip(1).collect();
    let task = args.first().cloned().unwrap_or_default();
    let flags: Vec<&str> = args.iter().skip(1).map(String::as_str).collect();
    let result = match (task.as_str(), flags.as_slice()) {
        ("fmu", []) => fmu(false),
        ("fmu", ["--portable"]) => fmu(true),
        ("model-description", []) => model_description(),
        _ => {
            eprintln!("usage: cargo run -p xtask -- <fmu [--portable] | model-description>");
            std::process::exit(2);
        }
    };
    if let Err(e) = result {
        eprintln!("xtask {task}: {e:#}");
        std::process::exit(1);
    }
}
