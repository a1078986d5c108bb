//! CSV export and import (issue item 7): headers with units, one row per sample, bit-exact round trip, errors
//! that name the file, the line and the column.

use std::fs;
use std::path::PathBuf;

use host_sim::JOINT_ANGLE_COLUMN;
use host_sim::{
    babble, simulate_movement, BabblingConfig, Movement, MovementConfig, Signal, SignalTable, TableError,
};

fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("host-sim-table-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn babbling_csv_has_a_unit_header_one_row_per_sample_and_reads_back_bit_identical() {
    let dir = scratch_dir("babble");
    let path = dir.join("babble.csv");
    let b = babble(&BabblingConfig {
        duration_s: 2.0,
        seed: 3,
        max_retries: 1000,
        ..BabblingConfig::default()
    })
    .unwrap();
    let table = b.recording.to_table();
    table.write_csv(&path).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(header[0], "time_s");
    assert_eq!(header[1], JOINT_ANGLE_COLUMN);
    for s in Signal::ALL {
        assert!(header.contains(&s.column_name()), "{}", s.column_name());
    }
    assert!(header.contains(&"motor1_torque_nm") && header.contains(&"joint_stiffness_nm_per_rad"));
    assert_eq!(text.lines().count(), 2002);
    // The in-memory form is the file's bytes (Python hands tables over in memory and CRCs them).
    assert_eq!(table.to_csv_bytes("in-memory").unwrap(), fs::read(&path).unwrap());
    let back = SignalTable::read_csv(&path).unwrap();
    assert_eq!(back.names(), table.names());
    assert_eq!(back.len(), 2001);
    for name in table.names() {
        let (a, b) = (table.column(name).unwrap(), back.column(name).unwrap());
        assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()), "{name}");
    }
    let leftovers: Vec<_> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers.len(), 1, "no temporary file left: {leftovers:?}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn movement_csv_adds_the_reference_columns() {
    let dir = scratch_dir("move");
    let path = dir.join("move.csv");
    let run = simulate_movement(&MovementConfig::main(Movement::AngleSinStiffSin, 0)).unwrap();
    run.recording.to_table().write_csv(&path).unwrap();
    let back = SignalTable::read_csv(&path).unwrap();
    assert_eq!(back.len(), run.recording.len());
    assert_eq!(
        back.column("desired_joint_angle_rad").unwrap(),
        run.recording.desired_joint_angle_rad().unwrap()
    );
    assert_eq!(
        back.column(JOINT_ANGLE_COLUMN).unwrap(),
        run.recording.joint_angle_rad()
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn read_errors_name_the_file_the_line_and_the_column() {
    let dir = scratch_dir("errors");
    let path = dir.join("bad.csv");
    fs::write(&path, "time_s,joint_angle_rad\n0,3.14\n0.001,abc\n").unwrap();
    match SignalTable::read_csv(&path) {
        Err(e) => {
            let TableError::Parse { line, column, .. } = &e else {
                panic!("expected Parse, got {e:?}")
            };
            assert_eq!((*line, column.as_str()), (3, "joint_angle_rad"));
            let msg = e.to_string();
            assert!(
                msg.contains("bad.csv") && msg.contains("line 3") && msg.contains("joint_angle_rad"),
                "{msg}"
            );
        }
        Ok(_) => panic!("expected an error"),
    }
    fs::write(&path, "time_s,joint_angle_rad\n0,NaN\n").unwrap();
    assert!(
        matches!(SignalTable::read_csv(&path), Err(TableError::NonFinite { line: 2, ref column, .. }) if column == "joint_angle_rad")
    );
    fs::write(&path, "time_s,joint_angle_rad\n0,inf\n").unwrap();
    assert!(matches!(
        SignalTable::read_csv(&path),
        Err(TableError::NonFinite { .. })
    ));
    fs::write(&path, "time_s,joint_angle_rad\n0\n").unwrap();
    assert!(matches!(
        SignalTable::read_csv(&path),
        Err(TableError::RaggedRow {
            line: 2,
            expected: 2,
            found: 1,
            ..
        })
    ));
    fs::write(&path, "time_s,time_s\n0,1\n").unwrap();
    assert!(matches!(
        SignalTable::read_csv(&path),
        Err(TableError::BadHeader { .. })
    ));
    fs::write(&path, "").unwrap();
    assert!(matches!(
        SignalTable::read_csv(&path),
        Err(TableError::Empty { .. })
    ));
    let missing = dir.join("missing.csv");
    let err = SignalTable::read_csv(&missing).unwrap_err();
    assert!(matches!(err, TableError::Io { .. }) && err.to_string().contains("missing.csv"));
    // Windows line endings and a trailing empty line are fine.
    fs::write(&path, "a,b\r\n1,2\r\n\r\n").unwrap();
    assert_eq!(SignalTable::read_csv(&path).unwrap().column("b").unwrap(), &[2.0]);
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn writing_rejects_non_finite_values_and_ragged_columns() {
    let dir = scratch_dir("write");
    let path = dir.join("out.csv");
    let table = SignalTable::from_columns(vec![
        ("a".into(), vec![1.0, 2.0]),
        ("b".into(), vec![0.5, f64::NAN]),
    ])
    .unwrap();
    assert!(
        matches!(table.write_csv(&path), Err(TableError::NonFinite { line: 3, ref column, .. }) if column == "b")
    );
    assert!(!path.exists());
    assert!(matches!(
        SignalTable::from_columns(vec![("a".into(), vec![1.0]), ("b".into(), vec![1.0, 2.0])]),
        Err(TableError::LengthMismatch { .. })
    ));
    assert!(matches!(
        SignalTable::from_columns(vec![("a,b".into(), vec![1.0])]),
        Err(TableError::BadHeader { .. })
    ));
    // Extreme but finite values round-trip exactly.
    let values = vec![
        f64::MIN_POSITIVE,
        1e-300,
        -0.1,
        1.0 / 3.0,
        123_456_789.123_456_78,
        5e-324,
    ];
    let table = SignalTable::from_columns(vec![("x".into(), values.clone())]).unwrap();
    table.write_csv(&path).unwrap();
    let back = SignalTable::read_csv(&path).unwrap();
    assert!(back
        .column("x")
        .unwrap()
        .iter()
        .zip(&values)
        .all(|(a, b)| a.to_bits() == b.to_bits()));
    let text = fs::read_to_string(&path).unwrap();
    assert!(text.contains("\n1e-300\n") && text.contains("\n-0.1\n"), "{text}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_recording_reads_back_from_its_csv_and_missing_signals_are_named() {
    let dir = scratch_dir("recording");
    let path = dir.join("r.csv");
    let run = simulate_movement(&MovementConfig::main(Movement::AngleSinStiffSin, 2)).unwrap();
    run.recording.write_csv(&path).unwrap();
    let back = host_sim::Recording::from_table(&SignalTable::read_csv(&path).unwrap()).unwrap();
    assert_eq!(back, run.recording);
    let partial = SignalTable::from_columns(vec![
        ("time_s".into(), vec![0.0]),
        (JOINT_ANGLE_COLUMN.into(), vec![3.0]),
    ])
    .unwrap();
    match host_sim::Recording::from_table(&partial) {
        Err(TableError::MissingColumn { column }) => assert_eq!(column, Signal::Motor1Angle.column_name()),
        other => panic!("expected MissingColumn, got {other:?}"),
    }
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn in_memory_csv_refuses_non_finite_values_naming_the_column() {
    let table = SignalTable::from_columns(vec![
        ("time_s".to_string(), vec![0.0, 0.001]),
        ("tendon1_tension_n".to_string(), vec![1.0, f64::NAN]),
    ])
    .unwrap();
    let err = table.to_csv_bytes("<arrays>").unwrap_err().to_string();
    assert!(
        err.contains("<arrays>") && err.contains("tendon1_tension_n") && err.contains("line 3"),
        "{err}"
    );
}
