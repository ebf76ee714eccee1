//! The vendored RustDDS (`third_party/rustdds`: `src/`, `LICENSE.md`, `Cargo.toml`) is the
//! pristine crate plus the patch series in `third_party/rustdds/patches/`, exactly:
//! `regenerate.sh --check-offline` reverses every patch (no fuzz, no offset) on a copy of the
//! files, compares what is left with the crate's hashes in `pristine.sha256`, applies the
//! series again and compares the result with the files. No cargo and no network.

use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::*;

fn vendored() -> PathBuf {
    root().join("third_party/rustdds")
}

fn check_offline(tree: &Path) -> Output {
    std::process::Command::new(vendored().join("regenerate.sh"))
        .arg("--check-offline")
        .arg("--tree")
        .arg(tree)
        .output()
        .expect("run third_party/rustdds/regenerate.sh")
}

/// A copy of the vendored files the series covers, in a fresh test folder.
fn copy_of_vendored(name: &str) -> PathBuf {
    let copy = out_dir(name).join("rustdds");
    std::fs::create_dir_all(&copy).expect("create the copy's folder");
    let status = std::process::Command::new("cp")
        .arg("-a")
        .args(["src", "LICENSE.md", "Cargo.toml"].map(|f| vendored().join(f)))
        .arg(&copy)
        .status()
        .expect("run cp");
    assert!(status.success(), "copying the vendored files failed");
    copy
}

fn append_line(file: &Path, line: &str) {
    let mut text = std::fs::read_to_string(file).expect("read a vendored file");
    text.push_str(line);
    std::fs::write(file, text).expect("write a vendored file");
}

#[test]
fn vendored_rustdds_is_the_pristine_crate_plus_its_patches() {
    let out = check_offline(&vendored());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(stderr.is_empty(), "{stderr}");
}

#[test]
fn an_edit_of_a_file_no_patch_touches_is_found() {
    // src/dds/topic.rs is upstream's as it is: the reversed series leaves the edit in place.
    let copy = copy_of_vendored("rustdds_patch_series_unpatched_edit");
    append_line(&copy.join("src/dds/topic.rs"), "// edited in place\n");
    let out = check_offline(&copy);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("src/dds/topic.rs: FAILED"), "{stderr}");
}

#[test]
fn an_edit_of_a_patched_file_is_found() {
    // Lines added above every hunk of src/rtps/writer.rs: its patches would still apply, but
    // with an offset, which the series does not allow.
    let copy = copy_of_vendored("rustdds_patch_series_patched_edit");
    let writer = copy.join("src/rtps/writer.rs");
    let text = std::fs::read_to_string(&writer).expect("read writer.rs");
    std::fs::write(&writer, format!("// edited in place\n{text}")).expect("write writer.rs");
    let out = check_offline(&copy);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("(reversed) applies only with fuzz or an offset"),
        "{stderr}"
    );
}
