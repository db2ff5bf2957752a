//! bf16 autocast on the CPU for the PPO update's forward passes. tch 0.26
//! has `tch::autocast`, but it switches only the CUDA autocast, so a
//! ten-line C++ shim (csrc/autocast_cpu.cpp, built by build.rs) turns on
//! libtorch's CPU autocast. Inside it, convolutions and matmuls run in bf16
//! through oneDNN (AMX / AVX512-BF16 here); the weights, their gradients and
//! Adam's state stay fp32, and callers cast the outputs back to fp32 before
//! any loss is formed.

use serde::Deserialize;

/// How the PPO update computes its forward and backward passes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// Everything in fp32 (rsl_rl's default).
    #[default]
    Fp32,
    /// The networks' convolutions and matmuls in bf16 under CPU autocast;
    /// weights, optimiser state, advantages and losses in fp32.
    Bf16,
    /// bf16 where the CPU computes it natively (AVX512-BF16, as Sapphire
    /// Rapids' AMX-BF16 machines have), fp32 elsewhere: on an AVX2-only CPU
    /// libtorch emulates bf16 and the update runs slower, not faster
    /// (measured: trainer/README.md, "Throughput at the paper's batch").
    Auto,
}

impl Precision {
    /// `Auto` decided for this machine; the others as they are.
    pub fn resolve(self) -> Precision {
        match self {
            Precision::Auto if cpu_has_native_bf16() => Precision::Bf16,
            Precision::Auto => Precision::Fp32,
            other => other,
        }
    }
}

/// Whether this CPU has native bf16 arithmetic (AVX512-BF16).
pub fn cpu_has_native_bf16() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx512bf16")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

unsafe extern "C" {
    fn acro_autocast_cpu_bf16_set(enabled: bool) -> bool;
    fn acro_autocast_cpu_is_enabled() -> bool;
    fn acro_autocast_enter();
    fn acro_autocast_exit();
}

/// Restores the previous autocast state when dropped (also on a panic).
struct Guard {
    was_enabled: bool,
}

impl Drop for Guard {
    fn drop(&mut self) {
        // SAFETY: plain calls into libtorch's thread-local autocast state.
        unsafe {
            acro_autocast_exit();
            acro_autocast_cpu_bf16_set(self.was_enabled);
        }
    }
}

/// Runs `f` with CPU bf16 autocast if `precision` is `Bf16`, as is otherwise.
pub fn run<T>(precision: Precision, f: impl FnOnce() -> T) -> T {
    if precision.resolve() == Precision::Fp32 {
        return f();
    }
    // SAFETY: as in Guard::drop.
    let _guard = unsafe {
        let was_enabled = acro_autocast_cpu_bf16_set(true);
        acro_autocast_enter();
        Guard { was_enabled }
    };
    f()
}

/// Whether CPU autocast is on in this thread (for tests).
pub fn cpu_enabled() -> bool {
    // SAFETY: a read of libtorch's thread-local autocast state.
    unsafe { acro_autocast_cpu_is_enabled() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind, Tensor};

    #[test]
    fn matmuls_run_in_bf16_inside_and_fp32_outside() {
        let a = Tensor::randn([8, 16], (Kind::Float, Device::Cpu));
        let w = Tensor::randn([4, 16], (Kind::Float, Device::Cpu));
        assert_eq!(a.linear(&w, None::<Tensor>).kind(), Kind::Float);
        let inside = run(Precision::Bf16, || {
            assert!(cpu_enabled());
            a.linear(&w, None::<Tensor>)
        });
        assert_eq!(inside.kind(), Kind::BFloat16);
        assert!(!cpu_enabled(), "the guard turns it off again");
        assert_eq!(run(Precision::Fp32, || a.linear(&w, None::<Tensor>)).kind(), Kind::Float);
        // bf16 keeps ~3 significant digits: the product agrees with fp32 to about 1 %.
        let exact = a.linear(&w, None::<Tensor>);
        let err = (inside.to_kind(Kind::Float) - &exact).abs().max().double_value(&[]);
        let scale = exact.abs().max().double_value(&[]);
        assert!(err < 0.02 * scale, "{err} against {scale}");
    }
}
