//! The adaptive numerics of the live settled step against the plain per-period loop on
//! hundreds of episodes (issue 27: outcome and step count alike in ≥ 99 %, depth within
//! 0.05 mm in ≥ 95 %): K = 1, K = 0.1, the fuzzy controller, a position-control Q-table and a
//! DDPG actor trained on the default, each `N` episodes (default 50) of run seed 4242.
//!
//!     cargo run --release --example live_agreement [-- N]

#[path = "../tests/support/agreement.rs"]
mod agreement;

use pegrl::env::peg::ContactSampling;

fn main() {
    let n: usize = std::env::args().nth(1).map_or(50, |s| s.parse().expect("a number of episodes"));
    let started = std::time::Instant::now();
    let cases = agreement::cases();
    let a = agreement::compare(&cases, n, 4242, ContactSampling::Adaptive);
    println!("| controller | episodes | same outcome and steps | also depth within 0.05 mm |");
    println!("|---|---|---|---|");
    for (label, compared, end, depth) in &a.per_case {
        println!("| {label} | {compared} | {end} | {depth} |");
    }
    let pct = |x: usize| 100.0 * x as f64 / a.compared as f64;
    println!(
        "| all | {} | {} ({:.1} %) | {} ({:.1} %) |",
        a.compared,
        a.same_end,
        pct(a.same_end),
        a.same_depth,
        pct(a.same_depth)
    );
    for miss in &a.misses {
        println!("- {miss}");
    }
    eprintln!("{:.0} s", started.elapsed().as_secs_f64());
}
