//! The repository's own rules: links in the docs resolve, libraries do not link DDS and their
//! modules form no circle, the vendored RustDDS equals its patch series, the build after the
//! tests compiles nothing.
//!
//! One test binary for the whole suite (each test file a module): it links once.

#[path = "../common/mod.rs"]
mod common;

mod build_after_tests_compiles_nothing;
mod docs_links_resolve;
mod libraries_do_not_link_dds;
mod modules_form_no_circles;
mod rustdds_patch_series;
