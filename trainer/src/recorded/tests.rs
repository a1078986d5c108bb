use super::*;

fn table(time: Vec<f64>, angle: Vec<f64>, exclude: Option<Vec<f64>>) -> SignalTable {
    let n = time.len();
    let mut columns = vec![
        (TIME_COLUMN.to_string(), time),
        (JOINT_ANGLE_COLUMN.to_string(), angle),
    ];
    for s in SensorySet::MotorPosVel.signals() {
        columns.push((s.column_name().to_string(), (0..n).map(|k| k as f64).collect()));
    }
    if let Some(e) = exclude {
        columns.push((EXCLUDE_COLUMN.to_string(), e));
    }
    SignalTable::from_columns(columns).unwrap()
}

fn ms(n: usize) -> Vec<f64> {
    (0..n).map(|k| k as f64 * 1e-3).collect()
}

#[test]
fn rows_outside_the_stops_and_flagged_rows_are_left_out_and_counted() {
    let mut angle = sweep(40);
    angle[3] = 1.0;
    angle[7] = 5.0;
    let mut exclude = vec![0.0; 40];
    exclude[10] = 1.0;
    let t = table(ms(40), angle, Some(exclude));
    let log = LogData::from_table(Path::new("log.csv"), SensorySet::MotorPosVel, &t).unwrap();
    assert_eq!(
        (log.rows, log.excluded_out_of_bounds, log.excluded_flagged),
        (40, 2, 1)
    );
    assert_eq!(log.joint_angle_rad.len(), 37);
    assert_eq!(log.inputs.len(), 4);
    assert_eq!(log.inputs[0][3], 4.0, "row 3 was dropped");
    assert!((log.sample_period_s - 1e-3).abs() < 1e-15);
    assert!(
        (log.duration_s - 0.040).abs() < 1e-12,
        "40 rows of 1 ms: {}",
        log.duration_s
    );
}

#[test]
fn rates_the_log_lacks_are_derived_by_the_estimators_filter() {
    let n = 40;
    let angle: Vec<f64> = (0..n).map(|k| 0.3 * (k as f64 * 1e-3).powi(2)).collect();
    let t = SignalTable::from_columns(vec![
        (TIME_COLUMN.to_string(), ms(n)),
        (JOINT_ANGLE_COLUMN.to_string(), sweep(n)),
        ("motor1_angle_rad".to_string(), angle.clone()),
        ("motor2_angle_rad".to_string(), angle.clone()),
        (
            "motor2_velocity_rad_per_s".to_string(),
            (0..n).map(|k| 7.0 + k as f64).collect(),
        ),
    ])
    .unwrap();
    let log = LogData::from_table(Path::new("log.csv"), SensorySet::MotorPosVel, &t).unwrap();
    assert_eq!(log.derived, vec!["motor1_velocity_rad_per_s".to_string()]);
    assert_eq!(log.inputs[1], host_sim::derived_rate(&angle, 1e-3));
    assert_eq!(
        log.inputs[3],
        (0..n).map(|k| 7.0 + k as f64).collect::<Vec<_>>(),
        "a column the log has is used as it is"
    );
    let v = log.inputs[1][n - 1];
    assert!((v - 0.6 * 40e-3).abs() < 1e-3, "d/dt 0.3 t² = 0.6 t: {v}");
    // An acceleration comes from the derived velocity; a tension cannot be derived.
    let all_motor = LogData::from_table(Path::new("log.csv"), SensorySet::AllMotor, &t).unwrap();
    assert_eq!(all_motor.derived.len(), 3, "{:?}", all_motor.derived);
    let err = LogData::from_table(Path::new("log.csv"), SensorySet::BioInspired, &t).unwrap_err();
    assert!(err.to_string().contains("tendon1_tension_n"), "{err}");
}

#[test]
fn bad_time_columns_name_the_line() {
    let pi = vec![std::f64::consts::PI; 40];
    let mut time = ms(40);
    time[5] = time[4];
    let err = LogData::from_table(
        Path::new("a.csv"),
        SensorySet::MotorPosVel,
        &table(time, pi.clone(), None),
    )
    .unwrap_err();
    assert_eq!(
        err,
        LogError::TimeNotIncreasing {
            path: "a.csv".into(),
            line: 7
        }
    );
    let mut time = ms(40);
    for t in &mut time[20..] {
        *t += 0.5e-3;
    }
    let err = LogData::from_table(
        Path::new("a.csv"),
        SensorySet::MotorPosVel,
        &table(time, pi.clone(), None),
    )
    .unwrap_err();
    assert!(matches!(err, LogError::NonUniformTime { line: 22, .. }), "{err}");
    assert!(err.to_string().contains("a.csv: line 22"), "{err}");
    let err = LogData::from_table(
        Path::new("a.csv"),
        SensorySet::BioInspired,
        &table(ms(40), pi, None),
    )
    .unwrap_err();
    assert!(err.to_string().contains("tendon1_tension_n"), "{err}");
    let few = table(ms(10), vec![std::f64::consts::PI; 10], None);
    assert!(matches!(
        LogData::from_table(Path::new("a.csv"), SensorySet::MotorPosVel, &few),
        Err(LogError::TooFewRows { rows: 10, .. })
    ));
}

