//! Which control step within a solve interval an MPC follower solves its QP on
//! (`MpcFollower::set_solve_phase`): the scenario's `solve_phases` schedule.
//!
//! The schedule is a load-balancing detail and must not move fuel: issue 12 measures the saving
//! under each of them (off, round robin, random) and asks for a spread of at most 0.3 points.

use serde::{Deserialize, Serialize};

/// How the followers' regular solves are put on the control steps of a solve interval.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolvePhases {
    /// Every new radar target gets the next phase in turn, so the QP load is the same at every
    /// control step whatever the departure times.
    #[default]
    RoundRobin,
    /// No phase: each follower solves one interval after its last solve (from its first
    /// sighting of the target on).
    Off,
    /// A phase drawn per truck and target from the scenario's seed (a load-balancing check that
    /// depends neither on departure order nor on other trucks' cut-ins).
    Random,
}

impl SolvePhases {
    /// The phase [s] of the `count`-th follower started in the run (`round_robin`), of the
    /// `target`-th radar target of truck `id` (`random`), or none (`off`, NaN), with `phases`
    /// control periods of `control_period_s` per solve interval.
    pub fn phase_s(
        self,
        (count, seed, id, target): (usize, u64, &str, u32),
        phases: usize,
        control_period_s: f64,
    ) -> f64 {
        let phases = phases.max(1);
        let k = match self {
            SolvePhases::Off => return f64::NAN,
            SolvePhases::RoundRobin => count % phases,
            SolvePhases::Random => (mix(seed, id, target) % phases as u64) as usize,
        };
        k as f64 * control_period_s
    }
}

/// FNV-1a of the id and target number over the seed, then a splitmix64 finaliser (FNV's low
/// bits alone are poorly mixed for small moduli).
fn mix(seed: u64, id: &str, target: u32) -> u64 {
    const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const FNV_PRIME: u64 = 0x0100_0000_01b3;
    let mut h = id
        .bytes()
        .chain(target.to_le_bytes())
        .fold(FNV_OFFSET ^ seed, |h, b| {
            (h ^ b as u64).wrapping_mul(FNV_PRIME)
        });
    h ^= h >> 30;
    h = h.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h ^= h >> 27;
    h = h.wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_robin_cycles_off_has_no_phase_and_random_stays_in_the_interval() {
        let rr: Vec<f64> = (0..12)
            .map(|n| SolvePhases::RoundRobin.phase_s((n, 1, "a", 0), 10, 0.1))
            .collect();
        assert!((rr[3] - 0.3).abs() < 1e-12 && rr[10] == 0.0 && rr[11] == 0.1);
        assert!(SolvePhases::Off.phase_s((3, 1, "a", 0), 10, 0.1).is_nan());
        // Random: every phase of 10 is drawn over 200 trucks (a uniform draw misses one with
        // probability 10 * 0.9^200 ~ 7e-9), and the draw is the same for the same truck.
        let mut seen = [0usize; 10];
        for i in 0..200 {
            let id = format!("p{i}");
            let p = SolvePhases::Random.phase_s((0, 7, &id, 0), 10, 0.1);
            assert_eq!(p, SolvePhases::Random.phase_s((99, 7, &id, 0), 10, 0.1));
            seen[(p / 0.1).round() as usize] += 1;
        }
        assert!(seen.iter().all(|&n| n > 0), "{seen:?}");
    }

    #[test]
    fn the_schedule_is_spelled_in_snake_case_and_round_robin_is_the_default() {
        #[derive(Deserialize)]
        struct T {
            p: SolvePhases,
        }
        let t: T = toml::from_str("p = \"round_robin\"").unwrap();
        assert_eq!(t.p, SolvePhases::RoundRobin);
        let t: T = toml::from_str("p = \"random\"").unwrap();
        assert_eq!(t.p, SolvePhases::Random);
        assert!(toml::from_str::<T>("p = \"roundrobin\"").is_err());
        assert_eq!(SolvePhases::default(), SolvePhases::RoundRobin);
    }
}
