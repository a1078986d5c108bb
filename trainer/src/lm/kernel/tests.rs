use super::*;

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn pairs_enumerate_the_upper_triangle_row_by_row() {
    let n = 7;
    let mut expected = 0;
    for i in 0..n {
        for k in i..n {
            assert_eq!(pair(i, k, n), expected, "({i}, {k})");
            expected += 1;
        }
    }
}

fn pseudo(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

#[test]
fn tiles_sum_the_products_of_their_rows_and_columns() {
    let (k_len, a_stride, b_stride) = (37, 2 * TILE_ROWS + 3, 2 * TILE_COLS + 1);
    let a = pseudo(k_len * a_stride, 1);
    let b = pseudo(k_len * b_stride, 2);
    let mut out = vec![0.5; 2 * 2 * TILE];
    let product = TileProduct {
        a: &a,
        a_stride,
        b: &b,
        b_k_stride: b_stride,
        b_col_stride: 1,
        k_len,
        row_tiles: 2,
        col_tiles: 2,
    };
    tiles(Isa::PortableUnfused, product, &mut out);
    for row in 0..2 * TILE_ROWS {
        for col in 0..2 * TILE_COLS {
            let direct: f64 = (0..k_len)
                .map(|k| a[k * a_stride + row] * b[k * b_stride + col])
                .sum();
            let got = out[tiled(row, col, 2)] - 0.5;
            assert!((got - direct).abs() < 1e-12, "({row}, {col}): {got} vs {direct}");
        }
    }
}

#[test]
fn every_vector_kernel_gives_the_portable_fused_bits() {
    // Row tiles 1..=9 and column tiles 1..=5 reach every register block of the AVX-512 kernel and its
    // remainders.
    let vector_isas: Vec<Isa> = [Isa::Avx512, Isa::Avx2Fma]
        .into_iter()
        .filter(|isa| isa.runs_here())
        .collect();
    for row_tiles in 1..=9 {
        for col_tiles in 1..=5 {
            let k_len = 37 + row_tiles * col_tiles;
            let a_stride = row_tiles * TILE_ROWS + 5;
            let a = pseudo(k_len * a_stride, 3 + row_tiles as u64);
            let cols = col_tiles * TILE_COLS;
            let b = pseudo(k_len * (cols + 1), 4 + col_tiles as u64);
            // B sample by sample when there are few row tiles, column by column (as the engine stores it)
            // otherwise.
            let (b_k_stride, b_col_stride) = if row_tiles < 3 {
                (cols + 1, 1)
            } else {
                (1, k_len + 1)
            };
            let product = TileProduct {
                a: &a,
                a_stride,
                b: &b,
                b_k_stride,
                b_col_stride,
                k_len,
                row_tiles,
                col_tiles,
            };
            let start = pseudo(row_tiles * col_tiles * TILE, 5);
            let mut fused = start.clone();
            tiles(Isa::PortableFused, product, &mut fused);
            assert_ne!(bits(&fused), bits(&start));
            for &isa in &vector_isas {
                let mut vector = start.clone();
                tiles(isa, product, &mut vector);
                assert_eq!(
                    bits(&fused),
                    bits(&vector),
                    "{}: {row_tiles} × {col_tiles} tiles",
                    isa.name()
                );
            }
        }
    }
}

#[test]
fn errors_times_left_gives_the_same_bits_on_every_kernel() {
    if !Isa::Avx512.runs_here() {
        return;
    }
    for params in [1, 7, 8, 9, 15, 16, 17, 24, 33, 121] {
        for rows in [0, 1, 7, 8, 9, 63, 65, 128] {
            let cap = rows.max(1) + 3;
            let left = pseudo(params * cap, 11 + params as u64);
            let errors = pseudo(rows, 12 + rows as u64);
            let start = pseudo(params, 13);
            let mut scalar = start.clone();
            errors_times_left(&mut scalar, &left, cap, &errors);
            let mut vector = start.clone();
            // SAFETY: checked above that this CPU has AVX-512F.
            unsafe { errors_times_left_avx512(&mut vector, &left, cap, &errors) };
            assert_eq!(bits(&scalar), bits(&vector), "{params} sums over {rows} samples");
            if rows > 0 {
                assert_ne!(bits(&scalar), bits(&start));
            }
        }
    }
}

#[test]
fn forward_passes_give_the_bits_of_the_network_sample_by_sample() {
    let (inputs, hidden) = (6, 15);
    let net = crate::network::Mlp::from_params(
        inputs,
        hidden,
        pseudo(hidden * (inputs + 2) + 1, 21)
            .iter()
            .map(|v| 3.0 * v)
            .collect(),
    )
    .expect("a network");
    for len in [1, 7, 8, 9, 64, 67] {
        let (start, stride) = (3, len + 5);
        let columns = pseudo(inputs * stride, 22 + len as u64);
        let t = pseudo(len, 23);
        let scale = 0.7;
        let mut expected_hidden = vec![0.0; hidden * len];
        let mut expected_sse = 0.0;
        for n in 0..len {
            let x: Vec<f64> = (0..inputs).map(|i| columns[i * stride + start + n]).collect();
            let e = scale * (t[n] - net.forward(&x));
            expected_sse += e * e;
            let mut h = vec![0.0; hidden];
            net.hidden_into(&x, &mut h);
            for (j, &hj) in h.iter().enumerate() {
                expected_hidden[j * len + n] = hj;
            }
        }
        for isa in Isa::ALL.into_iter().filter(|isa| isa.runs_here()) {
            let set = Columns {
                columns: &columns,
                stride,
                start,
                t: &t,
            };
            let mut got_hidden = vec![0.0; hidden * len];
            let sse = forward_sse(
                isa,
                &net.params,
                (inputs, hidden),
                set,
                scale,
                Some(&mut got_hidden),
            );
            assert_eq!(
                sse.to_bits(),
                expected_sse.to_bits(),
                "{}: {len} samples",
                isa.name()
            );
            assert_eq!(
                bits(&got_hidden),
                bits(&expected_hidden),
                "{}: {len} samples",
                isa.name()
            );
        }
    }
}

#[test]
fn isa_names_round_trip_and_the_detected_one_runs_here() {
    for isa in Isa::ALL {
        assert_eq!(Isa::from_name(isa.name()), Some(isa));
        assert_eq!(Isa::from_name(&isa.name().replace(' ', "-")), Some(isa));
    }
    assert_eq!(Isa::from_name("avx1024"), None);
    assert!(Isa::detect().runs_here());
    assert!(Isa::PortableFused.runs_here() && Isa::PortableUnfused.runs_here());
}
