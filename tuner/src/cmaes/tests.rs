use super::*;

fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

/// Condition 1e6: f = Σ 10^(6 (i−1)/(n−1)) x_i² (pycma's `ff.elli`).
fn ellipsoid(x: &[f64]) -> f64 {
    let n = x.len();
    x.iter()
        .enumerate()
        .map(|(i, v)| libm::pow(10.0, 6.0 * i as f64 / (n - 1) as f64) * v * v)
        .sum()
}

fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

fn rastrigin(x: &[f64]) -> f64 {
    10.0 * x.len() as f64
        + x.iter()
            .map(|v| v * v - 10.0 * libm::cos(2.0 * std::f64::consts::PI * v))
            .sum::<f64>()
}

/// Evaluations until the best fitness first falls below `target` (counted per whole
/// generation, as pycma counts), or `None` if the run stops or the budget runs out first.
fn evaluations_to_target(
    f: fn(&[f64]) -> f64,
    x0: &[f64],
    sigma0: f64,
    target: f64,
    seed: u64,
    budget: usize,
    active: bool,
) -> Option<usize> {
    let settings = Settings {
        active,
        ..Settings::new(sigma0)
    };
    let mut es = Cmaes::new(x0, &settings, seed);
    while es.evaluations() < budget {
        let xs = es.ask();
        let fs: Vec<f64> = xs.iter().map(|x| f(x)).collect();
        es.tell(&xs, &fs).unwrap();
        if es.best().unwrap().1 < target {
            return Some(es.evaluations());
        }
        if es.should_stop().is_some() {
            return None;
        }
    }
    None
}

fn median_usize(values: &mut [usize]) -> f64 {
    values.sort_unstable();
    let m = values.len() / 2;
    if values.len() % 2 == 1 {
        values[m] as f64
    } else {
        0.5 * (values[m - 1] + values[m]) as f64
    }
}

struct Benchmark {
    name: &'static str,
    f: fn(&[f64]) -> f64,
    n: usize,
    x0: f64,
    sigma0: f64,
    /// The figure the median is held to with the active update (the default).
    reference: f64,
    /// The figure the median is held to without it.
    passive_reference: f64,
    /// Fewest runs out of `SEEDS` that must reach the target.
    min_successes: usize,
}

const SEEDS: u64 = 11;
const TARGET: f64 = 1e-10;
/// The median may differ from the reference by at most this fraction: narrower than the
/// active update's gain on the ellipsoid (pycma: 27 % fewer evaluations in 10-D), so the
/// test tells the two updates apart. The runs are seeded, so the medians are fixed
/// numbers (the widest gap measured is 7 %, Rosenbrock 5-D active).
const BAND: f64 = 0.15;

/// Runs a benchmark over `SEEDS` seeds, with and without the active update; asserts the
/// success count and the band around each reference.
fn run_benchmark(b: &Benchmark) {
    let x0 = vec![b.x0; b.n];
    for (active, reference) in [(true, b.reference), (false, b.passive_reference)] {
        let mut evals: Vec<usize> = (1..=SEEDS)
            .filter_map(|seed| {
                evaluations_to_target(b.f, &x0, b.sigma0, TARGET, seed, 100_000, active)
            })
            .collect();
        let successes = evals.len();
        let update = if active { "active" } else { "passive" };
        assert!(
            successes >= b.min_successes,
            "{} {}-D ({update}): only {successes}/{SEEDS} runs reached {TARGET:e}",
            b.name,
            b.n
        );
        let med = median_usize(&mut evals);
        eprintln!(
            "{} {}-D from {}·1, sigma0 {}, {update}: median {med} evaluations to f < {TARGET:e} ({successes}/{SEEDS} runs), reference {reference}",
            b.name, b.n, b.x0, b.sigma0
        );
        assert!(
            (med / reference - 1.0).abs() <= BAND,
            "{} {}-D ({update}): median {med} evaluations, reference {reference} (band ±{}%)",
            b.name,
            b.n,
            BAND * 100.0
        );
    }
}

