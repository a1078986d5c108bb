//! Each plant preset and movement has one spelling, shared by `Display`, `FromStr` and serde; serde also reads the
//! Rust variant names that older sweep files hold.

use host_sim::{MotorDampingPreset, Movement, PlantParams, PlantPreset, TendonPreset};

#[test]
fn plant_presets_round_trip_through_display_fromstr_and_serde() {
    for tendon in TendonPreset::ALL {
        for damping in MotorDampingPreset::ALL {
            let preset = PlantPreset { tendon, damping };
            let text = preset.to_string();
            assert_eq!(text, format!("{}/{}", tendon.name(), damping.name()));
            assert_eq!(text.parse::<PlantPreset>().unwrap(), preset);
            assert_eq!(preset.params().preset(), Some(preset));
            assert_eq!(preset.params().preset_name(), text);
            let json = serde_json::to_string(&preset).unwrap();
            assert_eq!(
                json,
                format!(
                    r#"{{"tendon":"{}","damping":"{}"}}"#,
                    tendon.name(),
                    damping.name()
                )
            );
            assert_eq!(serde_json::from_str::<PlantPreset>(&json).unwrap(), preset);
        }
    }
    assert_eq!(PlantPreset::default().params(), PlantParams::default());
    let custom = PlantParams {
        joint_mass_kg: 2.0,
        ..PlantParams::default()
    };
    assert_eq!(custom.preset(), None);
    assert_eq!(custom.preset_name(), "custom");
}

#[test]
fn old_variant_names_still_read_and_bad_names_are_named() {
    let old: PlantPreset = serde_json::from_str(r#"{"tendon":"High","damping":"Half"}"#).unwrap();
    assert_eq!(
        old,
        PlantPreset {
            tendon: TendonPreset::High,
            damping: MotorDampingPreset::Half
        }
    );
    for bad in ["low", "low/3x", "soft/1x", "low-1x", ""] {
        let err = bad.parse::<PlantPreset>().unwrap_err().to_string();
        assert!(err.contains(&format!("{bad:?}")), "{err}");
    }
    assert!("3x"
        .parse::<MotorDampingPreset>()
        .unwrap_err()
        .to_string()
        .contains("0.5x|1x|2x"));
}

#[test]
fn movements_display_their_file_name_and_parse_either_name() {
    for m in Movement::ALL {
        assert_eq!(m.to_string(), m.name());
        assert_eq!(m.name().parse::<Movement>().unwrap(), m);
        assert_eq!(m.cli_name().parse::<Movement>().unwrap(), m);
        assert_eq!(serde_json::to_string(&m).unwrap(), format!("\"{}\"", m.name()));
    }
    let err = "wiggle".parse::<Movement>().unwrap_err().to_string();
    assert!(
        err.contains("wiggle") && err.contains("angle-sin-stiff-sin"),
        "{err}"
    );
}
