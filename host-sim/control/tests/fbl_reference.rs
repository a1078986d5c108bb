//! The generic feedback-linearising controller against the simulator's f64 reference
//! (`host_sim::FblController`), at states along simulated movements and perturbations of them, in both forms
//! (tension law, load cells), and its f32 instantiation against its f64 one.

use host_sim::controller::ReferenceSample;
use host_sim::{FblGains, Movement, MovementConfig, Plant, PlantParams, State};
use insideout_control::{
    ControlFault, FblController, JointState, MotorReadings, PlantConstants, Real, Reference, TensionReadings,
    PAPER_FBL_GAINS, PAPER_PLANT,
};

/// A state, the reference at it, and (for the load-cell form) the tensions and their rates the controller
/// reads.
struct Case {
    what: String,
    /// The state the controller is fed (possibly perturbed away from the plant's).
    fed: State,
    reference: ReferenceSample,
    tension_n: [f64; 2],
    rate_n_per_s: [f64; 2],
}

fn plant() -> Plant {
    Plant::new(PlantParams::default()).unwrap()
}

/// The tension law's rate of each tendon at `x`: ḟT = k_T·b_T·E·ṡ (SPEC §1.3), written out here from the
/// tendons' geometry.
fn tension_rates(plant: &Plant, x: &State) -> [f64; 2] {
    let p = plant.params();
    let c = p.tendon_stiffness_coeff_n * p.tendon_shape_coeff_per_m;
    let e = plant.tendons(x).exp_factor;
    let (rj, rm) = (p.joint_moment_arm_m, p.motor_moment_arm_m);
    [
        c * e[0] * (rm * x[3] - rj * x[1]),
        c * e[1] * (rm * x[5] + rj * x[1]),
    ]
}

/// States along each test movement under the reference controller (its own Euler loop, as `simulate_movement`
/// runs it), at a few steps, each also perturbed (fed-back angle, velocity and motor state off the plant's,
/// and the load cells' rates off the tension law's).
fn cases() -> Vec<Case> {
    let plant = plant();
    let mut cases = Vec::new();
    for movement in Movement::ALL {
        let config = MovementConfig::main(movement, 7);
        let reference = config.reference().unwrap();
        let controller = host_sim::FblController::new(plant, config.gains);
        let start = reference.at(0);
        let mut x = plant
            .static_tracking_state(start.angle_rad[0], start.stiffness_nm_per_rad[0])
            .unwrap();
        let picks = [0usize, 1, 2, 137, 480, 1_000, 1_733, 2_500];
        let last = *picks.last().unwrap();
        for k in 0..=last {
            let r = reference.at(k);
            if picks.contains(&k) {
                let tendons = plant.tendons(&x);
                assert!(
                    tendons.exp_factor.iter().all(|&e| e > 1.0),
                    "{movement:?} at step {k}: both tendons taut"
                );
                cases.push(Case {
                    what: format!("{movement:?} step {k}"),
                    fed: x,
                    reference: r,
                    tension_n: tendons.tension_n,
                    rate_n_per_s: tension_rates(&plant, &x),
                });
                let mut fed = x;
                fed[0] += 4e-3;
                fed[1] -= 0.07;
                fed[2] += 2e-3;
                fed[3] += 0.3;
                fed[5] -= 0.2;
                let rates = tension_rates(&plant, &x);
                cases.push(Case {
                    what: format!("{movement:?} step {k}, perturbed"),
                    fed,
                    // A reference away from the state, too.
                    reference: ReferenceSample {
                        angle_rad: [
                            r.angle_rad[0] - 0.02,
                            r.angle_rad[1] + 0.1,
                            r.angle_rad[2],
                            -1.5,
                            40.0,
                        ],
                        stiffness_nm_per_rad: [r.stiffness_nm_per_rad[0] + 3.0, -2.0, 11.0],
                    },
                    tension_n: [tendons.tension_n[0] * 1.01, tendons.tension_n[1] - 0.5],
                    rate_n_per_s: [rates[0] + 40.0, rates[1] * 0.9],
                });
            }
            let control = controller.control(&x, &plant.tendons(&x), &r).unwrap();
            x = core::array::from_fn(|i| x[i] + config.plant.dt_s * control.derivative[i]);
        }
    }
    cases
}

fn joint<F: Real>(x: &State) -> JointState<F> {
    JointState {
        angle_rad: F::of(x[0]),
        velocity_rad_per_s: F::of(x[1]),
    }
}