/// A babbling-like joint angle: a slow sweep between the stops, `n` rows.
fn sweep(n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| std::f64::consts::PI + 1.2 * (k as f64 * 0.05).sin())
        .collect()
}

/// `t` without the data rows `drop` (0-based).
fn without_rows(t: &SignalTable, drop: impl Fn(usize) -> bool) -> SignalTable {
    SignalTable::from_columns(
        t.names()
            .iter()
            .map(|n| {
                let v = t.column(n).unwrap();
                let kept = v
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| !drop(*k))
                    .map(|(_, &x)| x)
                    .collect();
                (n.clone(), kept)
            })
            .collect(),
    )
    .unwrap()
}

#[test]
fn short_gaps_are_filled_by_interpolation_and_counted() {
    let n = 200;
    let full = table(ms(n), sweep(n), None);
    // One sample missing at row 10, three (the most filled) at rows 50–52, two at 120–121.
    let dropped = |k: usize| k == 10 || (50..53).contains(&k) || (120..122).contains(&k);
    let holes = without_rows(&full, dropped);
    assert_eq!(holes.len(), n - 6);
    let log = LogData::from_table(Path::new("h.csv"), SensorySet::MotorPosVel, &holes).unwrap();
    assert_eq!(log.interpolated, 6);
    // The filled rows are on the grid but left out of the fit: the rows trained on are the file's.
    assert_eq!((log.rows, log.grid_rows, log.excluded_filled), (n - 6, n, 6));
    assert_eq!(log.joint_angle_rad.len(), n - 6);
    assert_eq!(log.segments, vec![n - 6]);
    assert!(log.gaps.is_empty() && log.dropped_segments.is_empty() && !log.resampled);
    assert_eq!(log.joint_angle_rad, holes.column(JOINT_ANGLE_COLUMN).unwrap());
    let first_input = SensorySet::MotorPosVel.signals()[0].column_name();
    assert_eq!(log.inputs[0], holes.column(first_input).unwrap());
    assert!((log.duration_s - n as f64 * 1e-3).abs() < 1e-9);
    // Evaluation fills the same rows; the filled values are linear interpolations (exact for a linear column),
    // the joint angle between its neighbours.
    let prepared = with_derived_inputs(
        Path::new("h.csv"),
        SensorySet::MotorPosVel,
        &holes,
        &LogOptions::default(),
    )
    .unwrap();
    assert_eq!((prepared.table.len(), prepared.grid.interpolated), (n, 6));
    assert_eq!(prepared.grid.filled.iter().filter(|&&f| f).count(), 6);
    assert!(prepared.grid.filled[10] && prepared.grid.filled[52] && !prepared.grid.filled[53]);
    for (k, &v) in prepared.table.column(first_input).unwrap().iter().enumerate() {
        assert!((v - k as f64).abs() < 1e-9, "row {k}: {v}");
    }
    let time = prepared.table.column(TIME_COLUMN).unwrap();
    assert!((time[51] - 51e-3).abs() < 1e-12);
    let angle = full.column(JOINT_ANGLE_COLUMN).unwrap();
    let filled = prepared.table.column(JOINT_ANGLE_COLUMN).unwrap();
    let (lo, hi) = (angle[49].min(angle[53]), angle[49].max(angle[53]));
    assert!((50..53).all(|k| (lo..=hi).contains(&filled[k])));
    // A rate derived across a filled gap runs on the filled grid: the file's rows get the rate of the
    // complete column (to the interpolation's error), not of a column with a jump.
    let motor: Vec<f64> = (0..n).map(|k| 0.3 * (k as f64 * 1e-3)).collect();
    let angles_only = |drop: &dyn Fn(usize) -> bool| {
        let t = SignalTable::from_columns(vec![
            (TIME_COLUMN.to_string(), ms(n)),
            (JOINT_ANGLE_COLUMN.to_string(), sweep(n)),
            ("motor1_angle_rad".to_string(), motor.clone()),
            (
                "motor2_angle_rad".to_string(),
                motor.iter().map(|m| 2.0 * m).collect(),
            ),
        ])
        .unwrap();
        without_rows(&t, drop)
    };
    let read = |drop: &dyn Fn(usize) -> bool| {
        LogData::from_table(Path::new("h.csv"), SensorySet::MotorPosVel, &angles_only(drop)).unwrap()
    };
    let (gapped, complete) = (read(&dropped), read(&|_| false));
    assert_eq!(gapped.derived.len(), 2);
    let kept: Vec<usize> = (0..n).filter(|&k| !dropped(k)).collect();
    for (i, column) in gapped.inputs.iter().enumerate() {
        for (j, &k) in kept.iter().enumerate() {
            assert!(
                (column[j] - complete.inputs[i][k]).abs() < 1e-3,
                "input {i} row {k}: {} against {}",
                column[j],
                complete.inputs[i][k]
            );
        }
    }
}

