//! Truth oracles and the belief rollout on a synthetic field.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use ipp_planners::{
    BeliefRollout, EpisodeConfig, LocalSearch, Lookahead, Oracle, Planner, run_episode,
};
use rand::SeedableRng;
use rand::rngs::StdRng;

fn field() -> Vec<f64> {
    (0..1024)
        .map(|k| {
            let (x, y) = ((k % 32) as f64, (k / 32) as f64);
            20.0 + 2.0 * (x / 5.0).sin() * (y / 7.0).cos() + 0.05 * x
        })
        .collect()
}

fn final_rmse(p: &mut dyn Planner, seed: u64) -> (f64, Vec<usize>) {
    let truth = field();
    let recs = run_episode(
        &truth,
        &EpisodeConfig::default().check(32, 32).unwrap(),
        p,
        &mut StdRng::seed_from_u64(seed),
    )
    .unwrap();
    (recs.last().unwrap().rmse, p.choices().to_vec())
}

#[test]
fn oracles_and_the_belief_rollout_are_deterministic_and_record_their_choices() {
    for lookahead in [Lookahead::Myopic, Lookahead::Rollout] {
        let mut o = Oracle::new(&[2.0, 1.0], lookahead, 2.0, 0.0).unwrap();
        let (a, ca) = final_rmse(&mut o, 4);
        let (b, cb) = final_rmse(&mut o, 4);
        assert_eq!((a, &ca), (b, &cb), "{lookahead:?}");
        assert_eq!(ca.len(), 12);
        assert!(ca.iter().all(|&c| c < 2));
    }
    let mut br = BeliefRollout::new(&[2.0, 1.0], 4, 2.0, 0.0).unwrap();
    let (a, ca) = final_rmse(&mut br, 9);
    let (b, cb) = final_rmse(&mut br, 9);
    assert_eq!((a, &ca), (b, &cb));
    assert_eq!(ca.len(), 12);
}

/// Looking ahead with the truth pays: over a few seeds the rollout
/// oracle over {LS-2, LS-1} ends with a lower mean final RMSE than LS-2
/// alone (it can always follow LS-2's choice).
#[test]
fn the_rollout_oracle_is_at_least_as_good_as_ls2_on_average() {
    let (mut oracle, mut ls2) = (0.0, 0.0);
    for seed in 0..6 {
        let mut o = Oracle::new(&[2.0, 1.0], Lookahead::Rollout, 2.0, 0.0).unwrap();
        oracle += final_rmse(&mut o, seed).0;
        ls2 += final_rmse(&mut LocalSearch::new(2.0), seed).0;
    }
    assert!(oracle <= ls2 + 1e-9, "oracle {oracle} vs LS-2 {ls2}");
}

#[test]
fn bad_settings_are_refused() {
    assert!(Oracle::new(&[], Lookahead::Myopic, 2.0, 0.0).is_err());
    assert!(Oracle::new(&[2.0], Lookahead::Myopic, 0.0, 0.0).is_err());
    assert!(BeliefRollout::new(&[2.0, 1.0], 4, 2.0, f64::NAN).is_err());
}
