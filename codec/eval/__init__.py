"""Measurement, never imported by the codec itself: reports, peer comparison, metrics, BD-rate,
synthetic clips with ground truth, and the packet listing."""
