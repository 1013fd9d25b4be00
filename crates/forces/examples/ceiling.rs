//! The machine's ceilings, for judging how far the pair loop is from them (issue 17, `pipelines/bench/ceiling.sh`):
//! memory bandwidth as STREAM measures it (copy b = a and triad a = b + s·c over arrays far larger than the caches,
//! bytes read plus written) and peak double-precision arithmetic (independent chains of fused multiply-adds over
//! four-wide vectors, two flops each), on one thread and on every thread rayon has. Prints one JSON object.
//!
//! Usage: `cargo run --release -p plugflow-forces --example ceiling [ARRAY_MIB=256]`

use std::time::Instant;

use rayon::prelude::*;

/// Best of this many repetitions, as STREAM reports (the first touches the pages).
const REPEATS: usize = 6;
const CHUNK: usize = 1 << 16;

fn best(mut f: impl FnMut()) -> f64 {
    (0..REPEATS)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// GB/s of copy and triad on `threads` threads over arrays of `n` doubles.
fn stream(n: usize, threads: usize) -> (f64, f64) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let mut a = vec![1.0f64; n];
        let mut b = vec![2.0f64; n];
        let c = vec![0.5f64; n];
        let copy = best(|| {
            b.par_chunks_mut(CHUNK)
                .zip(a.par_chunks(CHUNK))
                .for_each(|(b, a)| b.copy_from_slice(a));
        });
        let triad = best(|| {
            a.par_chunks_mut(CHUNK)
                .zip(b.par_chunks(CHUNK))
                .zip(c.par_chunks(CHUNK))
                .for_each(|((a, b), c)| {
                    for ((a, b), c) in a.iter_mut().zip(b).zip(c) {
                        *a = b + 3.0 * c;
                    }
                });
        });
        std::hint::black_box((&a, &b));
        (16.0 * n as f64 / copy / 1e9, 24.0 * n as f64 / triad / 1e9)
    })
}

/// GFLOP/s of fused multiply-adds: per thread, 8 independent chains of 4 lanes (enough to cover the FMA latency of
/// two pipes), `iterations` rounds each.
fn peak_flops(threads: usize, iterations: usize) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let seconds = best(|| {
            let sums: Vec<f64> = (0..threads)
                .into_par_iter()
                .map(|t| fma_chains(1.0 + t as f64 * 1e-3, iterations))
                .collect();
            std::hint::black_box(sums);
        });
        (threads * iterations * 8 * 4 * 2) as f64 / seconds / 1e9
    })
}

/// 8 chains of 4-wide FMAs (the AVX2 instruction, as the pair loop's build target has it), `iterations` rounds.
fn fma_chains(start: f64, iterations: usize) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("fma") && is_x86_feature_detected!("avx") {
        // SAFETY: the features the function is compiled for were detected on this CPU just above.
        return unsafe { fma_chains_avx(start, iterations) };
    }
    let mut acc = [start; 32];
    let (m, c) = (std::hint::black_box(0.999_999), std::hint::black_box(1e-7));
    for _ in 0..iterations {
        for x in acc.iter_mut() {
            *x = x.mul_add(m, c);
        }
    }
    acc.iter().sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
unsafe fn fma_chains_avx(start: f64, iterations: usize) -> f64 {
    use std::arch::x86_64::*;
    let m = _mm256_set1_pd(std::hint::black_box(0.999_999));
    let c = _mm256_set1_pd(std::hint::black_box(1e-7));
    let mut acc = [_mm256_set1_pd(start); 8];
    for _ in 0..iterations {
        for a in acc.iter_mut() {
            *a = _mm256_fmadd_pd(*a, m, c);
        }
    }
    let mut out = [0.0f64; 4];
    let mut total = 0.0;
    for a in acc {
        // SAFETY: out holds four doubles, what an unaligned 256-bit store writes.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), a) };
        total += out.iter().sum::<f64>();
    }
    total
}

fn main() {
    let mib: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("ARRAY_MIB: a whole number of MiB"))
        .unwrap_or(256);
    let n = mib * (1 << 20) / 8;
    let all = rayon::current_num_threads();
    let counts = if all > 1 { vec![1, all] } else { vec![1] };
    let mut rows = Vec::new();
    for threads in counts {
        let (copy, triad) = stream(n, threads);
        let flops = peak_flops(threads, 20_000_000);
        rows.push(format!(
            "{{\"threads\": {threads}, \"copy_gb_per_s\": {copy:.2}, \"triad_gb_per_s\": {triad:.2}, \
             \"fma_gflop_per_s\": {flops:.2}}}"
        ));
    }
    println!(
        "{{\"array_mib\": {mib}, \"threads\": [{}]}}",
        rows.join(", ")
    );
}
