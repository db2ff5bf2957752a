//! An rpath to the libtorch the build linked (the PyPI torch wheel's lib
//! folder), so that acro-train runs without LD_LIBRARY_PATH; and the CPU
//! autocast shim (csrc/autocast_cpu.cpp), compiled against that libtorch's
//! headers, because tch exposes only the CUDA autocast.

fn main() {
    println!("cargo:rerun-if-changed=csrc/autocast_cpu.cpp");
    let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") else {
        panic!("torch-sys did not say where libtorch is (DEP_TCH_LIBTORCH_LIB)");
    };
    println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
    let root = std::path::Path::new(&lib).parent().expect("libtorch's lib folder has a parent").to_path_buf();
    cc::Build::new()
        .cpp(true)
        .std("c++17")
        .include(root.join("include"))
        .include(root.join("include/torch/csrc/api/include"))
        .flag("-D_GLIBCXX_USE_CXX11_ABI=1")
        .flag("-DGLOG_USE_GLOG_EXPORT")
        .flag_if_supported("-Wno-unused-parameter")
        .warnings(false)
        .file("csrc/autocast_cpu.cpp")
        .compile("acro_autocast_cpu");
}