// Reference figures: medians of 51 runs (seeds 1..=51) of pycma 4.6.0,
// `cma.CMAEvolutionStrategy(n * [x0], sigma0, {'CMA_active': a})` to f < 1e-10, measured by
// `scripts/pycma_benchmarks.py`: `reference` with its default `CMA_active` on (as our
// `Settings::new`), `passive_reference` with it off (pycma's c_σ and d_σ are the newer
// Akimoto–Hansen defaults, slightly different from the tutorial's). Where a published
// single run exists, it stands for pycma's figure and the comment gives pycma's:
//
// - ellipsoid 10-D, x0 = 0.5·1, σ0 = 0.3: the docstring of `cma.purecma.fmin` (no active
//   update) shows f = 5.3e-10 after 6000 and 3.3e-13 after 6510 evaluations (≈ 6100 to
//   1e-10);
// - Rosenbrock 10-D, x0 = 0.1·1, σ0 = 0.5: the docstring of `cma.fmin` in cma.py 0.9.52
//   (2011, (5_w,10)-CMA-ES without the active update) shows f = 6.9e-11 after 6000;
// - Rosenbrock 8-D, x0 = 0, σ0 = 0.5: pycma's README example (cma 1.x, active CMA) shows
//   f = 2.4e-4 after 3000 and 1.3e-11 after 4000 evaluations (≈ 3950 to 1e-10).
// - sphere 10-D: no published count was found; the 1.3k–1.6k commonly quoted agrees.
//
// The active update matters most on the ellipsoid (pycma: 5670 → 4120 evaluations in
// 10-D; ours: the test prints its medians).

#[test]
fn sphere_matches_published_evaluation_counts() {
    for b in [
        Benchmark {
            name: "sphere",
            f: sphere,
            n: 5,
            x0: 0.5,
            sigma0: 0.3,
            reference: 736.0,
            passive_reference: 760.0,
            min_successes: 11,
        },
        Benchmark {
            name: "sphere",
            f: sphere,
            n: 10,
            x0: 0.5,
            sigma0: 0.3,
            reference: 1550.0,
            passive_reference: 1520.0,
            min_successes: 11,
        },
    ] {
        run_benchmark(&b);
    }
}

#[test]
fn ellipsoid_matches_published_evaluation_counts() {
    for b in [
        Benchmark {
            name: "ellipsoid",
            f: ellipsoid,
            n: 5,
            x0: 0.5,
            sigma0: 0.3,
            reference: 1536.0,
            passive_reference: 2048.0,
            min_successes: 11,
        },
        Benchmark {
            name: "ellipsoid",
            f: ellipsoid,
            n: 10,
            x0: 0.5,
            sigma0: 0.3,
            reference: 4120.0,
            passive_reference: 6100.0, // purecma docstring (pycma 4.6.0: 5670)
            min_successes: 11,
        },
    ] {
        run_benchmark(&b);
    }
}

#[test]
fn rosenbrock_matches_published_evaluation_counts() {
    // Rosenbrock has a local optimum near (−1, 1, 1, …) for n ≥ 4 that a few percent of
    // runs converge to (pycma 4.6.0: 2 of 51 in 8-D and 10-D); as in the literature, the
    // median is over the successful runs and most runs must succeed.
    for b in [
        Benchmark {
            name: "rosenbrock",
            f: rosenbrock,
            n: 5,
            x0: 0.1,
            sigma0: 0.5,
            reference: 1792.0,
            passive_reference: 2096.0,
            min_successes: 8,
        },
        Benchmark {
            name: "rosenbrock",
            f: rosenbrock,
            n: 8,
            x0: 0.0,
            sigma0: 0.5,
            reference: 3870.0, // pycma README, active CMA: 3950
            passive_reference: 4350.0,
            min_successes: 8,
        },
        Benchmark {
            name: "rosenbrock",
            f: rosenbrock,
            n: 10,
            x0: 0.1,
            sigma0: 0.5,
            reference: 5350.0,
            passive_reference: 6000.0, // cma.py 0.9.52 docstring (pycma 4.6.0: 5960)
            min_successes: 8,
        },
    ] {
        run_benchmark(&b);
    }
}

