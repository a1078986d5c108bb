use super::*;

/// The module documentation's evaluation order, written out directly (input-outer accumulation per unit).
/// Returns (y, ŷ).
fn reference(w: &NetworkWeights<'_>, x: &[f32], tanh: fn(f32) -> f32) -> (f32, f32) {
    let (r, h) = (w.inputs, w.hidden);
    let scaled: heapless::Vec<f32, 16> = (0..r)
        .map(|i| (x[i] - w.input_min[i]) * (2.0 / (w.input_max[i] - w.input_min[i])) - 1.0)
        .collect();
    let mut out = w.b2;
    for j in 0..h {
        let mut a = w.b1[j];
        for i in 0..r {
            a += w.w1[j * r + i] * scaled[i];
        }
        out += w.w2[j] * tanh(a);
    }
    let half = (w.target_max_rad - w.target_min_rad) * 0.5;
    ((out + 1.0) * half + w.target_min_rad, out)
}

/// A deterministic pseudo-random value in [−1, 1) (xorshift32).
fn next(state: &mut u32) -> f32 {
    *state ^= *state << 13;
    *state ^= *state >> 17;
    *state ^= *state << 5;
    (*state >> 8) as f32 / (1u32 << 23) as f32 - 1.0
}

/// Every input count, the unrolled (4, 6, 12) and the general ones, gives the documented order's bits.
fn check_all_input_counts<const MI: usize, const MH: usize>() {
    let mut state = 0x1234_5678_u32;
    for r in 1..=MI {
        for h in [1, 2, 3, 7, 15, MH].into_iter().filter(|&h| h <= MH) {
            let mut values = [0.0_f32; 16 * 64 + 2 * 64 + 1];
            for v in values.iter_mut() {
                *v = next(&mut state);
            }
            let (w1, rest) = values.split_at(r * h);
            let (b1, rest) = rest.split_at(h);
            let (w2, rest) = rest.split_at(h);
            let input_min = [-1.5_f32; 16];
            let input_max = [2.5_f32; 16];
            let weights = NetworkWeights {
                inputs: r,
                hidden: h,
                input_min: &input_min[..r],
                input_max: &input_max[..r],
                target_min_rad: 0.5,
                target_max_rad: 3.5,
                w1,
                b1,
                w2,
                b2: rest[0],
            };
            let net = Network::<MI, MH>::from_weights(&weights).unwrap();
            for _ in 0..20 {
                let mut x = [0.0_f32; 16];
                for v in x.iter_mut() {
                    *v = 2.0 * next(&mut state) + 0.5;
                }
                for tanh in [math::tanh_libm as fn(f32) -> f32, math::tanh_rational] {
                    let got = net.estimate_with_tanh(&x[..r], tanh).unwrap().joint_angle_rad;
                    let (want, want_out) = reference(&weights, &x[..r], tanh);
                    assert_eq!(got.to_bits(), want.to_bits(), "R = {r}, H = {h}");
                    let tanh = &tanh;
                    for (out, _) in [
                        net.forward_unrolled(&x[..r], tanh).unwrap(),
                        net.forward_vectorised(&x[..r], tanh).unwrap(),
                    ] {
                        assert_eq!(out.to_bits(), want_out.to_bits(), "R = {r}, H = {h}");
                    }
                }
            }
        }
    }
}

#[test]
fn every_input_count_follows_the_documented_order() {
    check_all_input_counts::<6, 32>();
    check_all_input_counts::<12, 32>();
    check_all_input_counts::<13, 5>();
}

/// The two W1 layouts (only one of which a target uses) hold, read and accumulate the same weights, bit for bit.
#[test]
fn both_w1_layouts_agree() {
    let mut state = 0x9E37_79B9_u32;
    let (mut unit_major, mut input_major) = (UnitMajor::<6, 5>::ZERO, InputMajor::<6, 5>::ZERO);
    for j in 0..5 {
        for i in 0..6 {
            let v = next(&mut state);
            *unit_major.get_mut(j, i).unwrap() = v;
            *input_major.get_mut(j, i).unwrap() = v;
        }
    }
    assert!(unit_major.get_mut(5, 0).is_none() && input_major.get_mut(0, 6).is_none());
    for j in 0..5 {
        assert_eq!(unit_major.unit::<6>(j), input_major.unit::<6>(j));
        assert_eq!(unit_major.unit::<4>(j), input_major.unit::<4>(j));
        for i in 0..6 {
            assert_eq!(unit_major.get(j, i), input_major.get(j, i));
        }
    }
    let scaled = [0.0; 6].map(|_: f32| next(&mut state));
    for (r, h) in [(6, 5), (4, 3), (1, 1)] {
        let start = [0.0; 5].map(|_: f32| next(&mut state));
        let (mut a, mut b) = (start, start);
        unit_major.accumulate(&mut a, &scaled, r, h);
        input_major.accumulate(&mut b, &scaled, r, h);
        assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "r = {r}, h = {h}");
    }
    unit_major.clear();
    input_major.clear();
    assert_eq!((unit_major, input_major), (UnitMajor::ZERO, InputMajor::ZERO));
}
