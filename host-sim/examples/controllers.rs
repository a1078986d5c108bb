//! Tracking of the portable controllers fed the true joint angle and velocity, beside the paper's controller on the
//! true state, for each movement and sensor preset: the quick look behind the gains of
//! `insideout_control::ControlSettings::recommended` (docs/closed-loop.md).
//!
//! `cargo run --release -p host-sim --example controllers -- [seconds] [sensors,…] [controllers,…] [fbl rate filter: parabola|Hz]`

use host_sim::control::{ControlLaw, ControlSettings, ControllerKind, RateFilter};
use host_sim::{
    simulate_closed_loop, simulate_with_controller, ClosedLoopConfig, ControllerTensions, Feedback, Movement,
    MovementConfig, PortableController, Precision, SensorPreset,
};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seconds: f64 = args.first().map_or(10.0, |s| s.parse().expect("seconds"));
    let presets: Vec<SensorPreset> = args.get(1).map_or(SensorPreset::ALL.to_vec(), |s| {
        s.split(',').map(|p| p.parse().expect("sensor preset")).collect()
    });
    let kinds: Vec<ControllerKind> = args.get(2).map_or(ControllerKind::ALL.to_vec(), |s| {
        s.split(',')
            .map(|k| ControllerKind::from_name(k).expect("controller"))
            .collect()
    });
    for movement in Movement::ALL {
        let base = ClosedLoopConfig {
            seconds: Some(seconds),
            ..ClosedLoopConfig::new(MovementConfig::main(movement, 0))
        };
        let paper = simulate_closed_loop(&base, Feedback::TrueState).expect("paper run");
        let paper_rms = paper.tracking_error_deg().map_or(f64::NAN, |e| e.0);
        println!("{}: paper FBL, true state {paper_rms:.3}°", movement.cli_name());
        for &preset in &presets {
            let config = ClosedLoopConfig {
                sensors: preset.model(),
                ..base
            };
            for &kind in &kinds {
                for precision in [Precision::F32, Precision::F64] {
                    let mut settings = ControlSettings::recommended(kind);
                    if let (Some(hz), ControlLaw::Fbl { rates, .. }) = (args.get(3), &mut settings.law) {
                        *rates = match hz.as_str() {
                            "parabola" => RateFilter::Parabola,
                            hz => RateFilter::Tracking {
                                bandwidth_hz: hz.parse().expect("rate filter bandwidth, Hz"),
                            },
                        };
                    }
                    let controller = PortableController { settings, precision };
                    let run = simulate_with_controller(
                        &config,
                        &controller,
                        Feedback::TrueJointState {
                            tensions: ControllerTensions::MeasuredWithRates,
                        },
                    )
                    .expect("run");
                    let rms = run.tracking_error_deg().map_or(f64::NAN, |e| e.0);
                    let end = run
                        .ended_early
                        .map(|e| format!(" ended at {:.3} s: {}", e.time_s, e.reason));
                    println!(
                        "  {:8} {:13} {}: {rms:.4}° ({:.2}×){}",
                        preset.to_string(),
                        kind.name(),
                        precision.name(),
                        rms / paper_rms,
                        end.unwrap_or_default()
                    );
                }
            }
        }
    }
}