#[test]
fn strategy_parameters_follow_the_tutorial() {
    let p = Parameters::new(10, default_popsize(10), true);
    assert_eq!(default_popsize(10), 10);
    assert_eq!(default_popsize(5), 8);
    assert_eq!(default_popsize(1), 4);
    assert_eq!(default_popsize(20), 12);
    assert_eq!(p.mu, 5);
    assert_eq!(p.weights.len(), 5);
    assert!((p.weights.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    assert!(p.weights.windows(2).all(|w| w[0] > w[1] && w[1] > 0.0));
    // (ln 5.5 − ln 1) / Σ_{i≤5} (ln 5.5 − ln i): pycma prints "w_1=45%", "mu_w=3.2".
    assert!((p.weights[0] - 0.456_27).abs() < 1e-4, "{}", p.weights[0]);
    assert!((p.mueff - 3.1672).abs() < 1e-3, "{}", p.mueff);
    let n = 10.0;
    let mueff = p.mueff;
    assert_eq!(p.cs, (mueff + 2.0) / (n + mueff + 5.0));
    assert_eq!(p.cc, (4.0 + mueff / n) / (n + 4.0 + 2.0 * mueff / n));
    assert_eq!(p.c1, 2.0 / ((n + 1.3) * (n + 1.3) + mueff));
    // √((μ_eff − 1)/(n + 1)) < 1 here, so d_σ = 1 + c_σ.
    assert_eq!(p.damps, 1.0 + p.cs);
    assert!(p.cmu > 0.0 && p.cmu < 1.0 - p.c1);
    assert!((p.chi_n - 3.0847).abs() < 1e-3, "{}", p.chi_n);
    // Large populations: d_σ grows, c_μ is capped by 1 − c_1.
    let big = Parameters::new(2, 400, true);
    assert!(big.damps > 1.0 + big.cs);
    assert!(big.cmu <= 1.0 - big.c1);
}

#[test]
fn active_weights_are_pycmas() {
    // `cma.CMAEvolutionStrategy(n * [0.], 0.3).sp.weights` of pycma 4.6.0, n = 10 (λ = 10)
    // and n = 7 (λ = 9, the car's: the middle rank's weight is zero).
    let pycma: [(usize, &[f64]); 2] = [
        (
            10,
            &[
                0.456_272_646_903_405_97,
                0.270_753_097_001_785_2,
                0.162_231_117_158_669_78,
                0.085_233_547_100_164_48,
                0.025_509_591_835_974_777,
                -0.080_012_607_580_872_24,
                -0.221_764_160_999_146_53,
                -0.344_554_941_784_820_93,
                -0.452_864_086_378_421_96,
                -0.549_749_917_697_385_3,
            ],
        ),
        (
            7,
            &[
                0.493_738_377_484_340_96,
                0.281_096_832_480_643_3,
                0.156_709_502_558_070_04,
                0.068_455_287_476_945_7,
                0.0,
                -0.209_337_148_439_378_15,
                -0.386_329_185_543_9,
                -0.539_646_661_824_266,
                -0.674_882_260_139_750_2,
            ],
        ),
    ];
    for (n, want) in pycma {
        let p = Parameters::new(n, default_popsize(n), true);
        let ours: Vec<f64> = p
            .weights
            .iter()
            .chain(&p.negative_weights)
            .copied()
            .collect();
        assert_eq!(ours.len(), want.len());
        for (o, w) in ours.iter().zip(want) {
            assert!(
                (o - w).abs() < 1e-12,
                "n = {n}: {ours:?} against pycma's {want:?}"
            );
        }
        // The negative weights sum to −(1 + c_1/c_μ): no decay of C (pycma's first rule).
        let sum: f64 = ours.iter().sum();
        assert!((sum + p.c1 / p.cmu).abs() < 1e-12, "{sum}");
        // Without the active update there are none.
        assert!(Parameters::new(n, default_popsize(n), false)
            .negative_weights
            .is_empty());
    }
}

/// A reproducible symmetric test matrix M Λ Mᵀ with a random orthogonal-ish M.
fn random_symmetric(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in i..n {
            let v = rng.normal();
            a[i * n + j] = v;
            a[j * n + i] = v;
        }
    }
    a
}

fn check_eigensystem(a: &[f64], n: usize, tolerance: f64) {
    let (d, b) = symmetric_eigen(a, n).expect("converges");
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..n {
        for j in 0..n {
            // B D Bᵀ reproduces A.
            let r: f64 = (0..n).map(|k| b[i * n + k] * d[k] * b[j * n + k]).sum();
            assert!((r - a[i * n + j]).abs() <= tolerance * scale, "A[{i}][{j}]");
            // Bᵀ B = I.
            let o: f64 = (0..n).map(|k| b[k * n + i] * b[k * n + j]).sum();
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((o - want).abs() < 1e-13, "orthonormality {i} {j}");
        }
    }
}

#[test]
fn the_eigensolver_decomposes_symmetric_matrices() {
    for n in [1, 2, 3, 5, 10, 20] {
        for seed in 0..5 {
            check_eigensystem(&random_symmetric(n, seed), n, 1e-13);
        }
    }
    // Already diagonal, repeated eigenvalues, and the identity.
    let n = 4;
    let mut diag = vec![0.0; n * n];
    for (i, v) in [3.0, 3.0, 1e-12, 7.0].iter().enumerate() {
        diag[i * n + i] = *v;
    }
    let (d, _) = symmetric_eigen(&diag, n).expect("converges");
    assert_eq!(d, vec![3.0, 3.0, 1e-12, 7.0]);
    check_eigensystem(&identity(6), 6, 0.0);
}

#[test]
fn a_non_finite_matrix_is_no_decomposition_and_ends_the_run() {
    // nalgebra itself returns NaNs (or finite garbage) for these, never an error.
    for bad in [f64::NAN, f64::INFINITY] {
        let mut a = random_symmetric(5, 3);
        a[1] = bad;
        a[5] = bad;
        assert!(symmetric_eigen(&a, 5).is_none(), "{bad}");
    }
}

#[test]
fn the_eigensolver_keeps_small_eigenvalues_accurate_in_ill_conditioned_matrices() {
    // Q diag(1, 1e-4, …, 1e-12) Qᵀ with Q a product of rotations: condition 1e12.
    let n = 7;
    let wanted: Vec<f64> = (0..n).map(|i| libm::pow(10.0, -2.0 * i as f64)).collect();
    let (_, q) = symmetric_eigen(&random_symmetric(n, 42), n).expect("converges");
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            a[i * n + j] = (0..n)
                .map(|k| q[i * n + k] * wanted[k] * q[j * n + k])
                .sum();
        }
    }
    let (mut d, _) = symmetric_eigen(&a, n).expect("converges");
    d.sort_by(|x, y| y.total_cmp(x));
    for (got, want) in d.iter().zip(&wanted) {
        assert!(
            (got / want - 1.0).abs() < 1e-3,
            "eigenvalue {got:e}, expected {want:e}"
        );
    }
}

