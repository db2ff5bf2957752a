//! Huge-page tensors, as the trainer sets them up: with huge pages, a big
//! tensor allocated again after a free faults once per 2 MB; without them,
//! once per 4 KB page. Its own harness (Cargo.toml: `harness = false`):
//! the fault counter is the whole process's, and libtorch must see the
//! variable before its first allocation.

use acro_train::memory::{enable_huge_page_tensors, kernel_offers_huge_pages, set_huge_pages};
use tch::{Kind, Tensor};

fn minor_faults() -> i64 {
    // SAFETY: getrusage writes into the struct it is given.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    assert_eq!(unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) }, 0);
    usage.ru_minflt
}

/// Page faults while writing a fresh 64 MB tensor, after one was freed.
fn faults_of_a_second_big_tensor() -> i64 {
    let elements = 16 * 1024 * 1024;
    drop(Tensor::ones([elements], (Kind::Float, tch::Device::Cpu)));
    let before = minor_faults();
    let again = Tensor::ones([elements], (Kind::Float, tch::Device::Cpu));
    let after = minor_faults();
    assert_eq!(again.sum(Kind::Float).double_value(&[]), elements as f64);
    after - before
}

fn main() {
    enable_huge_page_tensors();
    if !kernel_offers_huge_pages() {
        println!("huge_pages: this kernel's transparent huge pages are off ([never]); nothing to check");
        return;
    }
    let pages = 64 * 1024 * 1024 / 4096;
    assert!(set_huge_pages(false));
    let small = faults_of_a_second_big_tensor();
    assert!(small >= pages / 2, "4 KB pages: {small} faults for {pages} pages");
    assert!(set_huge_pages(true));
    let huge = faults_of_a_second_big_tensor();
    assert!(huge * 10 < small, "huge pages: {huge} faults, 4 KB pages: {small}");
    println!("huge_pages: a second 64 MB tensor page-faulted {small} times on 4 KB pages, {huge} times on huge pages: ok");
}
