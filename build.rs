//! Makes the binary, the tests and the examples find MuJoCo's shared library at run time
//! without LD_LIBRARY_PATH: an rpath to the folder mujoco-rs links against.

use std::path::PathBuf;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-changed=build.rs");
    let Some(dir) = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR").map(PathBuf::from) else {
        println!(
            "cargo::warning=MUJOCO_DYNAMIC_LINK_DIR is not set; run `make setup` (scripts/setup-mujoco.sh) or point it at MuJoCo 3.17.0's lib/ folder"
        );
        return;
    };
    if !dir.join("libmujoco.so").exists() {
        println!(
            "cargo::error=MuJoCo's shared library is missing: {} has no libmujoco.so. Run `make setup` (or scripts/setup-mujoco.sh), or set MUJOCO_DYNAMIC_LINK_DIR to the lib/ folder of your MuJoCo 3.17.0.",
            dir.display()
        );
        return;
    }
    // `-rustc-link-arg` reaches the bin, the tests and the examples alike.
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
}