#[test]
fn a_long_gap_splits_the_log_and_no_rate_is_derived_across_it() {
    let n = 300;
    // Motor angles only: the velocities are derived.
    let motor: Vec<f64> = (0..n).map(|k| 0.5 * (k as f64 * 0.02).sin()).collect();
    let full = SignalTable::from_columns(vec![
        (TIME_COLUMN.to_string(), ms(n)),
        (JOINT_ANGLE_COLUMN.to_string(), sweep(n)),
        ("motor1_angle_rad".to_string(), motor.clone()),
        ("motor2_angle_rad".to_string(), motor.iter().map(|m| -m).collect()),
    ])
    .unwrap();
    // Four samples missing at 100–103 (one more than is filled): a split. Rows 200–201 kept between two long
    // gaps: a segment of 2 rows, fewer than the 3 the velocity filter needs.
    let dropped = |k: usize| (100..104).contains(&k) || (190..200).contains(&k) || (202..210).contains(&k);
    let t = without_rows(&full, dropped);
    let log = LogData::from_table(Path::new("s.csv"), SensorySet::MotorPosVel, &t).unwrap();
    assert_eq!(log.interpolated, 0);
    assert_eq!(
        log.gaps.iter().map(|g| (g.line, g.missed)).collect::<Vec<_>>(),
        vec![(102, 4), (188, 10), (190, 8)]
    );
    assert_eq!(
        log.dropped_segments,
        vec![DroppedSegment {
            line: 188,
            rows: 2,
            needed: 3
        }]
    );
    assert_eq!(log.excluded_short_segments, 2);
    assert_eq!(log.segments, vec![100, 86, 90]);
    assert_eq!(log.joint_angle_rad.len(), 276);
    assert!((log.duration_s - 276e-3).abs() < 1e-9);
    // Each segment's velocity is derived from that segment alone: the filter starts afresh after each gap.
    let index = SensorySet::MotorPosVel
        .signals()
        .iter()
        .position(|s| s.column_name() == "motor1_velocity_rad_per_s")
        .unwrap();
    let velocity = &log.inputs[index];
    let mut start = 0;
    for (seg, first_row) in log.segments.iter().zip([0, 104, 210]) {
        let alone = host_sim::derived_rate(&motor[first_row..first_row + seg], 1e-3);
        assert_eq!(
            velocity[start..start + seg],
            alone[..],
            "segment from row {first_row}"
        );
        assert_eq!(velocity[start], 0.0, "a fresh filter's first rate");
        start += seg;
    }
    // Evaluation reads the same segments and leaves out the same short one.
    let prepared = with_derived_inputs(
        Path::new("s.csv"),
        SensorySet::MotorPosVel,
        &t,
        &LogOptions::default(),
    )
    .unwrap();
    assert_eq!(
        prepared.grid.segments.iter().map(|r| r.len()).collect::<Vec<_>>(),
        log.segments
    );
    assert_eq!(prepared.dropped_segments, log.dropped_segments);
    assert_eq!(
        prepared.table.column("motor1_velocity_rad_per_s").unwrap(),
        velocity.as_slice()
    );
    // With every column logged nothing is derived, so no segment is too short.
    let logged = table(ms(n), sweep(n), None);
    let log = LogData::from_table(
        Path::new("s.csv"),
        SensorySet::MotorPosVel,
        &without_rows(&logged, dropped),
    )
    .unwrap();
    assert!(log.dropped_segments.is_empty());
    assert_eq!(log.segments, vec![100, 86, 2, 90]);
}

