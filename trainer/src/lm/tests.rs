use super::*;
use rand::{Rng, SeedableRng};

#[test]
fn cholesky_in_place_gives_nalgebras_bits_and_refusals() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for n in [1, 2, 3, 8, 17, 121] {
        let b = DMatrix::from_fn(n + 3, n, |_, _| rng.random_range(-1.0..1.0));
        let spd = b.transpose() * &b + DMatrix::identity(n, n) * 1e-3;
        let mut ours = spd.clone();
        assert!(cholesky_lower_in_place(Isa::detect(), ours.as_mut_slice(), n));
        for isa in Isa::ALL.into_iter().filter(|isa| isa.runs_here()) {
            let mut other = spd.clone();
            assert!(cholesky_lower_in_place(isa, other.as_mut_slice(), n));
            let bits = |m: &DMatrix<f64>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&other), bits(&ours), "{}", isa.name());
        }
        let theirs = spd.clone().cholesky().expect("positive definite");
        let lower = |m: &DMatrix<f64>| {
            (0..n)
                .flat_map(|q| (q..n).map(move |i| (i, q)))
                .map(|(i, q)| m[(i, q)].to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(lower(&ours), lower(&theirs.l_dirty().clone_owned()), "n = {n}");
        let rhs = DVector::from_fn(n, |i, _| (i as f64 * 0.37).sin());
        let mut x_ours = rhs.clone();
        nalgebra::Cholesky::pack_dirty(ours).solve_mut(&mut x_ours);
        let x_theirs = theirs.solve(&rhs);
        assert_eq!(
            x_ours.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            x_theirs.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        let mut indefinite = spd.clone();
        indefinite[(n - 1, n - 1)] = -1.0;
        let nalgebra_factors = indefinite.clone().cholesky().is_some();
        assert_eq!(
            cholesky_lower_in_place(Isa::detect(), indefinite.as_mut_slice(), n),
            nalgebra_factors
        );
    }
    let mut nan = DMatrix::from_element(2, 2, f64::NAN);
    assert!(!cholesky_lower_in_place(Isa::detect(), nan.as_mut_slice(), 2));
    let mut zero = DMatrix::zeros(3, 3);
    assert!(!cholesky_lower_in_place(Isa::detect(), zero.as_mut_slice(), 3));
}
