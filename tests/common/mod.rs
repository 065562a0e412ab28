//! Shared by the integration tests: a validated GPU context and the check that validation
//! stayed silent, leaks included.
#![allow(dead_code)] // each test binary uses a different subset

pub mod engine;
pub mod frames;

use layered_ao::vk::{Gpu, GpuOptions, ValidationMonitor};
use std::sync::Arc;

/// A GPU with the Khronos validation layer and synchronization validation on.
pub struct Validated {
    pub gpu: Gpu,
    pub monitor: Arc<ValidationMonitor>,
}

impl Validated {
    pub fn new() -> Self {
        let gpu = match Gpu::new(&GpuOptions {
            validation: true,
            ..Default::default()
        }) {
            Ok(g) => g,
            Err(e) => panic!("cannot create a validated GPU context: {e}"),
        };
        let monitor = gpu.validation().expect("validation was requested");
        Self { gpu, monitor }
    }

    /// Drops the context and fails if validation reported anything, including objects still
    /// alive at device destruction (the layer reports those as errors), or if an allocation
    /// was still live.
    #[track_caller]
    pub fn finish(self) {
        let live = self.gpu.live_allocations();
        assert_eq!(
            live, 0,
            "{live} device allocation(s) still live before the context was dropped"
        );
        let monitor = self.monitor;
        drop(self.gpu);
        monitor.assert_clean();
    }
}

/// IEEE half -> f32 (the tests read RG16F images back).
pub fn f16_to_f32(h: u16) -> f32 {
    layered_ao::peel::half_to_f32(h)
}
