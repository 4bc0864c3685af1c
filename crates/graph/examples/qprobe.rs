use skillgraph_graph::{decision::DecisionConfig, library::Library, model::GraphModel, paper};
use std::path::Path;
use std::time::Instant;
fn main() {
    let dir = Path::new("skills");
    let lib = Library::load(dir).unwrap();
    let model = GraphModel::load(&dir.join("graph.safetensors"), &lib).unwrap();
    let qs: Vec<_> = paper::load(dir)
        .unwrap()
        .iter()
        .map(|c| c.query())
        .collect();
    let cfg = DecisionConfig::default();
    let n: usize = std::env::var("N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20000);
    let mut t = Vec::new();
    for q in qs.iter().cycle().take(n) {
        let s = Instant::now();
        std::hint::black_box(model.query(q, &cfg).unwrap());
        t.push(s.elapsed().as_nanos());
    }
    t.sort();
    println!("p50 {} ns", t[t.len() / 2]);
}