/// Runs `generations` generations of sphere-like fitness on `es`, returning every
/// candidate asked (as bits).
fn drive(es: &mut Cmaes, f: fn(&[f64]) -> f64, generations: usize) -> Vec<Vec<u64>> {
    let mut asked = Vec::new();
    for _ in 0..generations {
        let xs = es.ask();
        let fs: Vec<f64> = xs.iter().map(|x| f(x)).collect();
        asked.extend(xs.iter().map(|x| x.iter().map(|v| v.to_bits()).collect()));
        es.tell(&xs, &fs).unwrap();
    }
    asked
}

#[test]
fn same_seed_gives_the_same_bits_and_another_seed_does_not() {
    let x0 = vec![0.3; 6];
    let settings = Settings::new(0.4);
    let mut a = Cmaes::new(&x0, &settings, 99);
    let mut b = Cmaes::new(&x0, &settings, 99);
    let mut c = Cmaes::new(&x0, &settings, 100);
    let ra = drive(&mut a, rosenbrock, 60);
    let rb = drive(&mut b, rosenbrock, 60);
    let rc = drive(&mut c, rosenbrock, 60);
    assert_eq!(ra, rb);
    assert_eq!(a.to_json().unwrap(), b.to_json().unwrap());
    assert_ne!(ra[0], rc[0]);
    // The seed's CMA-ES stream is not the seed's stream 0.
    let mut plain = Rng::new(99);
    let first: Vec<f64> = (0..6).map(|_| 0.3 + 0.4 * plain.normal()).collect();
    let mut fresh = Cmaes::new(&x0, &settings, 99);
    assert_ne!(fresh.ask()[0], first);
}

