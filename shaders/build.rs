//! Writes the generated shader modules into OUT_DIR (see codegen/).

// The shared constants (cpu-reference/src/constants.rs) by path: the codegen lays out the MEKF
// with the same numbers the reference and the composed shaders use.
#[path = "codegen/common.rs"]
mod common;
#[allow(dead_code)]
#[path = "../cpu-reference/src/constants.rs"]
mod constants;
#[path = "codegen/filter7_mat.rs"]
mod filter7_mat;
#[path = "codegen/mekf_cov.rs"]
mod mekf_cov;
#[path = "codegen/run_nees.rs"]
mod run_nees;

fn main() {
    println!("cargo::rerun-if-changed=../cpu-reference/src/constants.rs");
    println!("cargo::rerun-if-changed=codegen/common.rs");
    println!("cargo::rerun-if-changed=codegen/mekf_cov.rs");
    println!("cargo::rerun-if-changed=codegen/filter7_mat.rs");
    println!("cargo::rerun-if-changed=codegen/run_nees.rs");
    let out = std::path::PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::write(out.join("mekf_cov.wgsl"), mekf_cov::generate()).expect("write mekf_cov.wgsl");
    std::fs::write(out.join("filter7_mat.wgsl"), filter7_mat::generate()).expect("write filter7_mat.wgsl");
    std::fs::write(out.join("run_nees.wgsl"), run_nees::generate()).expect("write run_nees.wgsl");
}