#[test]
fn resampling_interpolates_every_column_onto_a_uniform_grid() {
    let n = 400;
    let period = 1e-3;
    // Timestamps off by up to ±20 % of the period: too irregular to read as logged.
    let time: Vec<f64> = (0..n)
        .map(|k| {
            let hash = ((k as u64).wrapping_mul(2_654_435_761) >> 7) % 1000;
            k as f64 * period + 0.2 * period * (hash as f64 / 500.0 - 1.0)
        })
        .collect();
    let columns = |time: &[f64]| {
        SignalTable::from_columns(vec![
            (TIME_COLUMN.to_string(), time.to_vec()),
            (
                JOINT_ANGLE_COLUMN.to_string(),
                time.iter().map(|t| std::f64::consts::PI + 2.0 * t).collect(),
            ),
            (
                "motor1_angle_rad".to_string(),
                time.iter().map(|t| 3.0 * t).collect(),
            ),
            ("motor2_angle_rad".to_string(), time.iter().map(|t| -t).collect()),
            (
                "motor1_velocity_rad_per_s".to_string(),
                time.iter().map(|t| 1.0 + t).collect(),
            ),
            (
                "motor2_velocity_rad_per_s".to_string(),
                time.iter().map(|t| 5.0 * t).collect(),
            ),
        ])
        .unwrap()
    };
    let t = columns(&time);
    let err = LogData::from_table(Path::new("r.csv"), SensorySet::MotorPosVel, &t).unwrap_err();
    assert!(matches!(err, LogError::NonUniformTime { .. }), "{err}");
    assert!(err.to_string().contains("--resample"), "{err}");
    let median = LogOptions {
        resample: Some(Resample::MedianPeriod),
    };
    let log = LogData::from_table_with(Path::new("r.csv"), SensorySet::MotorPosVel, &t, &median).unwrap();
    assert!(log.resampled);
    assert_eq!(log.sample_period_s, log.median_step_s);
    assert!((log.sample_period_s - period).abs() < 0.1 * period);
    // Every column is linear in time, so the grid's values are exact: motor 1 = 3 t on t = t0 + k·T.
    for (k, &v) in log.inputs[0].iter().enumerate() {
        let t_k = time[0] + k as f64 * log.sample_period_s;
        assert!(
            (v - 3.0 * t_k).abs() < 1e-12,
            "row {k}: {v} against {}",
            3.0 * t_k
        );
    }
    let last = time[0] + (log.grid_rows - 1) as f64 * log.sample_period_s;
    assert!(last <= time[n - 1] && time[n - 1] - last < log.sample_period_s);
    // At a given period: 2 ms, half the rows.
    let two = LogOptions {
        resample: Some(Resample::Period(2e-3)),
    };
    let log = LogData::from_table_with(Path::new("r.csv"), SensorySet::MotorPosVel, &t, &two).unwrap();
    assert_eq!(log.sample_period_s, 2e-3);
    assert!(
        (log.grid_rows as i64 - (n / 2) as i64).abs() <= 1,
        "{}",
        log.grid_rows
    );
    let motor2 = SensorySet::MotorPosVel
        .signals()
        .iter()
        .position(|s| s.column_name() == "motor2_angle_rad")
        .unwrap();
    for (k, &v) in log.inputs[motor2].iter().enumerate() {
        assert!((v + (time[0] + k as f64 * 2e-3)).abs() < 1e-12, "row {k}: {v}");
    }
    // A period outside 0.1–100 ms is refused, naming the file and the unit to give.
    let bad = LogOptions {
        resample: Some(Resample::Period(1.0)),
    };
    let err = LogData::from_table_with(Path::new("r.csv"), SensorySet::MotorPosVel, &t, &bad).unwrap_err();
    assert_eq!(
        err,
        LogError::BadResamplePeriod {
            path: "r.csv".into(),
            period_s: 1.0
        }
    );
    assert!(
        err.to_string().contains("r.csv") && err.to_string().contains("1ms"),
        "{err}"
    );
    // Resampling still splits at a long gap, and each segment starts its own grid.
    let mut gapped = time.clone();
    for v in &mut gapped[200..] {
        *v += 0.05;
    }
    let log = LogData::from_table_with(
        Path::new("r.csv"),
        SensorySet::MotorPosVel,
        &columns(&gapped),
        &median,
    )
    .unwrap();
    assert_eq!(log.gaps.len(), 1);
    assert_eq!(log.segments.len(), 2);
    assert_eq!(log.gaps[0].line, 202);
    // Evaluation resamples the same way.
    let prepared = with_derived_inputs(Path::new("r.csv"), SensorySet::MotorPosVel, &t, &median).unwrap();
    assert_eq!(
        prepared.table.column("motor1_angle_rad").unwrap().len(),
        LogData::from_table_with(Path::new("r.csv"), SensorySet::MotorPosVel, &t, &median)
            .unwrap()
            .grid_rows
    );
}

#[test]
fn duration_is_rows_times_the_sample_period() {
    let t = table(ms(15_000), sweep(15_000), None);
    let log = LogData::from_table(Path::new("log.csv"), SensorySet::MotorPosVel, &t).unwrap();
    assert!((log.sample_period_s - 1e-3).abs() < 1e-12);
    assert!(
        (log.duration_s - 15_000.0 * log.sample_period_s).abs() < 1e-9,
        "{}",
        log.duration_s
    );
    assert!(
        (log.duration_s - 15.0).abs() < 1e-9,
        "not 14.999 s: {}",
        log.duration_s
    );
}