fn motors<F: Real>(x: &State) -> MotorReadings<F> {
    MotorReadings {
        angle_rad: [F::of(x[2]), F::of(x[4])],
        velocity_rad_per_s: [F::of(x[3]), F::of(x[5])],
    }
}

fn reference<F: Real>(r: &ReferenceSample) -> Reference<F> {
    Reference {
        angle_rad: r.angle_rad.map(F::of),
        stiffness_nm_per_rad: r.stiffness_nm_per_rad.map(F::of),
    }
}

fn readings<F: Real>(case: &Case) -> TensionReadings<F> {
    TensionReadings {
        tension_n: case.tension_n.map(F::of),
        rate_n_per_s: case.rate_n_per_s.map(F::of),
    }
}

fn generic<F: Real>() -> FblController<F> {
    FblController::new(PAPER_PLANT.to::<F>(), PAPER_FBL_GAINS.to::<F>())
}

fn reference_controller() -> host_sim::FblController {
    host_sim::FblController::new(plant(), FblGains::default())
}

/// Both torques within `relative` of the reference's, relative to the larger of the reference torques.
fn assert_close(what: &str, form: &str, got: [f64; 2], want: [f64; 2], relative: f64) {
    let scale = want[0].abs().max(want[1].abs());
    assert!(
        scale > 0.1,
        "{what}, {form}: reference torques {want:?} too small to compare relatively"
    );
    for m in 0..2 {
        assert!(
            (got[m] - want[m]).abs() <= relative * scale,
            "{what}, {form}, motor {}: {} vs reference {} (relative {:e})",
            m + 1,
            got[m],
            want[m],
            (got[m] - want[m]).abs() / scale
        );
    }
}

#[test]
fn the_paper_constants_are_the_simulators_default_plant_and_gains() {
    let p = PlantParams::default();
    let sim = plant();
    let c: PlantConstants<f64> = PAPER_PLANT;
    assert_eq!(c.joint_inertia_kg_m2, p.joint_inertia_kg_m2);
    assert_eq!(c.joint_damping_nms_per_rad, p.joint_damping_nms_per_rad);
    assert_eq!(c.gravity_torque_nm, sim.gravity_torque_nm());
    assert_eq!(c.joint_moment_arm_m, p.joint_moment_arm_m);
    assert_eq!(c.motor_inertia_kg_m2, p.motor_inertia_kg_m2);
    assert_eq!(c.motor_damping_nms_per_rad, p.motor_damping_nms_per_rad);
    assert_eq!(c.motor_moment_arm_m, p.motor_moment_arm_m);
    assert_eq!(c.tendon_stiffness_coeff_n, p.tendon_stiffness_coeff_n);
    assert_eq!(c.tendon_shape_coeff_per_m, p.tendon_shape_coeff_per_m);
    assert_eq!(c.dt_s, p.dt_s);
    assert!(c.is_valid());
    let g = FblGains::default();
    assert_eq!(PAPER_FBL_GAINS.position, g.position);
    assert_eq!(PAPER_FBL_GAINS.stiffness, g.stiffness);
}

#[test]
fn the_tension_law_form_in_f64_is_the_reference_controller() {
    let plant = plant();
    let reference_fbl = reference_controller();
    let fbl = generic::<f64>();
    let cases = cases();
    assert!(cases.len() >= 60);
    for case in &cases {
        let want = reference_fbl
            .torques(&case.fed, &plant.tendons(&case.fed), &case.reference)
            .unwrap();
        let got = fbl
            .torques(
                joint(&case.fed),
                &motors(&case.fed),
                None,
                &reference(&case.reference),
            )
            .unwrap();
        assert_close(&case.what, "tension law", got, want, 1e-9);
    }
}

#[test]
fn the_load_cell_form_in_f64_is_the_reference_controller() {
    let reference_fbl = reference_controller();
    let fbl = generic::<f64>();
    for case in &cases() {
        let terms = reference_fbl.lie_terms_from_load_cells(&case.fed, case.tension_n, case.rate_n_per_s);
        let want = reference_fbl
            .control_from_terms(&case.fed, &terms, &case.reference)
            .unwrap()
            .torque_nm;
        let got = fbl
            .torques(
                joint(&case.fed),
                &motors(&case.fed),
                Some(&readings(case)),
                &reference(&case.reference),
            )
            .unwrap();
        assert_close(&case.what, "load cells", got, want, 1e-9);
    }
}

