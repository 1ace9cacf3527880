//! The one source of the sampling rate: Argoverse 1 and 2 and the simulator are all 10 Hz, so
//! every step length, "steps to seconds" and per-second row in the workspace follows from
//! [`STEPS_PER_SECOND`] here.

/// Steps per second of every dataset jalmtp reads or writes.
pub const STEPS_PER_SECOND: usize = 10;

/// Seconds per step (0.1 s).
pub const STEP_S: f64 = 1.0 / STEPS_PER_SECOND as f64;

/// Observed steps over which the heading and speed of a history are estimated (0.5 s): the
/// default of `FeatureConfig::heading_steps` and what the proposals use without a hint.
pub const HEADING_STEPS: usize = 5;

/// Seconds spanned by `steps` steps (`steps / 10`).
pub fn seconds(steps: usize) -> f64 {
    steps as f64 / STEPS_PER_SECOND as f64
}

/// A per-step distance (metres per step) as a speed in m/s.
pub fn per_second(per_step: f64) -> f64 {
    per_step * STEPS_PER_SECOND as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ten_hertz() {
        assert_eq!(STEP_S, 0.1);
        assert_eq!(seconds(30), 3.0);
        assert_eq!(seconds(60), 6.0);
        assert_eq!(per_second(0.5), 5.0);
    }
}
