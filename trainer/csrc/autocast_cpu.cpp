// CPU autocast for libtorch, which tch 0.26 does not expose: its
// `tch::autocast` switches only the CUDA autocast (at::autocast::set_enabled).
// Under CPU autocast, oneDNN runs convolutions and matmuls in bf16 (AMX-BF16
// and AVX512-BF16 where the CPU has them) while the weights stay fp32.
#include <ATen/autocast_mode.h>

extern "C" {

// Turns CPU bf16 autocast on or off; returns whether it was on before.
bool acro_autocast_cpu_bf16_set(bool enabled) {
  try {
    bool was = at::autocast::is_autocast_enabled(at::kCPU);
    at::autocast::set_autocast_dtype(at::kCPU, at::kBFloat16);
    at::autocast::set_autocast_enabled(at::kCPU, enabled);
    return was;
  } catch (...) {
    return false;
  }
}

bool acro_autocast_cpu_is_enabled() {
  return at::autocast::is_autocast_enabled(at::kCPU);
}

// The cast cache lives while autocast is nested; leaving the outermost
// region clears it (as torch.autocast's __exit__ does).
void acro_autocast_enter() { at::autocast::increment_nesting(); }
void acro_autocast_exit() {
  if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
}
}
