//! Model tests of LaneGCN (filled in below).
