//! Tests of the grid reference (accuracy, interface, conservation, symmetry, cache).
