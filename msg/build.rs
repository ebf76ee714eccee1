//! Generates the Rust message types from `msg/*.msg` (the ROS interface package in this
//! directory is the one source of truth), from the vendored Jazzy interfaces in
//! `ros_interfaces/<pkg>/msg/*.msg` (one module per package; the types `lib.rs` writes by hand
//! are skipped), and from `testdata/*.msg` the types the library's tests compile. See
//! `src/codegen.rs`.

#[path = "src/codegen.rs"]
#[allow(dead_code)]
mod codegen;

use std::path::{Path, PathBuf};

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    println!("cargo:rerun-if-changed=src/codegen.rs");
    generate_dir(
        &root.join("msg"),
        "formation_msgs",
        &out.join("formation_msgs.rs"),
    );
    for package in FOREIGN_PACKAGES {
        generate_dir(
            &root.join("ros_interfaces").join(package).join("msg"),
            package,
            &out.join(format!("ros_{package}.rs")),
        );
    }
    generate_dir(
        &root.join("testdata"),
        "formation_msgs_testdata",
        &out.join("testdata_msgs.rs"),
    );
}

/// The vendored packages (`ros_interfaces/`), each generated into `OUT_DIR/ros_<pkg>.rs`.
const FOREIGN_PACKAGES: &[&str] = &[
    "builtin_interfaces",
    "std_msgs",
    "geometry_msgs",
    "sensor_msgs",
    "visualization_msgs",
    "rosgraph_msgs",
    "rcl_interfaces",
    "tf2_msgs",
];

/// Types `src/lib.rs` writes by hand (with methods and derives of their own); still parsed.
const HAND_WRITTEN: &[&str] = &[
    "builtin_interfaces/Time",
    "std_msgs/Header",
    "rosgraph_msgs/Clock",
];

/// Parses every `.msg` file of `dir` as package `package` and writes the Rust code to `out`.
fn generate_dir(dir: &Path, package: &str, out: &Path) {
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "msg"))
        .collect();
    files.sort();
    let mut defs = Vec::new();
    for path in &files {
        println!("cargo:rerun-if-changed={}", path.display());
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .expect("message file name");
        let text = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        match codegen::parse_msg(package, name, &text) {
            Ok(d) if HAND_WRITTEN.contains(&format!("{package}/{name}").as_str()) => drop(d),
            Ok(d) => defs.push(d),
            Err(e) => panic!("{e}"),
        }
    }
    let code = codegen::generate(&defs).unwrap_or_else(|e| panic!("{e}"));
    std::fs::write(out, code).unwrap_or_else(|e| panic!("cannot write {}: {e}", out.display()));
}
