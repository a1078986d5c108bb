//! The simulated plant of insideOut: a pendulum driven by two motors through exponential tendons (SPEC §1–§5).
