//! Builds the C shim over libsumo (csrc/) with `cc`, generates its Rust bindings with `bindgen` and
//! links libsumocpp (or libtracicpp with the `traci` feature) from the eclipse-sumo wheel.
//!
//! SUMO_HOME is taken from the environment, else from the project's virtual environment
//! (`<workspace>/.venv/lib/python3*/site-packages/sumo`), else from `python3 -c 'import sumo'`.

use std::env;
use std::path::{Path, PathBuf};
use std::process::Command;

fn is_sumo_home(p: &Path) -> bool {
    p.join("include/libsumo/libsumo.h").is_file() && p.join("lib64").is_dir()
}

fn from_venv(workspace: &Path) -> Option<PathBuf> {
    let lib = workspace.join(".venv/lib");
    let mut candidates: Vec<PathBuf> = std::fs::read_dir(&lib)
        .ok()?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("python3"))
        })
        .map(|p| p.join("site-packages/sumo"))
        .filter(|p| is_sumo_home(p))
        .collect();
    candidates.sort();
    candidates.pop()
}

fn from_python(workspace: &Path) -> Option<PathBuf> {
    let venv_python = workspace.join(".venv/bin/python");
    let pythons = [venv_python, PathBuf::from("python3")];
    pythons.iter().find_map(|py| {
        let out = Command::new(py)
            .args(["-c", "import sumo; print(sumo.SUMO_HOME)"])
            .output()
            .ok()?;
        let home = PathBuf::from(String::from_utf8(out.stdout).ok()?.trim());
        (out.status.success() && is_sumo_home(&home)).then_some(home)
    })
}

fn find_sumo_home(workspace: &Path) -> PathBuf {
    if let Some(env_home) = env::var_os("SUMO_HOME").map(PathBuf::from) {
        if is_sumo_home(&env_home) {
            return env_home;
        }
        println!(
            "cargo:warning=SUMO_HOME={} has no include/libsumo/libsumo.h and lib64/; looking in .venv",
            env_home.display()
        );
    }
    if let Some(home) = from_venv(workspace).or_else(|| from_python(workspace)) {
        return home;
    }
    panic!(
        "\n\nleadpredict-sumo needs SUMO (libsumo headers and libsumocpp.so) and did not find it.\n\
         Either install the pinned wheel into the project's virtual environment:\n\
         \n    python3 -m venv .venv && .venv/bin/pip install -r tests/python/requirements.txt\n\
         \nor point SUMO_HOME to a SUMO installation with include/libsumo/ and lib64/libsumocpp.so.\n\
         (bindgen also needs libclang: apt-get install libclang-dev)\n"
    );
}

fn main() {
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let workspace = manifest.parent().unwrap().to_path_buf();
    println!("cargo:rerun-if-env-changed=SUMO_HOME");
    println!("cargo:rerun-if-changed=csrc/lp_sumo.h");
    println!("cargo:rerun-if-changed=csrc/lp_sumo.cpp");

    let sumo_home = find_sumo_home(&workspace);
    let traci = env::var_os("CARGO_FEATURE_TRACI").is_some();
    let include = sumo_home.join("include");
    let lib64 = sumo_home.join("lib64");

    let mut build = cc::Build::new();
    build
        .cpp(true)
        .std("c++17")
        .include(&include)
        .include(manifest.join("csrc"))
        .file(manifest.join("csrc/lp_sumo.cpp"))
        .warnings(false);
    if traci {
        build.define("LP_USE_TRACI", None);
    }
    build.compile("lp_sumo_shim");

    let bindings = bindgen::Builder::default()
        .header(manifest.join("csrc/lp_sumo.h").to_string_lossy())
        .allowlist_function("lp_.*")
        .allowlist_var("LP_.*")
        .parse_callbacks(Box::new(bindgen::CargoCallbacks::new()))
        .generate()
        .expect("bindgen failed on csrc/lp_sumo.h (is libclang installed? apt-get install libclang-dev)");
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    bindings
        .write_to_file(out.join("bindings.rs"))
        .expect("cannot write bindings.rs");

    let lib = if traci { "tracicpp" } else { "sumocpp" };
    println!("cargo:rustc-link-search=native={}", lib64.display());
    println!("cargo:rustc-link-lib=dylib={lib}");
    // The wheel's libraries find their bundled dependencies through their own rpath.
    println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib64.display());
    println!(
        "cargo:rustc-env=LEADPREDICT_SUMO_HOME={}",
        sumo_home.display()
    );
}
