use grainsph::calibrate::{bench, config::Config, fit_samples, synth};
use std::path::Path;

#[test]
fn debug_zero_noise() {
    let law = bench::truth_law();
    let runs = synth::standard_runs(law.state.rho_0, law.state.rho_max, 20);
    let samples = synth::generate(&law, &runs, 0.0, 2500.0, 1);
    let mut cfg = Config::parse(&bench::truth_config_toml("x.csv"), Path::new("t.toml")).unwrap(); cfg.fit.max_iters = std::env::var("MI").map(|v| v.parse().unwrap()).unwrap_or(60);
    let out = fit_samples(&cfg, &samples, Path::new("t.toml")).unwrap();
    println!("{}", out.report.text_summary());
    for s in &out.report.stages { println!("{:?}", s); }
    println!("{:?}", out.report.histories);
    println!("truth {:?}", law);
}
