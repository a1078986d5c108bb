//! Prints what the simulator's README reports: babbling acceptance statistics at 1, 5 and 15 s, and the
//! feedback-linearised tracking errors of every movement (main experiment, frequency and very-high variants).
//!
//! `cargo run -p host-sim --release --example report [seeds]` (default 20 seeds per babbling duration).

use std::time::Instant;

use host_sim::{babble, simulate_movement, BabblingConfig, Movement, MovementConfig, SimError};

fn main() -> Result<(), SimError> {
    let seeds: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    println!("babbling (seeds 0..{seeds}): duration, accepted first try, mean retries, max retries, mean time at stops");
    for duration_s in [1.0, 5.0, 15.0] {
        let (mut first, mut total, mut max, mut pinned) = (0u32, 0u64, 0u32, 0.0);
        for seed in 0..seeds {
            let b = babble(&BabblingConfig {
                duration_s,
                seed,
                ..BabblingConfig::default()
            })?;
            first += u32::from(b.retries == 0);
            total += u64::from(b.retries);
            max = max.max(b.retries);
            pinned += b.fraction_at_hard_stops();
        }
        let attempts = total + seeds;
        println!(
            "  {duration_s:>4} s: acceptance rate {:.3} ({} / {} attempts), first-try {first}/{seeds}, mean retries \
             {:.2}, max {max}, at stops {:.1}%",
            seeds as f64 / attempts as f64,
            seeds,
            attempts,
            total as f64 / seeds as f64,
            100.0 * pinned / seeds as f64
        );
    }
    let mut configs: Vec<(String, MovementConfig)> = Vec::new();
    for m in Movement::ALL {
        configs.push((format!("main {}", m.name()), MovementConfig::main(m, 0)));
    }
    for m in [Movement::AngleSinStiffSin, Movement::AngleSinStiffStep] {
        for f in [0.5, 2.0, 4.0] {
            configs.push((
                format!("{f} Hz {}", m.name()),
                MovementConfig::frequency_variant(m, f, 0)?,
            ));
        }
    }
    for m in Movement::ALL {
        configs.push((
            format!("very-high {}", m.name()),
            MovementConfig::very_high_stiffness(m, 0),
        ));
    }
    for m in Movement::ALL {
        let config = MovementConfig {
            integrator: host_sim::Integrator::Rk4,
            ..MovementConfig::main(m, 0)
        };
        configs.push((format!("rk4 closed loop {}", m.name()), config));
    }
    println!("movements (seed 0): n / trim / scored (excluded), max|x1−x1d| °, max|S−Sd| N·m/rad, tension N, torque N·m");
    for (label, config) in configs {
        let t0 = Instant::now();
        match simulate_movement(&config) {
            Ok(run) => println!(
                "  {label:<40} {} / {} / {} ({}), {:.3e}°, {:.3e}, [{:.0}, {:.0}], [{:.2}, {:.2}]  ({:.0} ms)",
                run.simulated_samples,
                run.trimmed_samples,
                run.recording.len(),
                run.excluded_out_of_bounds,
                run.max_angle_error_rad.to_degrees(),
                run.max_stiffness_error_nm_per_rad,
                run.tension_range_n.0,
                run.tension_range_n.1,
                run.torque_range_nm.0,
                run.torque_range_nm.1,
                t0.elapsed().as_secs_f64() * 1e3
            ),
            Err(e) => println!("  {label:<40} ERROR {e}"),
        }
    }
    Ok(())
}
