//! Bounds on sizes and values read from files or flags, checked before anything is allocated.
//!
//! A corrupt file (or a typo in a flag) can claim 10^12 timesteps or a coordinate of 1e300;
//! without a bound that is an allocation abort or a 300-digit metric instead of an error. The
//! bounds are far above any real dataset (AV2: 110 steps, a few hundred tracks, city maps of
//! a few ten thousand lanes) and far below what would exhaust a 4 GiB address space.

/// Most timesteps a scenario (or a forecast horizon) may have: 1,000 s at 10 Hz.
pub const MAX_TIMESTEPS: usize = 10_000;
/// Most tracks in one scenario.
pub const MAX_TRACKS: usize = 100_000;
/// Most lanes in one map (AV1 city maps have ~10^4).
pub const MAX_LANES: usize = 1_000_000;
/// Most points in one lane boundary, centerline or polygon.
pub const MAX_POINTS: usize = 100_000;
/// Largest absolute coordinate accepted, in metres: map frames are city-sized (AV2 UTM-like
/// offsets stay below 10^6), so anything beyond is corruption.
pub const MAX_COORD: f64 = 1e7;
/// Most scenarios one command generates.
pub const MAX_SCENARIOS: u64 = 10_000_000;

/// Errors (as a message) unless `n <= max`; `what` names the field or flag.
pub fn check_size(what: &str, n: usize, max: usize) -> Result<(), String> {
    if n <= max {
        Ok(())
    } else {
        Err(format!("{what} = {n} exceeds the limit of {max}"))
    }
}

/// Whether `v` is finite and within [`MAX_COORD`] of the origin.
pub fn plausible_coord(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_COORD
}

/// Errors (as a message) unless `v` is a finite coordinate within [`MAX_COORD`].
pub fn check_coord(v: f64) -> Result<(), String> {
    if !v.is_finite() {
        Err(format!("non-finite value {v}"))
    } else if v.abs() > MAX_COORD {
        Err(format!(
            "value {v:e} is beyond the plausible bound of {MAX_COORD:e} m"
        ))
    } else {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_reject_beyond_and_accept_within() {
        assert!(check_size("num_timestamps", 110, MAX_TIMESTEPS).is_ok());
        let e = check_size("num_timestamps", 1_000_000_000_000, MAX_TIMESTEPS).unwrap_err();
        assert!(e.contains("num_timestamps") && e.contains("10000"), "{e}");
        assert!(plausible_coord(-9.9e6));
        assert!(!plausible_coord(1.7e308));
        assert!(!plausible_coord(f64::NAN));
        assert!(check_coord(1e300).unwrap_err().contains("plausible"));
    }
}