#[test]
fn asking_twice_returns_the_same_candidates() {
    let mut es = Cmaes::new(&[1.0, 2.0, 3.0], &Settings::new(0.5), 1);
    let first = es.ask();
    let again = es.ask();
    assert_eq!(first, again);
    assert_eq!(first.len(), es.popsize());
    assert!(first.iter().all(|x| x.len() == 3));
    let fs: Vec<f64> = first.iter().map(|x| sphere(x)).collect();
    es.tell(&again, &fs).unwrap();
    assert_ne!(es.ask(), first);
}

#[test]
fn checkpoint_and_resume_is_bit_identical_to_an_uninterrupted_run() {
    // Rastrigin with IPOP, so the run passes through restarts (a population change).
    let x0 = vec![3.0; 5];
    let settings = Settings {
        ipop: true,
        ..Settings::new(2.0)
    };
    let generations = 700;

    let mut uninterrupted = Cmaes::new(&x0, &settings, 2024);
    let asked_a = drive(&mut uninterrupted, rastrigin, generations);

    // The same run, checkpointed to JSON, dropped and resumed every 97 generations.
    let mut es = Cmaes::new(&x0, &settings, 2024);
    let mut asked_b = Vec::new();
    let mut done = 0;
    while done < generations {
        let chunk = 97.min(generations - done);
        asked_b.extend(drive(&mut es, rastrigin, chunk));
        done += chunk;
        let json = es.to_json().unwrap();
        drop(es);
        es = Cmaes::from_json(&json).unwrap();
        assert_eq!(es.to_json().unwrap(), json, "JSON round trip is exact");
    }

    assert_eq!(asked_a, asked_b, "same candidates, bit for bit");
    assert_eq!(uninterrupted.to_json().unwrap(), es.to_json().unwrap());
    let (xa, fa) = uninterrupted.best().unwrap();
    let (xb, fb) = es.best().unwrap();
    assert_eq!(fa.to_bits(), fb.to_bits());
    assert_eq!(xa, xb);
    assert_eq!(uninterrupted.sigma().to_bits(), es.sigma().to_bits());
    assert_eq!(uninterrupted.generation(), generations);
    assert!(es.restarts() >= 1, "the checkpoints spanned a restart");
    assert_eq!(es.popsize(), 8 << es.restarts());
}

#[test]
fn checkpoint_between_ask_and_tell_resumes_the_pending_generation() {
    let mut a = Cmaes::new(&[0.5; 4], &Settings::new(0.3), 5);
    drive(&mut a, sphere, 3);
    let pending = a.ask();
    let mut b = Cmaes::from_json(&a.to_json().unwrap()).unwrap();
    assert_eq!(b.ask(), pending);
    let fs: Vec<f64> = pending.iter().map(|x| sphere(x)).collect();
    a.tell(&pending, &fs).unwrap();
    b.tell(&pending, &fs).unwrap();
    assert_eq!(a.to_json().unwrap(), b.to_json().unwrap());
}

#[test]
fn json_keeps_every_f64_exactly_and_encodes_non_finite_values() {
    let mut rng = Rng::new(11);
    let mut values: Vec<f64> = (0..20_000)
        .map(|_| f64::from_bits(rng.next_u64()))
        .filter(|v| v.is_finite())
        .collect();
    values.extend([
        0.0,
        -0.0,
        f64::MIN_POSITIVE,
        f64::MIN_POSITIVE / 3.0, // subnormal
        f64::MAX,
        f64::MIN,
        1.0 / 3.0,
        0.1 + 0.2,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
    ]);
    let json = serde_json::to_string(&values.iter().map(|&v| Real(v)).collect::<Vec<_>>()).unwrap();
    let back: Vec<Real> = serde_json::from_str(&json).unwrap();
    assert_eq!(back.len(), values.len());
    for (a, b) in values.iter().zip(&back) {
        if a.is_nan() {
            assert!(b.0.is_nan());
        } else {
            assert_eq!(a.to_bits(), b.0.to_bits(), "{a:e}");
        }
    }
    assert!(json.contains("\"inf\"") && json.contains("\"-inf\"") && json.contains("\"NaN\""));
    assert!(serde_json::from_str::<Real>("\"infinity\"").is_err());
    assert_eq!(serde_json::from_str::<Real>("3").unwrap().0, 3.0);
}

