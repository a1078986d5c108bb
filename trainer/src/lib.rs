//! Levenberg–Marquardt training and evaluation of the insideOut estimator (SPEC §6).
