//! Rates of the load cells' readings for the load-cell form of the feedback-linearising controller.

use crate::Real;

/// How the tension rates are made from the readings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RateFilter<F> {
    /// The rise over the next sample of the parabola through the last three readings, (2·f_k − 3·f_k−1 + f_k−2)/dt:
    /// under the plant's Euler step the tension law's rate to a relative 1e-3 (`host_sim::TensionRates`), with no
    /// smoothing at all: the ideal-sensor choice. The tensions pass as read.
    Parabola,
    /// A critically damped second-order tracking filter of natural frequency ω = 2π·`bandwidth_hz`: y'' =
    /// ω²·(f − y) − 2ω·y', one semi-implicit Euler step per reading (y' first); the controller reads the tensions as
    /// read and the rate y'. The rate's noise above the bandwidth falls at 20 dB/decade, at the cost of a lag of
    /// about 2/ω (4.5 ms at 70 Hz). (Reading y too, lagging as much, makes the controller lose the movement within
    /// 10 s even on ideal sensors.)
    Tracking {
        /// The filter's natural frequency, Hz (ω·dt must stay below 0.5).
        bandwidth_hz: F,
    },
}

/// The running filter of both tendons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TensionRateState<F> {
    filter: RateFilter<F>,
    dt_s: F,
    history: [[F; 2]; 3],
    readings: u8,
    rate: [F; 2],
}

impl<F: Real> TensionRateState<F> {
    /// A filter of readings `dt_s` apart.
    pub fn new(filter: RateFilter<F>, dt_s: F) -> Self {
        TensionRateState {
            filter,
            dt_s,
            history: [[F::ZERO; 2]; 3],
            readings: 0,
            rate: [F::ZERO; 2],
        }
    }

    /// Forgets every reading.
    pub fn reset(&mut self) {
        *self = TensionRateState::new(self.filter, self.dt_s);
    }

    /// Adds this step's readings (N) and returns the (tensions N, rates N/s) the controller reads.
    pub fn update(&mut self, read_n: [F; 2]) -> ([F; 2], [F; 2]) {
        match self.filter {
            RateFilter::Parabola => {
                self.history = [read_n, self.history[0], self.history[1]];
                self.readings = (self.readings + 1).min(3);
                let [a, b, c] = self.history;
                let (two, three) = (F::of(2.0), F::of(3.0));
                let rate = core::array::from_fn(|i| match self.readings {
                    3 => (two * a[i] - three * b[i] + c[i]) / self.dt_s,
                    2 => (a[i] - b[i]) / self.dt_s,
                    _ => F::ZERO,
                });
                (read_n, rate)
            }
            RateFilter::Tracking { bandwidth_hz } => {
                if self.readings == 0 {
                    self.history[0] = read_n;
                    self.readings = 1;
                    return (read_n, self.rate);
                }
                let omega = F::of(2.0 * core::f64::consts::PI) * bandwidth_hz;
                let two_omega = omega + omega;
                for ((y, v), read) in self.history[0].iter_mut().zip(self.rate.iter_mut()).zip(read_n) {
                    let acceleration = omega * omega * (read - *y) - two_omega * *v;
                    *v += self.dt_s * acceleration;
                    *y += self.dt_s * *v;
                }
                (read_n, self.rate)
            }
        }
    }
}