#[test]
fn nan_fitness_ranks_last_and_never_poisons_the_state() {
    // A third of the evaluations fail (NaN): the search still converges on the sphere.
    let mut es = Cmaes::new(&[0.5; 5], &Settings::new(0.3), 3);
    let mut coin = Rng::new(77);
    for _ in 0..400 {
        let xs = es.ask();
        let fs: Vec<f64> = xs
            .iter()
            .map(|x| {
                if coin.uniform() < 0.33 {
                    f64::NAN
                } else {
                    sphere(x)
                }
            })
            .collect();
        es.tell(&xs, &fs).unwrap();
        assert!(!es.best().unwrap().1.is_nan());
        assert!(es.mean().iter().all(|v| v.is_finite()) && es.sigma().is_finite());
        if es.should_stop().is_some() {
            break;
        }
    }
    assert!(es.best().unwrap().1 < 1e-10, "{:?}", es.best());

    // A NaN is never selected over a real value: with every other candidate NaN, the
    // mean moves exactly as if only the real ones had been ranked, with NaN after them.
    let mut with_nan = Cmaes::new(&[1.0; 3], &Settings::new(0.2), 8);
    let mut with_inf = with_nan.clone();
    let xs = with_nan.ask();
    let real: Vec<f64> = xs.iter().map(|x| sphere(x)).collect();
    let nan: Vec<f64> = real
        .iter()
        .enumerate()
        .map(|(k, &f)| if k % 2 == 0 { f } else { f64::NAN })
        .collect();
    let inf: Vec<f64> = nan
        .iter()
        .map(|&f| if f.is_nan() { f64::INFINITY } else { f })
        .collect();
    with_nan.tell(&xs, &nan).unwrap();
    with_inf.ask();
    with_inf.tell(&xs, &inf).unwrap();
    assert_eq!(with_nan.mean(), with_inf.mean());
    let best = with_nan.best().unwrap().1;
    let best_even = real.iter().step_by(2).fold(f64::INFINITY, |m, &f| m.min(f));
    assert_eq!(best, best_even);
}

#[test]
fn all_nan_generations_keep_a_finite_serializable_state() {
    let mut es = Cmaes::new(&[0.0; 4], &Settings::new(1.0), 4);
    let xs = es.ask();
    es.tell(&xs, &vec![f64::NAN; xs.len()]).unwrap();
    assert!(es.best().is_none(), "NaN never becomes the best");
    assert!(es.sigma() > 1.0, "flat fitness widens the search");
    let xs = es.ask();
    es.tell(&xs, &vec![f64::NAN; xs.len()]).unwrap();
    assert_eq!(es.should_stop(), Some(StopReason::FlatFitness));
    assert!(es.mean().iter().all(|v| v.is_finite()));
    let json = es.to_json().unwrap();
    assert!(json.contains("\"inf\""), "the ranked history holds +inf");
    let back = Cmaes::from_json(&json).unwrap();
    assert_eq!(back.to_json().unwrap(), json);
    // Infinite fitness is a value like any other.
    let xs = es.ask();
    let mut fs = vec![f64::INFINITY; xs.len()];
    fs[2] = f64::NEG_INFINITY;
    es.tell(&xs, &fs).unwrap();
    assert_eq!(es.best().unwrap().1, f64::NEG_INFINITY);
    assert_eq!(es.best().unwrap().0, xs[2].as_slice());
}

