//! The layer-count rule of the recorded peel: with nothing known, all `max_layers`; afterwards
//! the layers that had coverage plus one probe layer, growing by one layer per frame while the
//! probe finds surfaces and shrinking at once when layers empty. Layers that are recorded but
//! turn out empty in the same frame still cost their draws: the GPU cannot skip them without
//! the host.

/// The frame plan's rule: the layers with coverage (leading non-empty counts) plus one probe,
/// within 1..=max_layers. All recorded layers covered means the probe (or the last layer)
/// found surfaces, so the next frame grows by one.
pub fn next_layer_count(coverage_px: &[u64], max_layers: u32) -> u32 {
    let present = coverage_px.iter().take_while(|&&c| c > 0).count() as u32;
    (present + 1).clamp(1, max_layers.max(1))
}

#[cfg(test)]
mod tests {
    use super::next_layer_count;

    #[test]
    fn layers_follow_coverage_plus_one_probe() {
        // Two layers covered, the probe empty: keep two plus the probe.
        assert_eq!(next_layer_count(&[100, 40, 0], 4), 3);
        // The probe found surfaces: grow by one.
        assert_eq!(next_layer_count(&[100, 40, 3], 4), 4);
        // Never beyond the request, never below one (a sky frame still probes).
        assert_eq!(next_layer_count(&[100, 40, 3, 1], 4), 4);
        assert_eq!(next_layer_count(&[0, 0, 0, 0], 4), 1);
        // Shrink at once.
        assert_eq!(next_layer_count(&[100, 0, 0, 0], 4), 2);
    }
}
