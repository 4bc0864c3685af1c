use skillgraph_sim::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let fam = args.get(1).map(|s| s.as_str()).unwrap_or("flocking");
    let b: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let steps: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(200000);
    let cfg = if fam == "flocking" {
        SimConfig::from_features(&[b, 6.0], fam, &[1.0, 0.0, 0.6, 3.0]).unwrap()
    } else {
        SimConfig::from_features(&[b, 6.0], fam, &[1.0, 0.0, 1.0, 3.0, 0.3]).unwrap()
    };
    let mut env = Env::new(cfg).unwrap();
    let mut p = policy::random(1);
    let mut a = vec![0.0; env.n_agents() * 2];
    let pool: Vec<Vec<f32>> = (0..64)
        .map(|_| {
            p(&[], &mut a);
            a.clone()
        })
        .collect();
    env.reset(0);
    let t = std::time::Instant::now();
    let mut seed = 0;
    for k in 0..steps {
        if env.done() {
            seed += 1;
            env.reset(seed);
        }
        env.step(&pool[k % 64]);
    }
    println!("{:.0} steps/s", steps as f64 / t.elapsed().as_secs_f64());
}