#[test]
fn bad_tells_are_rejected_and_leave_the_state_unchanged() {
    let mut es = Cmaes::new(&[0.2; 3], &Settings::new(0.5), 6);
    assert_eq!(es.tell(&[], &[]), Err(Error::NothingAsked));
    let xs = es.ask();
    let before = es.to_json().unwrap();
    let fs: Vec<f64> = xs.iter().map(|x| sphere(x)).collect();
    let lambda = xs.len();
    assert_eq!(
        es.tell(&xs, &fs[..lambda - 1]),
        Err(Error::WrongCount {
            expected: lambda,
            candidates: lambda,
            fitness: lambda - 1
        })
    );
    assert!(matches!(
        es.tell(&xs[1..], &fs[1..]),
        Err(Error::WrongCount { .. })
    ));
    let mut changed = xs.clone();
    changed[1][2] += 1e-9;
    assert_eq!(es.tell(&changed, &fs), Err(Error::UnknownCandidates));
    let mut swapped = xs.clone();
    swapped.swap(0, 1);
    assert_eq!(es.tell(&swapped, &fs), Err(Error::UnknownCandidates));
    let mut short = xs.clone();
    short[0].pop();
    assert_eq!(es.tell(&short, &fs), Err(Error::UnknownCandidates));
    assert_eq!(es.to_json().unwrap(), before, "errors change nothing");
    es.tell(&xs, &fs).unwrap();
    assert_eq!(es.tell(&xs, &fs), Err(Error::NothingAsked), "told twice");
    assert_eq!(es.evaluations(), lambda);
    assert_eq!(es.generation(), 1);
}

#[test]
fn invalid_starts_settings_and_checkpoints_are_rejected() {
    let ok = Settings::new(0.1);
    assert_eq!(Cmaes::try_new(&[], &ok, 0).err(), Some(Error::InvalidStart));
    assert_eq!(
        Cmaes::try_new(&[1.0, f64::NAN], &ok, 0).err(),
        Some(Error::InvalidStart)
    );
    for bad in [
        Settings::new(0.0),
        Settings::new(f64::INFINITY),
        Settings {
            popsize: Some(1),
            ..ok.clone()
        },
        Settings {
            tolfun: f64::NAN,
            ..ok.clone()
        },
        Settings {
            ipop_factor: 0,
            ..ok.clone()
        },
    ] {
        assert!(matches!(
            Cmaes::try_new(&[1.0], &bad, 0),
            Err(Error::InvalidSettings(_))
        ));
    }
    let es = Cmaes::new(&[1.0, 2.0], &ok, 0);
    let json = es.to_json().unwrap();
    assert!(Cmaes::from_json("{").is_err());
    let wrong_x0 = json.replacen("\"x0\":[1.0,2.0]", "\"x0\":[1.0]", 1);
    assert_ne!(wrong_x0, json);
    assert!(matches!(Cmaes::from_json(&wrong_x0), Err(Error::Json(_))));
    let bad_sigma = json.replacen("\"sigma\":0.1", "\"sigma\":\"NaN\"", 1);
    assert_ne!(bad_sigma, json);
    assert!(Cmaes::from_json(&bad_sigma).is_err());
}

#[test]
fn popsize_setting_and_ftarget_and_budget_are_honoured() {
    let settings = Settings {
        popsize: Some(17),
        ftarget: Some(1e-6),
        ..Settings::new(0.3)
    };
    let mut es = Cmaes::new(&[0.5; 4], &settings, 12);
    assert_eq!(es.popsize(), 17);
    while es.should_stop().is_none() {
        drive(&mut es, sphere, 1);
    }
    assert_eq!(es.should_stop(), Some(StopReason::TargetReached));
    assert!(es.best().unwrap().1 <= 1e-6);
    assert_eq!(es.evaluations() % 17, 0);

    let budget = Settings {
        ipop: true,
        max_evaluations: Some(100),
        ..Settings::new(0.3)
    };
    let mut es = Cmaes::new(&[0.5; 4], &budget, 12);
    while es.should_stop().is_none() {
        drive(&mut es, sphere, 1);
    }
    assert_eq!(es.should_stop(), Some(StopReason::MaxEvaluations));
    assert_eq!(es.restarts(), 0, "the budget does not restart");
    assert!(es.evaluations() >= 100 && es.evaluations() < 100 + es.popsize());
}