#[test]
fn the_f32_controller_is_the_f64_one_to_a_relative_1e_3() {
    let (single, double) = (generic::<f32>(), generic::<f64>());
    for case in &cases() {
        for load_cells in [false, true] {
            let form = if load_cells { "load cells" } else { "tension law" };
            let want = double
                .torques(
                    joint(&case.fed),
                    &motors(&case.fed),
                    load_cells.then(|| readings(case)).as_ref(),
                    &reference(&case.reference),
                )
                .unwrap();
            let got = single
                .torques(
                    joint(&case.fed),
                    &motors(&case.fed),
                    load_cells.then(|| readings(case)).as_ref(),
                    &reference(&case.reference),
                )
                .unwrap();
            assert!(
                got.iter().all(|t| t.is_finite()),
                "{}, {form}: {got:?}",
                case.what
            );
            assert_close(&case.what, form, got.map(f64::from), want, 1e-3);
        }
    }
}

/// A state at x1 = π with the given tendon stretches (negative: slack), at rest.
fn state_with_stretches(stretch_m: [f64; 2]) -> State {
    let (x3, x5) = plant().motor_angles_for_stretch(std::f64::consts::PI, stretch_m);
    [std::f64::consts::PI, 0.0, x3, 0.0, x5, 0.0]
}

fn slack_fault<F: Real>(x: &State, tensions: Option<[f64; 2]>) -> Result<[F; 2], ControlFault> {
    let r = ReferenceSample {
        angle_rad: [std::f64::consts::PI, 0.0, 0.0, 0.0, 0.0],
        stiffness_nm_per_rad: [30.0, 0.0, 0.0],
    };
    let readings = tensions.map(|t| TensionReadings {
        tension_n: t.map(F::of),
        rate_n_per_s: [F::ZERO; 2],
    });
    generic::<F>().torques(joint(x), &motors(x), readings.as_ref(), &reference(&r))
}

#[test]
fn a_slack_tendon_is_a_fault_naming_it() {
    let reference_fbl = reference_controller();
    let plant = plant();
    let r = ReferenceSample {
        angle_rad: [std::f64::consts::PI, 0.0, 0.0, 0.0, 0.0],
        stiffness_nm_per_rad: [30.0, 0.0, 0.0],
    };
    // The tension law's form: a negative stretch.
    for (stretch, tendon) in [([-1e-3, 0.02], 1), ([0.02, -1e-3], 2), ([-1e-3, -2e-3], 1)] {
        let x = state_with_stretches(stretch);
        let want = ControlFault::SlackTendon { tendon };
        assert_eq!(slack_fault::<f64>(&x, None), Err(want), "stretches {stretch:?}");
        assert_eq!(
            slack_fault::<f32>(&x, None),
            Err(want),
            "f32, stretches {stretch:?}"
        );
        let reference = reference_fbl.torques(&x, &plant.tendons(&x), &r).unwrap_err();
        assert_eq!(reference.tendon, tendon, "the reference, stretches {stretch:?}");
    }
    // A tendon just taut (stretch 0 exactly: E = 1) is not slack.
    let just_taut = state_with_stretches([0.0, 0.02]);
    assert_eq!(plant.tendons(&just_taut).stretch_m[0], 0.0);
    assert!(slack_fault::<f64>(&just_taut, None).is_ok());

    // The load cells' form: a reading at or below 0 N, whatever the stretch.
    let taut = state_with_stretches([0.02, 0.02]);
    for (read, tendon) in [
        ([0.0, 50.0], 1),
        ([-3.0, 50.0], 1),
        ([50.0, 0.0], 2),
        ([50.0, -0.1], 2),
        ([0.0, 0.0], 1),
    ] {
        let want = ControlFault::SlackTendon { tendon };
        assert_eq!(
            slack_fault::<f64>(&taut, Some(read)),
            Err(want),
            "readings {read:?}"
        );
        assert_eq!(
            slack_fault::<f32>(&taut, Some(read)),
            Err(want),
            "f32, readings {read:?}"
        );
        let terms = reference_fbl.lie_terms_from_load_cells(&taut, read, [0.0; 2]);
        let reference = reference_fbl.control_from_terms(&taut, &terms, &r).unwrap_err();
        assert_eq!(reference.tendon, tendon, "the reference, readings {read:?}");
        assert_eq!(
            ControlFault::SlackTendon { tendon }.to_string(),
            format!("tendon {tendon} is slack")
        );
    }
    assert!(slack_fault::<f64>(&taut, Some([1e-3, 1e-3])).is_ok());
}