#[test]
fn timestamp_jitter_within_the_tolerance_and_float32_time_are_accepted() {
    let n = 15_000;
    let period = 1e-3;
    // Up to ±2 % of the period on every timestamp, alternating in sign with a pseudo-random size: steps differ
    // from the period by up to 4 %.
    let jitter = |k: usize| {
        let sign = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
        0.02 * period * sign * (((k * 7919) % 101) as f64 / 100.0)
    };
    let jittered: Vec<f64> = (0..n).map(|k| k as f64 * period + jitter(k)).collect();
    let worst = jittered
        .windows(2)
        .map(|w| ((w[1] - w[0]) - period).abs() / period)
        .fold(0.0, f64::max);
    assert!(
        worst > 0.03 && worst < TIME_STEP_TOLERANCE,
        "the test jitters: {worst}"
    );
    let got = sample_period(Path::new("j.csv"), &jittered).unwrap();
    assert!((got - period).abs() < 0.02 * period, "median step {got}");
    // A float32 time column: each value rounded to f32 (at 15 s its spacing is ~1e-6 s).
    let float32: Vec<f64> = (0..n).map(|k| f64::from((k as f64 * period) as f32)).collect();
    assert!(float32
        .windows(2)
        .any(|w| (w[1] - w[0] - period).abs() > 1e-6 * period));
    let got = sample_period(Path::new("f.csv"), &float32).unwrap();
    assert!((got - period).abs() < 1e-3 * period, "{got}");
    let log = LogData::from_table(
        Path::new("f.csv"),
        SensorySet::MotorPosVel,
        &table(float32, sweep(n), None),
    )
    .unwrap();
    assert_eq!(log.rows, n);
    // A step beyond the tolerance is a gap, named by its line and measured against the median.
    let mut gap = ms(100);
    for t in &mut gap[50..] {
        *t += (TIME_STEP_TOLERANCE + 0.01) * period;
    }
    match sample_period(Path::new("g.csv"), &gap).unwrap_err() {
        LogError::NonUniformTime {
            line,
            step_s,
            expected_step_s,
            ..
        } => {
            assert_eq!(line, 52);
            assert!((expected_step_s - period).abs() < 1e-12);
            assert!((step_s - (1.0 + TIME_STEP_TOLERANCE + 0.01) * period).abs() < 1e-12);
        }
        e => panic!("{e}"),
    }
}

