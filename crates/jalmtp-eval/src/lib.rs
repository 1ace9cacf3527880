//! Argoverse motion-forecasting metrics, prediction files and non-learned baselines.
#![warn(missing_docs)]
