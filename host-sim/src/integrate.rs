//! Time integration: explicit Euler (the paper's scheme, SPEC §1.5), an optional fixed-step RK4
//! (improvement, SPEC §9.15), the babbling hard-stop rule, and the non-finite-state check.

use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::plant::{Plant, State, Tendons};

/// The fixed-step integration scheme. The input is held constant over each step (zero-order hold).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub enum Integrator {
    /// `X_{k+1} = X_k + dt·F(X_k, u_k)`, every component from the old state (SPEC §1.5; the default, faithful).
    #[default]
    Euler,
    /// Classical 4th-order Runge–Kutta with the input held over the step (SPEC §9.15, improvement).
    Rk4,
}

impl Integrator {
    /// Short label: `euler`, `rk4`.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Euler => "euler",
            Integrator::Rk4 => "rk4",
        }
    }
}

#[inline]
fn axpy(x: &State, h: f64, d: &State) -> State {
    [
        x[0] + h * d[0],
        x[1] + h * d[1],
        x[2] + h * d[2],
        x[3] + h * d[3],
        x[4] + h * d[4],
        x[5] + h * d[5],
    ]
}

/// One step of length `dt_s` from `x` with input `u` held. `tendons` must be `plant.tendons(x)` (the caller
/// usually needs them anyway, so `exp` is computed once per tendon per step for Euler).
#[inline]
pub fn step(
    plant: &Plant,
    integrator: Integrator,
    x: &State,
    tendons: &Tendons,
    u: [f64; 2],
    dt_s: f64,
) -> State {
    let k1 = plant.derivative_with(x, tendons, u);
    match integrator {
        Integrator::Euler => axpy(x, dt_s, &k1),
        Integrator::Rk4 => {
            let k2 = plant.derivative(&axpy(x, dt_s / 2.0, &k1), u);
            let k3 = plant.derivative(&axpy(x, dt_s / 2.0, &k2), u);
            let k4 = plant.derivative(&axpy(x, dt_s, &k3), u);
            let mut next = *x;
            for i in 0..6 {
                next[i] += dt_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            next
        }
    }
}

/// The babbling hard-stop rule (SPEC §1.5, §9.9), applied after the update of x1 and x2 from `x1_old_rad`:
/// - if `x1 ≤ LB`: `x1 = LB`, and if `x2 < 0`, `x2 = (LB − x1_old)/dt`;
/// - else if `x1 ≥ UB`: `x1 = UB`, and if `x2 > 0`, `x2 = (UB − x1_old)/dt`.
///
/// The velocity is therefore not zeroed on the impact step (it becomes the clipped displacement per step) and
/// reaches exactly 0 on the next step while the link stays pinned. The motors are unaffected.
#[inline]
pub fn apply_hard_stop(next: &mut State, x1_old_rad: f64, lower_rad: f64, upper_rad: f64, dt_s: f64) {
    if next[0] <= lower_rad {
        next[0] = lower_rad;
        if next[1] < 0.0 {
            next[1] = (lower_rad - x1_old_rad) / dt_s;
        }
    } else if next[0] >= upper_rad {
        next[0] = upper_rad;
        if next[1] > 0.0 {
            next[1] = (upper_rad - x1_old_rad) / dt_s;
        }
    }
}

/// Whether every component of `x` is finite.
#[inline]
pub fn is_finite(x: &State) -> bool {
    x.iter().all(|v| v.is_finite())
}

/// `Ok` if `x` is finite, else [`SimError::NonFiniteState`] naming `context`, the step and its time.
#[inline]
pub fn check_finite(x: &State, context: &dyn Fn() -> String, step: usize, dt_s: f64) -> Result<(), SimError> {
    if is_finite(x) {
        Ok(())
    } else {
        Err(SimError::NonFiniteState {
            context: context(),
            step,
            time_s: step as f64 * dt_s,
        })
    }
}

/// Open-loop states on the grid `t_k = k·dt_s`, `k = 0 … inputs.len()`, from `x0`, input `inputs[k]` held over
/// `[t_k, t_{k+1})`, with or without the hard stops at the plant's bounds (SPEC §1.5), the effects' drift clock
/// from 0. Returns
/// `inputs.len() + 1` states. This is the plain building block; [`crate::babbling::babble`] runs its own
/// allocation-free loop with the same steps.
pub fn simulate_open_loop(
    plant: &Plant,
    integrator: Integrator,
    x0: State,
    inputs: &[[f64; 2]],
    dt_s: f64,
    hard_stops: bool,
) -> Result<Vec<State>, SimError> {
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(SimError::InvalidParameter {
            name: "dt_s",
            value: dt_s,
            reason: "must be positive and finite",
        });
    }
    check_finite(
        &x0,
        &|| "open-loop simulation (initial state)".to_string(),
        0,
        dt_s,
    )?;
    let (lb, ub) = (
        plant.params().joint_angle_lower_bound_rad,
        plant.params().joint_angle_upper_bound_rad,
    );
    let mut plant = *plant;
    plant.start_effects(&x0, 0.0);
    let plant = &mut plant;
    let mut states = Vec::with_capacity(inputs.len() + 1);
    let mut x = x0;
    states.push(x);
    for (k, &u) in inputs.iter().enumerate() {
        let mut next = step(plant, integrator, &x, &plant.tendons(&x), u, dt_s);
        if hard_stops {
            apply_hard_stop(&mut next, x[0], lb, ub, dt_s);
        }
        check_finite(&next, &|| "open-loop simulation".to_string(), k + 1, dt_s)?;
        plant.advance_effects(&x, &next, dt_s);
        x = next;
        states.push(x);
    }
    Ok(states)
}