#[test]
fn a_sample_period_outside_the_plausible_range_says_which_unit_to_give() {
    let n = 40;
    let in_ms: Vec<f64> = (0..n).map(|k| k as f64).collect();
    let err = LogData::from_table(
        Path::new("ms.csv"),
        SensorySet::MotorPosVel,
        &table(in_ms, sweep(n), None),
    )
    .unwrap_err();
    assert_eq!(
        err,
        LogError::ImplausibleSamplePeriod {
            path: "ms.csv".into(),
            period_s: 1.0
        }
    );
    let text = err.to_string();
    assert!(
        text.contains("ms.csv") && text.contains("time_s") && text.contains("1 s"),
        "{text}"
    );
    assert!(text.contains(r#""unit": "ms""#), "{text}");
    let in_us: Vec<f64> = (0..n).map(|k| k as f64 * 1e-6).collect();
    let text = sample_period(Path::new("us.csv"), &in_us)
        .unwrap_err()
        .to_string();
    assert!(text.contains("µs") && text.contains("1e-6"), "{text}");
    let (lo, hi) = SAMPLE_PERIOD_RANGE_S;
    for period in [lo * 1.001, 1e-3, hi * 0.999] {
        let t: Vec<f64> = (0..n).map(|k| k as f64 * period).collect();
        let got = sample_period(Path::new("ok.csv"), &t).unwrap();
        assert!((got - period).abs() < 1e-9 * period, "{period}");
    }
    for period in [lo * 0.9, hi * 1.1] {
        let t: Vec<f64> = (0..n).map(|k| k as f64 * period).collect();
        assert!(matches!(
            sample_period(Path::new("no.csv"), &t),
            Err(LogError::ImplausibleSamplePeriod { .. })
        ));
    }
}

#[test]
fn a_joint_angle_mostly_outside_the_stops_suggests_degrees_or_an_offset_of_pi() {
    let n = 200;
    let pi = std::f64::consts::PI;
    let check = |angle: Vec<f64>, degrees: bool, offset_rad: f64, needle: &str| {
        let err = LogData::from_table(
            Path::new("x.csv"),
            SensorySet::MotorPosVel,
            &table(ms(n), angle, None),
        )
        .unwrap_err();
        let LogError::JointAngleOutsideStops {
            outside,
            rows,
            likely_fix,
            ..
        } = &err
        else {
            panic!("{err}")
        };
        assert_eq!(*rows, n);
        assert!(
            *outside as f64 > MAX_OUTSIDE_STOPS_FRACTION * n as f64,
            "{outside}"
        );
        let fix = likely_fix.unwrap_or_else(|| panic!("{err}"));
        assert_eq!((fix.degrees, fix.offset_rad), (degrees, offset_rad), "{err}");
        assert_eq!(fix.inside_fraction, 1.0);
        let text = err.to_string();
        assert!(
            text.contains("x.csv") && text.contains(JOINT_ANGLE_COLUMN) && text.contains(needle),
            "{text}"
        );
    };
    check(
        sweep(n).iter().map(|x| x.to_degrees()).collect(),
        true,
        0.0,
        r#""unit": "deg""#,
    );
    check(
        sweep(n).iter().map(|x| x - pi).collect(),
        false,
        pi,
        "offset of π",
    );
    check(
        sweep(n).iter().map(|x| x + pi).collect(),
        false,
        -pi,
        "offset of −π",
    );
    check(
        sweep(n).iter().map(|x| (x - pi).to_degrees()).collect(),
        true,
        pi,
        "degrees and an offset",
    );
    // No simple conversion fits: the message still names both likely causes.
    let err = LogData::from_table(
        Path::new("x.csv"),
        SensorySet::MotorPosVel,
        &table(ms(n), vec![-100.0; n], None),
    )
    .unwrap_err();
    assert!(
        matches!(err, LogError::JointAngleOutsideStops { likely_fix: None, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("degrees? an offset of π?"), "{err}");
}

#[test]
fn too_few_rows_after_the_exclusions_says_why() {
    let n = 40;
    let mut angle = sweep(n);
    for a in &mut angle[..15] {
        *a = 5.0;
    }
    let exclude: Vec<f64> = (0..n)
        .map(|k| if (15..25).contains(&k) { 1.0 } else { 0.0 })
        .collect();
    let err = LogData::from_table(
        Path::new("few.csv"),
        SensorySet::MotorPosVel,
        &table(ms(n), angle, Some(exclude)),
    )
    .unwrap_err();
    assert_eq!(
        err,
        LogError::TooFewRows {
            path: "few.csv".into(),
            rows: 15,
            total: 40,
            outside_stops: 15,
            flagged: 10
        }
    );
    let text = err.to_string();
    assert!(
        text.contains("15 of 40 rows")
            && text.contains("15 with the joint angle outside")
            && text.contains("10 flagged"),
        "{text}"
    );
}

#[test]
fn a_missing_column_suggests_a_map_entry_and_lists_the_logs_columns() {
    let t = SignalTable::from_columns(vec![
        (TIME_COLUMN.to_string(), ms(40)),
        (JOINT_ANGLE_COLUMN.to_string(), sweep(40)),
        ("enc1".to_string(), vec![0.0; 40]),
    ])
    .unwrap();
    let err = LogData::from_table(Path::new("r.csv"), SensorySet::MotorPosVel, &t).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("r.csv") && text.contains("`motor1_angle_rad`") && text.contains("--map"),
        "{text}"
    );
    assert!(
        text.contains(r#"{"motor1_angle_rad": {"column":"#) && text.contains("`enc1`"),
        "{text}"
    );
}

#[test]
fn with_derived_inputs_adds_the_rates_training_derives_and_checks_the_time_column() {
    let n = 40;
    let angle: Vec<f64> = (0..n).map(|k| 0.3 * (k as f64 * 1e-3).powi(2)).collect();
    let columns = |time: Vec<f64>| {
        SignalTable::from_columns(vec![
            (TIME_COLUMN.to_string(), time),
            (JOINT_ANGLE_COLUMN.to_string(), sweep(n)),
            ("motor1_angle_rad".to_string(), angle.clone()),
            ("motor2_angle_rad".to_string(), angle.clone()),
        ])
        .unwrap()
    };
    let t = columns(ms(n));
    let prepared = with_derived_inputs(
        Path::new("e.csv"),
        SensorySet::MotorPosVel,
        &t,
        &LogOptions::default(),
    )
    .unwrap();
    let (with, derived) = (prepared.table, prepared.derived);
    let training = LogData::from_table(Path::new("e.csv"), SensorySet::MotorPosVel, &t).unwrap();
    assert_eq!(derived, training.derived);
    for (signal, trained) in SensorySet::MotorPosVel.signals().iter().zip(&training.inputs) {
        assert_eq!(
            with.column(signal.column_name()).unwrap(),
            trained.as_slice(),
            "{signal:?}"
        );
    }
    // The irregular step training refuses, evaluation refuses too.
    let mut gap = ms(n);
    for v in &mut gap[30..] {
        *v += 0.5e-3;
    }
    let t = columns(gap);
    let options = LogOptions::default();
    assert_eq!(
        with_derived_inputs(Path::new("e.csv"), SensorySet::MotorPosVel, &t, &options).unwrap_err(),
        LogData::from_table(Path::new("e.csv"), SensorySet::MotorPosVel, &t).unwrap_err()
    );
    // Without a time column nothing can be derived: the error names the time column.
    let no_time = SignalTable::from_columns(vec![("motor1_angle_rad".to_string(), angle.clone())]).unwrap();
    let err =
        with_derived_inputs(Path::new("e.csv"), SensorySet::MotorPosVel, &no_time, &options).unwrap_err();
    assert!(
        matches!(&err, LogError::MissingColumn { column, .. } if column == TIME_COLUMN),
        "{err}"
    );
}

#[test]
fn a_nan_in_a_column_the_set_does_not_read_does_not_block_training() {
    let n = 40;
    let angle = sweep(n);
    let mut text =
        String::from("time_s,joint_angle_rad,motor1_angle_rad,motor2_angle_rad,note,tendon1_tension_n\n");
    for (k, a) in angle.iter().enumerate() {
        let note = match k {
            3 => "NaN".to_string(),
            4 => String::new(),
            5 => "calibrating".to_string(),
            _ => "1".to_string(),
        };
        text.push_str(&format!("{},{a},{k},{k},{note},NaN\n", k as f64 * 1e-3));
    }
    let read = columns_read(SensorySet::MotorPosVel, None);
    let checked = |name: &str| read.iter().any(|r| r == name);
    assert!(checked("motor1_angle_rad") && checked("motor1_velocity_rad_per_s") && checked(EXCLUDE_COLUMN));
    assert!(!checked("note") && !checked("tendon1_tension_n"));
    let table = SignalTable::from_csv_text_checking(&text, "r.csv", checked).unwrap();
    assert!(table.column("note").unwrap()[3].is_nan() && table.column("note").unwrap()[6] == 1.0);
    let log = LogData::from_table(Path::new("r.csv"), SensorySet::MotorPosVel, &table).unwrap();
    assert_eq!(log.rows, n);
    assert_eq!(log.inputs[0], (0..n).map(|k| k as f64).collect::<Vec<_>>());
    // The bio set reads the tensions: the same file is refused there, naming line and column.
    let read = columns_read(SensorySet::BioInspired, None);
    let err = SignalTable::from_csv_text_checking(&text, "r.csv", |name| read.iter().any(|r| r == name))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("r.csv") && err.contains("line 2") && err.contains("tendon1_tension_n"),
        "{err}"
    );
    // A table read without checks: LogData still finds a NaN it would train on, by line and column.
    let unchecked = SignalTable::from_csv_text_checking(&text, "r.csv", |_| false).unwrap();
    assert_eq!(
        LogData::from_table(Path::new("r.csv"), SensorySet::BioInspired, &unchecked).unwrap_err(),
        LogError::NonFinite {
            path: "r.csv".into(),
            line: 2,
            column: "tendon1_tension_n".into()
        }
    );
    // Through a map, the log's own names are the ones checked; an entry for an unread signal is not.
    let mut map = ColumnMap::default();
    for (key, column) in [("motor1_angle_rad", "enc1"), ("tendon1_tension_n", "adc1")] {
        map.columns.insert(
            key.into(),
            ColumnSource {
                column: column.into(),
                unit: None,
                counts_per_rev: None,
                gain: None,
                offset: 0.0,
            },
        );
    }
    let read = columns_read(SensorySet::MotorPosVel, Some(&map));
    assert!(read.contains(&"enc1".to_string()) && !read.contains(&"motor1_angle_rad".to_string()));
    assert!(!read.contains(&"adc1".to_string()) && read.contains(&"motor2_angle_rad".to_string()));
}

#[test]
fn a_constant_joint_angle_or_input_is_refused_naming_the_column() {
    let n = 40;
    let err = LogData::from_table(
        Path::new("c.csv"),
        SensorySet::MotorPosVel,
        &table(ms(n), vec![3.0; n], None),
    )
    .unwrap_err();
    assert_eq!(
        err,
        LogError::ConstantColumn {
            path: "c.csv".into(),
            column: JOINT_ANGLE_COLUMN.into(),
            value: 3.0
        }
    );
    assert!(
        err.to_string().contains("c.csv") && err.to_string().contains("move the joint"),
        "{err}"
    );
    let mut columns = vec![
        (TIME_COLUMN.to_string(), ms(n)),
        (JOINT_ANGLE_COLUMN.to_string(), sweep(n)),
    ];
    for s in SensorySet::MotorPosVel.signals() {
        columns.push((s.column_name().to_string(), (0..n).map(|k| k as f64).collect()));
    }
    columns[3].1 = vec![0.25; n];
    let err = LogData::from_table(
        Path::new("c.csv"),
        SensorySet::MotorPosVel,
        &SignalTable::from_columns(columns).unwrap(),
    )
    .unwrap_err();
    assert!(
        matches!(&err, LogError::ConstantColumn { column, value, .. }
            if column == SensorySet::MotorPosVel.signals()[1].column_name() && *value == 0.25),
        "{err}"
    );
    assert!(err.to_string().contains("sensor connected"), "{err}");
}

#[test]
fn a_column_map_converts_and_renames_the_users_columns() {
    let user = SignalTable::from_columns(vec![
        ("t_ms".to_string(), vec![0.0, 1.0, 2.0]),
        ("enc1".to_string(), vec![0.0, 1024.0, 2048.0]),
        ("theta_deg".to_string(), vec![0.0, 90.0, -90.0]),
        ("adc".to_string(), vec![100.0, 200.0, 300.0]),
        ("note".to_string(), vec![7.0, 7.0, 7.0]),
    ])
    .unwrap();
    let entry = |column: &str| ColumnSource {
        column: column.to_string(),
        unit: None,
        counts_per_rev: None,
        gain: None,
        offset: 0.0,
    };
    let mut map = ColumnMap::default();
    map.columns.insert(
        TIME_COLUMN.into(),
        ColumnSource {
            unit: Some("ms".into()),
            ..entry("t_ms")
        },
    );
    map.columns.insert(
        "motor1_angle_rad".into(),
        ColumnSource {
            counts_per_rev: Some(4096.0),
            ..entry("enc1")
        },
    );
    map.columns.insert(
        JOINT_ANGLE_COLUMN.into(),
        ColumnSource {
            unit: Some("deg".into()),
            offset: std::f64::consts::PI,
            ..entry("theta_deg")
        },
    );
    map.columns.insert(
        "tendon1_tension_n".into(),
        ColumnSource {
            gain: Some(0.5),
            offset: -10.0,
            ..entry("adc")
        },
    );
    let t = map
        .apply(Path::new("m.json"), Path::new("log.csv"), &user)
        .unwrap();
    assert_eq!(t.column(TIME_COLUMN).unwrap(), &[0.0, 1e-3, 2e-3]);
    let quarter = std::f64::consts::FRAC_PI_2;
    assert_eq!(
        t.column("motor1_angle_rad").unwrap(),
        &[0.0, quarter, 2.0 * quarter]
    );
    let x1 = t.column(JOINT_ANGLE_COLUMN).unwrap();
    assert!((x1[1] - 1.5 * std::f64::consts::PI).abs() < 1e-12);
    assert_eq!(t.column("tendon1_tension_n").unwrap(), &[40.0, 90.0, 140.0]);
    assert_eq!(
        t.column("note").unwrap(),
        &[7.0, 7.0, 7.0],
        "unmapped columns are kept"
    );
    assert!(t.column("enc1").is_none(), "a mapped source is not kept twice");

    let mut typo = map.clone();
    typo.columns.insert("motor_angle".into(), entry("enc1"));
    let err = typo
        .apply(Path::new("m.json"), Path::new("log.csv"), &user)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("m.json") && err.contains("`motor_angle`") && err.contains("motor1_angle_rad"),
        "{err}"
    );
    let mut two = map.clone();
    two.columns.insert(
        "motor2_angle_rad".into(),
        ColumnSource {
            gain: Some(2.0),
            unit: Some("deg".into()),
            ..entry("enc1")
        },
    );
    assert!(two
        .apply(Path::new("m.json"), Path::new("log.csv"), &user)
        .is_err());
    let mut missing = map;
    missing.columns.insert("motor2_angle_rad".into(), entry("enc2"));
    let err = missing
        .apply(Path::new("m.json"), Path::new("log.csv"), &user)
        .unwrap_err()
        .to_string();
    assert!(err.contains("`enc2`") && err.contains("log.csv"), "{err}");
}

#[test]
fn a_toml_map_reads_as_the_same_json_map() {
    let dir = std::env::temp_dir().join(format!("insideout-map-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("map.json");
    let toml_path = dir.join("map.toml");
    std::fs::write(
        &json,
        r#"{"time_s": {"column": "t", "unit": "ms"}, "motor1_angle_rad": {"column": "enc1", "counts_per_rev": 4096},
           "tendon1_tension_n": {"column": "adc1", "gain": 0.25, "offset": -3.5}}"#,
    )
    .unwrap();
    std::fs::write(
        &toml_path,
        "[time_s]\ncolumn = \"t\"\nunit = \"ms\"\n\n[motor1_angle_rad]\ncolumn = \"enc1\"\ncounts_per_rev = 4096\n\n\
         [tendon1_tension_n]\ncolumn = \"adc1\"\ngain = 0.25\noffset = -3.5\n",
    )
    .unwrap();
    let from_json = ColumnMap::read(&json).unwrap();
    let from_toml = ColumnMap::read(&toml_path).unwrap();
    assert_eq!(from_json.columns.len(), 3);
    assert_eq!(from_json, from_toml);
    // A TOML map given a JSON name is refused as JSON, naming the file.
    let misnamed = dir.join("toml-in-disguise.json");
    std::fs::copy(&toml_path, &misnamed).unwrap();
    let err = ColumnMap::read(&misnamed).unwrap_err().to_string();
    assert!(
        err.contains("toml-in-disguise.json") && err.contains("not a column map (JSON"),
        "{err}"
    );
    let err = ColumnMap::read(&dir.join("missing.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("missing.toml") && err.contains("cannot read"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
