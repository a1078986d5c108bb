//! Weight initialisation (SPEC §6.6, decision §9.1).

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::network::Mlp;

/// How the weights of a fresh network are drawn. `report.json` records the variant name (`Uniform`); the command
/// line spells it [`Initialisation::name`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
pub enum Initialisation {
    /// Every weight and bias from U[−1, 1] (MATLAB `rands`; the HEAD code, SPEC §6.6, the default per §9.1).
    #[default]
    Uniform,
    /// Nguyen–Widrow for the tanh layer (MATLAB `initnw`, SPEC §6.6); the linear output layer from U[−1, 1].
    NguyenWidrow,
}

impl Initialisation {
    /// Both, the default first.
    pub const ALL: [Initialisation; 2] = [Initialisation::Uniform, Initialisation::NguyenWidrow];

    /// `uniform` or `nguyen-widrow`.
    pub const fn name(self) -> &'static str {
        match self {
            Initialisation::Uniform => "uniform",
            Initialisation::NguyenWidrow => "nguyen-widrow",
        }
    }
}

/// A draw from U[−1, 1), as MATLAB's `rands` (2·rand − 1).
fn rands(rng: &mut impl Rng) -> f64 {
    2.0 * rng.random::<f64>() - 1.0
}

/// Draws every parameter of `net` afresh.
///
/// Draw order: [`Initialisation::Uniform`] draws the parameters in layout order (w1, b1, w2, b2).
/// [`Initialisation::NguyenWidrow`] draws the H unit-norm directions of W1 (R standard normals per row, which makes
/// the direction uniform on the sphere), then w2 and b2 from U[−1, 1]:
/// β = 0.7·H^(1/R), W1 = 2β·direction, b1 = 2β·linspace(−1, 1, H)·sign(W1[:, 0]) (b1 = 0 if H = 1); the factor 2
/// maps tanh's active input range [−2, 2] onto inputs already normalised to [−1, 1] (SPEC §6.6).
pub fn initialise(net: &mut Mlp, how: Initialisation, rng: &mut impl Rng) {
    match how {
        Initialisation::Uniform => {
            for p in net.params.iter_mut() {
                *p = rands(rng);
            }
        }
        Initialisation::NguyenWidrow => {
            let (r, h) = (net.inputs, net.hidden);
            let beta = 0.7 * (h as f64).powf(1.0 / r as f64); // SPEC §6.6
            let (w1, b1, w2, b2) = net.blocks_mut();
            for j in 0..h {
                let row = &mut w1[j * r..(j + 1) * r];
                loop {
                    for w in row.iter_mut() {
                        *w = StandardNormal.sample(rng);
                    }
                    let norm = row.iter().map(|w| w * w).sum::<f64>().sqrt();
                    if norm > 1e-12 {
                        for w in row.iter_mut() {
                            *w *= 2.0 * beta / norm;
                        }
                        break;
                    }
                }
                b1[j] = if h == 1 {
                    0.0
                } else {
                    let position = -1.0 + 2.0 * j as f64 / (h - 1) as f64;
                    let sign = if row[0] < 0.0 { -1.0 } else { 1.0 };
                    2.0 * beta * position * sign
                };
            }
            for w in w2.iter_mut() {
                *w = rands(rng);
            }
            *b2 = rands(rng);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn uniform_fills_every_parameter_in_unit_interval() {
        let mut net = Mlp::zeros(6, 15).unwrap();
        initialise(
            &mut net,
            Initialisation::Uniform,
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        assert!(net.params.iter().all(|p| (-1.0..1.0).contains(p)));
        assert!(net.params.iter().any(|&p| p < -0.5) && net.params.iter().any(|&p| p > 0.5));
        let mean = net.params.iter().sum::<f64>() / net.params.len() as f64;
        assert!(mean.abs() < 0.2, "mean {mean}");
    }

    #[test]
    fn initialisation_is_seeded() {
        let draw = |seed| {
            let mut net = Mlp::zeros(4, 5).unwrap();
            initialise(
                &mut net,
                Initialisation::NguyenWidrow,
                &mut ChaCha8Rng::seed_from_u64(seed),
            );
            net.params
        };
        assert_eq!(draw(5), draw(5));
        assert_ne!(draw(5), draw(6));
    }

    #[test]
    fn nguyen_widrow_rows_have_norm_two_beta_and_spread_biases() {
        let (r, h) = (6, 15);
        let mut net = Mlp::zeros(r, h).unwrap();
        initialise(
            &mut net,
            Initialisation::NguyenWidrow,
            &mut ChaCha8Rng::seed_from_u64(2),
        );
        let beta = 0.7 * (h as f64).powf(1.0 / r as f64);
        for j in 0..h {
            let row = &net.w1()[j * r..(j + 1) * r];
            let norm = row.iter().map(|w| w * w).sum::<f64>().sqrt();
            assert!((norm - 2.0 * beta).abs() < 1e-12);
            let expected = 2.0 * beta * (-1.0 + 2.0 * j as f64 / 14.0) * row[0].signum();
            assert!((net.b1()[j] - expected).abs() < 1e-12);
        }
        assert!(net.w2().iter().all(|w| (-1.0..1.0).contains(w)));
    }
}
