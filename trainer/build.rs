//! An rpath to the libtorch the build linked (the PyPI torch wheel's lib
//! folder), so that acro-train runs without LD_LIBRARY_PATH.

fn main() {
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
    }
}
