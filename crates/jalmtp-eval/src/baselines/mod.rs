//! Non-learned baselines: constant velocity, lane-following constant velocity and nearest
//! neighbour on a training set.

pub mod cv;
pub mod lane_cv;
pub mod nn;

pub use cv::{ConstantVelocity, CvConfig};
pub use lane_cv::{LaneCv, LaneCvConfig};
pub use nn::{NearestNeighbor, NnConfig, NnIndex};

/// The baselines by the names the CLI (`--model cv`), the reports and the Python module use:
/// one table, so a list of them in a help text or an error cannot drift.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Baseline {
    /// [`ConstantVelocity`]: `cv`.
    Cv,
    /// [`LaneCv`]: `lane-cv`.
    LaneCv,
    /// [`NearestNeighbor`]: `nn`.
    Nn,
}

impl Baseline {
    /// Every baseline, in the order the reports list them.
    pub const ALL: [Baseline; 3] = [Baseline::Cv, Baseline::LaneCv, Baseline::Nn];

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Baseline::Cv => "cv",
            Baseline::LaneCv => "lane-cv",
            Baseline::Nn => "nn",
        }
    }

    /// The names, comma-separated, for help texts and errors: `cv, lane-cv, nn`.
    pub fn names() -> String {
        Self::ALL.map(Baseline::name).join(", ")
    }
}

impl std::fmt::Display for Baseline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Baseline {
    type Err = crate::EvalError;

    fn from_str(s: &str) -> crate::Result<Self> {
        Self::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| {
                crate::EvalError::Config(format!("{s:?} is not a baseline ({})", Self::names()))
            })
    }
}

#[cfg(test)]
mod name_tests {
    use super::Baseline;

    #[test]
    fn names_round_trip_and_unknown_ones_list_the_table() {
        for b in Baseline::ALL {
            assert_eq!(b.name().parse::<Baseline>().unwrap(), b);
            assert_eq!(b.to_string(), b.name());
        }
        assert_eq!(Baseline::names(), "cv, lane-cv, nn");
        let e = "CV".parse::<Baseline>().unwrap_err().to_string();
        assert!(
            e.contains("\"CV\" is not a baseline (cv, lane-cv, nn)"),
            "{e}"
        );
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    use std::sync::Arc;

    use jalmtp_data::{ObjectState, ObjectType, Scenario, Track, TrackCategory, VectorMap};

    /// A one-track scenario (focal id "focal", empty map) whose positions fill the timesteps
    /// that end at `positions.len() - 1`; `num_observed` of `num_timesteps` are observed.
    pub fn scenario_with_map(
        positions: &[[f64; 2]],
        num_observed: usize,
        num_timesteps: usize,
        map: VectorMap,
    ) -> Scenario {
        let first = num_observed.saturating_sub(positions.len().min(num_observed));
        let first = if positions.len() > num_observed {
            0
        } else {
            first
        };
        let states = positions
            .iter()
            .enumerate()
            .map(|(i, &p)| ObjectState {
                timestep: first + i,
                observed: first + i < num_observed,
                position: p,
                heading: None,
                velocity: None,
            })
            .collect();
        let focal = Track {
            id: "focal".into(),
            object_type: ObjectType::Vehicle,
            category: TrackCategory::Focal,
            states,
        };
        let steps = (num_observed, num_timesteps);
        Scenario::in_memory("scn", "test", vec![focal], 0, steps, Arc::new(map))
    }

    /// [`scenario_with_map`] with an empty map.
    pub fn scenario_from_positions(
        positions: &[[f64; 2]],
        num_observed: usize,
        num_timesteps: usize,
    ) -> Scenario {
        scenario_with_map(positions, num_observed, num_timesteps, VectorMap::default())
    }
}
