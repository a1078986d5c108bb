use host_sim::{simulate_movement, Integrator, Movement, MovementConfig};
fn main() {
    for m in Movement::ALL {
        for (dt, integ) in [(0.001, Integrator::Euler), (0.001, Integrator::Rk4)] {
            let mut c = MovementConfig::main(m, 0);
            c.plant.dt_s = dt;
            c.integrator = integ;
            let r = simulate_movement(&c).unwrap();
            println!("{} dt {dt} {:?}: {:.3}° {:.3}", m.name(), integ, r.max_angle_error_rad.to_degrees(), r.max_stiffness_error_nm_per_rad);
        }
    }
}
