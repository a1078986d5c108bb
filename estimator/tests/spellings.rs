//! Sensory sets and stop reasons have one spelling each (`Display`, `FromStr`, serde); serde also reads the Rust
//! variant names that older run records hold. A blob stores their codes, so none of this touches the blob format.

use estimator::{SensorySet, StopReason};

#[test]
fn sensory_sets_are_spelled_by_their_cli_name() {
    for set in SensorySet::ALL {
        assert_eq!(set.to_string(), set.cli_name());
        assert_eq!(set.cli_name().parse::<SensorySet>().unwrap(), set);
        let json = serde_json::to_string(&set).unwrap();
        assert_eq!(json, format!("\"{}\"", set.cli_name()));
        assert_eq!(serde_json::from_str::<SensorySet>(&json).unwrap(), set);
        let variant = format!("\"{set:?}\"");
        assert_eq!(serde_json::from_str::<SensorySet>(&variant).unwrap(), set);
    }
    assert!("everything".parse::<SensorySet>().is_err());
}

#[test]
fn stop_reasons_are_spelled_by_their_name() {
    let names: Vec<&str> = StopReason::ALL.iter().map(|r| r.name()).collect();
    assert_eq!(
        names,
        [
            "unknown",
            "epoch_limit",
            "goal",
            "min_gradient",
            "mu_max",
            "validation_failures"
        ]
    );
    for (code, reason) in StopReason::ALL.into_iter().enumerate() {
        assert_eq!(reason.code() as usize, code);
        assert_eq!(reason.to_string().parse::<StopReason>().unwrap(), reason);
        let json = serde_json::to_string(&reason).unwrap();
        assert_eq!(json, format!("\"{}\"", reason.name()));
        assert_eq!(serde_json::from_str::<StopReason>(&json).unwrap(), reason);
    }
    assert!("stopped".parse::<StopReason>().is_err());
}
