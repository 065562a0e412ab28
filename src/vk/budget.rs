//! The crate's own account of device-local memory against the device's heap.
//!
//! Drivers differ in what happens when allocations exceed a heap: a discrete GPU's driver
//! returns `VK_ERROR_OUT_OF_DEVICE_MEMORY`, while lavapipe backs "device" memory with lazily
//! committed host memory and accepts far more than its reported 2 GiB heap, so an oversized
//! G-buffer would only fail once the machine runs out of RAM. Refusing at the heap size makes
//! exhaustion a typed, immediate error on every device.

use super::error::{VkError, VkResult};
use ash::vk;
use std::sync::atomic::{AtomicU64, Ordering};

pub(crate) struct DeviceBudget {
    /// Size of the largest device-local heap (every `GpuOnly` allocation lands in one).
    heap_bytes: u64,
    /// Bytes of `GpuOnly` memory the crate holds now.
    live_bytes: AtomicU64,
}

impl DeviceBudget {
    pub fn new(memory: &vk::PhysicalDeviceMemoryProperties) -> Self {
        let heaps = &memory.memory_heaps[..memory.memory_heap_count as usize];
        let device_local = heaps
            .iter()
            .filter(|h| h.flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL))
            .map(|h| h.size)
            .max();
        // A device with no heap flagged device-local (none is known) falls back to its largest.
        let heap_bytes = device_local
            .or_else(|| heaps.iter().map(|h| h.size).max())
            .unwrap_or(0);
        Self {
            heap_bytes,
            live_bytes: AtomicU64::new(0),
        }
    }

    pub fn heap_bytes(&self) -> u64 {
        self.heap_bytes
    }

    pub fn live_bytes(&self) -> u64 {
        self.live_bytes.load(Ordering::Relaxed)
    }

    /// Takes `bytes` from the budget, or refuses with [`VkError::OutOfDeviceMemory`] when they
    /// would not fit next to what the crate already holds. `what` names the resource.
    pub fn reserve(&self, bytes: u64, what: &str) -> VkResult<()> {
        let mut live = self.live_bytes.load(Ordering::Relaxed);
        loop {
            let total = live.saturating_add(bytes);
            if total > self.heap_bytes {
                return Err(VkError::OutOfDeviceMemory {
                    what: what.to_string(),
                    requested_bytes: bytes,
                    live_bytes: live,
                    heap_bytes: self.heap_bytes,
                });
            }
            match self
                .live_bytes
                .compare_exchange_weak(live, total, Ordering::Relaxed, Ordering::Relaxed)
            {
                Ok(_) => return Ok(()),
                Err(now) => live = now,
            }
        }
    }

    pub fn release(&self, bytes: u64) {
        self.live_bytes.fetch_sub(bytes, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn budget(heap_bytes: u64) -> DeviceBudget {
        let mut memory = vk::PhysicalDeviceMemoryProperties {
            memory_heap_count: 2,
            ..Default::default()
        };
        memory.memory_heaps[0] = vk::MemoryHeap {
            size: heap_bytes,
            flags: vk::MemoryHeapFlags::DEVICE_LOCAL,
        };
        // A larger host heap must not count.
        memory.memory_heaps[1] = vk::MemoryHeap {
            size: 4 * heap_bytes,
            flags: vk::MemoryHeapFlags::empty(),
        };
        DeviceBudget::new(&memory)
    }

    #[test]
    fn refuses_past_the_heap_and_recovers_after_release() {
        let b = budget(1000);
        assert_eq!(b.heap_bytes(), 1000);
        b.reserve(600, "a").expect("fits");
        match b.reserve(401, "b") {
            Err(VkError::OutOfDeviceMemory {
                requested_bytes: 401,
                live_bytes: 600,
                heap_bytes: 1000,
                ..
            }) => {}
            other => panic!("expected a refusal, got {other:?}"),
        }
        assert_eq!(b.live_bytes(), 600, "a refusal takes nothing");
        b.reserve(400, "c").expect("exactly full fits");
        b.release(600);
        b.release(400);
        assert_eq!(b.live_bytes(), 0);
        b.reserve(1000, "d").expect("whole heap after release");
        assert!(b.reserve(u64::MAX, "e").is_err(), "no overflow");
    }
}
