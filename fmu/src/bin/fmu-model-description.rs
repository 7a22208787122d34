//! Writes `<dir>/<Model>.xml` for every model from its variable table (default dir:
//! `modelDescription`); `--check` only reports committed files that differ; `--doc` writes
//! `<dir>/<Model>.html` (the FMU's documentation/index.html) instead.

use std::path::PathBuf;

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let check = args.iter().any(|a| a == "--check");
    let doc = args.iter().any(|a| a == "--doc");
    args.retain(|a| !a.starts_with("--"));
    let dir = PathBuf::from(
        args.first()
            .map(String::as_str)
            .unwrap_or("modelDescription"),
    );
    let mut stale = Vec::new();
    for def in leadpredict_fmu::models() {
        if let Err(e) = def.check() {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
        let (path, text) = if doc {
            (
                dir.join(format!("{}.html", def.model_name)),
                leadpredict_fmu::doc::html(def),
            )
        } else {
            (
                dir.join(format!("{}.xml", def.model_name)),
                leadpredict_fmu::xml::model_description(def),
            )
        };
        if check {
            if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
                stale.push(path.display().to_string());
            }
        } else if let Err(e) =
            std::fs::create_dir_all(&dir).and_then(|_| std::fs::write(&path, text))
        {
            eprintln!("error: {}: {e}", path.display());
            std::process::exit(1);
        } else {
            println!("wrote {}", path.display());
        }
    }
    if !stale.is_empty() {
        eprintln!(
            "error: out of date with the variable tables (regenerate with `cargo run -p xtask -- model-description`): {}",
            stale.join(", ")
        );
        std::process::exit(1);
    }
}
