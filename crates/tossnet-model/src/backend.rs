//! The burn backend, picked in one place for training and batch inference.
//!
//! Default: burn's `flex` CPU backend, where the fused LSTM operations (`lstm_fused`) run.
//! Built with the `cuda` feature: the first CUDA GPU; with `wgpu`: the default wgpu adapter
//! (Vulkan, Metal or DX12). On a GPU the LSTMs take burn's generic tensor-op path. The
//! real-time predictor (`realtime`) never uses burn.

use burn::prelude::Device;

/// The device tensors live on (without autodiff; add `.autodiff()` to train).
pub fn device() -> Device {
    #[cfg(feature = "cuda")]
    {
        Device::cuda(0)
    }
    #[cfg(all(feature = "wgpu", not(feature = "cuda")))]
    {
        Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)
    }
    #[cfg(not(any(feature = "cuda", feature = "wgpu")))]
    {
        Device::flex()
    }
}

/// A one-word name of the backend, for logs.
pub fn name() -> &'static str {
    if cfg!(feature = "cuda") {
        "cuda"
    } else if cfg!(feature = "wgpu") {
        "wgpu"
    } else {
        "flex (CPU)"
    }
}