#[test]
fn converged_runs_stop_on_pycma_like_criteria() {
    let mut es = Cmaes::new(&[0.5; 5], &Settings::new(0.3), 21);
    while es.should_stop().is_none() && es.evaluations() < 20_000 {
        drive(&mut es, sphere, 1);
    }
    let reason = es.should_stop();
    assert!(
        matches!(
            reason,
            Some(StopReason::TolFun | StopReason::TolFunHist | StopReason::TolX)
        ),
        "{reason:?}"
    );
    assert!(es.best().unwrap().1 < 1e-11);

    // An ill-conditioned quadratic beyond the condition limit stops on ConditionCov.
    fn steep(x: &[f64]) -> f64 {
        x[0] * x[0] + 1e16 * x[1] * x[1]
    }
    let tight = Settings {
        tolfun: 0.0,
        tolfunhist: 0.0,
        tolx: 0.0,
        tolconditioncov: 1e8,
        ..Settings::new(1.0)
    };
    let mut es = Cmaes::new(&[1.0, 1.0], &tight, 2);
    while es.should_stop().is_none() && es.evaluations() < 50_000 {
        drive(&mut es, steep, 1);
    }
    assert_eq!(es.should_stop(), Some(StopReason::ConditionCov));
    assert!(es.condition() > 1e8);
}

#[test]
fn ipop_restarts_with_doubled_population_on_rastrigin() {
    let n = 5;
    let x0 = vec![3.0; n];
    let settings = Settings {
        ipop: true,
        max_evaluations: Some(30_000),
        ftarget: Some(1e-8),
        ..Settings::new(2.0)
    };
    let mut found = 0;
    let seeds = 5;
    for seed in 0..seeds {
        let mut es = Cmaes::new(&x0, &settings, seed);
        let mut first_run_best = None;
        while es.should_stop().is_none() {
            let restarts = es.restarts();
            drive(&mut es, rastrigin, 1);
            if restarts == 0 && es.restarts() == 1 {
                first_run_best = es.best().map(|b| b.1);
            }
        }
        let history = es.restart_history();
        assert_eq!(history.len(), es.restarts());
        let lambda0 = default_popsize(n);
        assert_eq!(lambda0, 8);
        for (k, r) in history.iter().enumerate() {
            assert_eq!(r.old_popsize, lambda0 << k);
            assert_eq!(r.new_popsize, lambda0 << (k + 1));
            assert!(r.reason.allows_restart(), "{:?}", r.reason);
        }
        assert_eq!(es.popsize(), lambda0 << es.restarts());
        assert!(es.restarts() >= 1, "seed {seed}: no restart");
        assert!(history
            .windows(2)
            .all(|w| w[0].evaluations < w[1].evaluations));
        let best = es.best().unwrap().1;
        if let Some(first) = first_run_best {
            assert!(best <= first);
        }
        if es.should_stop() == Some(StopReason::TargetReached) {
            found += 1;
        }
        eprintln!(
            "rastrigin 5-D seed {seed}: {} restarts, popsize {}, best {best:e} after {} evaluations, {:?}",
            es.restarts(),
            es.popsize(),
            es.evaluations(),
            es.should_stop()
        );
    }
    // IPOP finds Rastrigin's global optimum from most starts (Auger and Hansen 2005),
    // where a single default-population run almost never does.
    assert!(found >= 3, "global optimum found in {found}/{seeds} runs");

    // Without IPOP the first stop is reported and nothing restarts.
    let mut plain = Cmaes::new(&x0, &Settings::new(2.0), 0);
    while plain.should_stop().is_none() {
        drive(&mut plain, rastrigin, 1);
    }
    assert_eq!(plain.restarts(), 0);
    assert_eq!(plain.popsize(), 8);
    assert!(plain.should_stop().unwrap().allows_restart());
}

#[test]
fn ipop_stops_restarting_after_max_restarts() {
    let settings = Settings {
        ipop: true,
        max_restarts: 2,
        ..Settings::new(1.0)
    };
    // A constant function: every generation is flat, so each run stops after two.
    fn flat(_: &[f64]) -> f64 {
        1.0
    }
    let mut es = Cmaes::new(&[0.0; 3], &settings, 1);
    let mut generations = 0;
    while es.should_stop().is_none() {
        drive(&mut es, flat, 1);
        generations += 1;
        assert!(generations < 100);
    }
    assert_eq!(es.restarts(), 2);
    assert_eq!(es.popsize(), default_popsize(3) * 4);
    assert!(es.should_stop().unwrap().allows_restart());
    assert_eq!(es.restart_history()[0].reason, es.should_stop().unwrap());
}
