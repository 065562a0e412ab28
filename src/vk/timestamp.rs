//! GPU timing by timestamp queries: named regions, read back as milliseconds.
//!
//! Ticks are converted with the device's `timestampPeriod` (nanoseconds per tick) and masked to
//! the queue family's `timestampValidBits`, so a counter that wraps between the two
//! timestamps of a region still gives the right duration.

use super::error::{Check, VkError, VkResult};
use super::gpu::{Gpu, GpuShared};
use ash::vk;
use std::sync::{Arc, Mutex};

/// A query pool holding up to `capacity` regions (two timestamps each).
pub struct GpuTimer {
    gpu: Arc<GpuShared>,
    pub(crate) pool: vk::QueryPool,
    capacity: u32,
    regions: Mutex<Vec<Region>>,
}

#[derive(Clone, Debug)]
struct Region {
    name: String,
    closed: bool,
}

/// One measured region.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionTime {
    pub name: String,
    pub ms: f64,
}

impl GpuTimer {
    pub fn new(gpu: &Gpu, capacity: u32) -> VkResult<Self> {
        if capacity == 0 {
            return Err(VkError::InvalidArgument(
                "a timer needs room for at least one region".into(),
            ));
        }
        let info = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::TIMESTAMP)
            .query_count(2 * capacity);
        // SAFETY: valid device; destroyed in Drop.
        let pool = unsafe { gpu.shared.device.create_query_pool(&info, None) }.check("vkCreateQueryPool")?;
        let timer = Self {
            gpu: gpu.shared.clone(),
            pool,
            capacity,
            regions: Mutex::new(Vec::new()),
        };
        timer.reset();
        Ok(timer)
    }

    /// Forgets every region and resets the queries from the host (hostQueryReset). Call before
    /// recording a new frame's regions, never while a submission using them is in flight.
    pub fn reset(&self) {
        // SAFETY: the pool is valid; the caller guarantees no pending use (documented above).
        unsafe { self.gpu.device.reset_query_pool(self.pool, 0, 2 * self.capacity) };
        self.regions.lock().unwrap_or_else(|p| p.into_inner()).clear();
    }

    pub(crate) fn open(&self, name: &str) -> VkResult<u32> {
        let mut regions = self.regions.lock().unwrap_or_else(|p| p.into_inner());
        if regions.len() as u32 >= self.capacity {
            return Err(VkError::InvalidArgument(format!(
                "timer full ({} regions); region {name}",
                self.capacity
            )));
        }
        regions.push(Region {
            name: name.to_string(),
            closed: false,
        });
        Ok(2 * (regions.len() as u32 - 1))
    }

    pub(crate) fn close(&self, name: &str) -> VkResult<u32> {
        let mut regions = self.regions.lock().unwrap_or_else(|p| p.into_inner());
        let (index, region) = regions
            .iter_mut()
            .enumerate()
            .rev()
            .find(|(_, r)| r.name == name && !r.closed)
            .ok_or_else(|| VkError::InvalidArgument(format!("region {name} was not opened")))?;
        region.closed = true;
        Ok(2 * index as u32 + 1)
    }

    /// Waits for the timestamps of every closed region and returns their durations in order.
    pub fn read(&self) -> VkResult<Vec<RegionTime>> {
        let regions = self.regions.lock().unwrap_or_else(|p| p.into_inner()).clone();
        if regions.is_empty() {
            return Ok(Vec::new());
        }
        if let Some(open) = regions.iter().find(|r| !r.closed) {
            return Err(VkError::InvalidArgument(format!(
                "region {} was never closed",
                open.name
            )));
        }
        let mut ticks = vec![0u64; 2 * regions.len()];
        // SAFETY: the queries were written by a submitted command buffer; WAIT blocks until they
        // are available, and the destination holds exactly the requested count of u64 values.
        unsafe {
            self.gpu.device.get_query_pool_results(
                self.pool,
                0,
                &mut ticks,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        }
        .check("vkGetQueryPoolResults")?;
        let period_ns = self.gpu.properties.limits.timestamp_period as f64;
        let bits = self.gpu.timestamp_valid_bits;
        Ok(regions
            .iter()
            .enumerate()
            .map(|(i, r)| RegionTime {
                name: r.name.clone(),
                ms: ticks_to_ms(ticks[2 * i], ticks[2 * i + 1], bits, period_ns),
            })
            .collect())
    }
}

/// Duration between two raw timestamps in milliseconds, modulo 2^valid_bits.
pub fn ticks_to_ms(begin: u64, end: u64, valid_bits: u32, period_ns: f64) -> f64 {
    let mask = if valid_bits >= 64 {
        u64::MAX
    } else {
        (1u64 << valid_bits) - 1
    };
    let delta = (end & mask).wrapping_sub(begin & mask) & mask;
    delta as f64 * period_ns * 1e-6
}

impl Drop for GpuTimer {
    fn drop(&mut self) {
        // SAFETY: the crate waits for its submissions, so the pool is idle.
        unsafe { self.gpu.device.destroy_query_pool(self.pool, None) };
    }
}

#[cfg(test)]
mod tests {
    use super::ticks_to_ms;

    #[test]
    fn wrapping_counters_give_the_true_duration() {
        // 36 valid bits: the counter wraps at 2^36; 10 ticks across the wrap.
        let top = (1u64 << 36) - 5;
        assert_eq!(ticks_to_ms(top, 5, 36, 1e6), 10.0);
        // Bits above the valid ones are garbage and must be ignored.
        assert_eq!(
            ticks_to_ms(0xffff_0000_0000_0000 | 100, 300, 36, 1.0),
            200.0 * 1e-6
        );
        assert_eq!(ticks_to_ms(1, 2, 64, 0.5), 0.5e-6);
    }
}
