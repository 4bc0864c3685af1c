//! `library report`: the trained library as a Markdown table of episodes, training time,
//! evaluations (trained and untrained, against both red rules) and bars.

use super::LibraryReportArgs;
use crate::cli::InputError;
use crate::graph::manifest::Library;
use crate::lab::library_training::nominal;
use crate::marl::bars;
use crate::marl::evaluate::Evaluation;
use crate::sim::Boundary;

/// The headline figure cells of an evaluation, for the report table.
fn cells(e: &Evaluation) -> String {
    match e {
        Evaluation::Flocking(f) => format!(
            "distance error {:.3} m = {:.3}·d_ref ± {:.3}, order {:.4} ± {:.4}",
            f.distance_error.mean,
            f.distance_error_ratio.mean,
            f.distance_error_ratio.std,
            f.order.mean,
            f.order.std
        ),
        Evaluation::Adversarial(a) => format!(
            "{}red alive {:.1} ± {:.1}, green alive {:.1}, wins {}/{}, exchange {}",
            a.red_model
                .map(|m| format!("vs {m} red: "))
                .unwrap_or_default(),
            a.red_alive.mean,
            a.red_alive.std,
            a.green_alive.mean,
            a.wins,
            a.episodes,
            a.exchange_ratio
                .map_or("–".to_string(), |x| format!("{x:.2}"))
        ),
    }
}

/// The cells of an evaluation and, for adversarial skills, the one against the other red.
fn both_cells(main: Option<Evaluation>, other: Option<Evaluation>) -> String {
    match (main, other) {
        (Some(m), Some(o)) => format!("{}; {}", cells(&m), cells(&o)),
        (Some(m), None) => cells(&m),
        _ => String::new(),
    }
}

pub fn report(args: LibraryReportArgs) -> anyhow::Result<()> {
    let lib = Library::load(&args.dir).map_err(|e| InputError::new(format!("--dir: {e}")))?;
    let resolved = lib.resolve()?;
    println!("| skill | episodes (shipped) | wall time | trained | untrained | bar |");
    println!("|---|---|---|---|---|---|");
    let mut total = 0.0;
    for (entry, spec) in lib.skills.iter().zip(&resolved.skills) {
        let Some(m) = &entry.metrics else {
            println!("| {} | – | – | not trained | – | – |", entry.name);
            continue;
        };
        let eval = |k: &str| {
            m.get(k)
                .cloned()
                .and_then(|v| serde_json::from_value::<Evaluation>(v).ok())
        };
        let boundary = Boundary::from_feature(nominal(
            &lib.schema.environment,
            &spec.env_ranges,
            "boundary",
        )?)?;
        let check = eval("evaluation").map(|e| bars::check(&e, boundary));
        let secs = m
            .get("train_seconds")
            .and_then(|v| v.as_f64())
            .unwrap_or(0.0);
        total += secs;
        println!(
            "| {} | {} ({}) | {:.1} min | {} | {} | {} |",
            entry.name,
            m.get("episodes").and_then(|v| v.as_u64()).unwrap_or(0),
            m.get("selected_episode")
                .and_then(|v| v.as_u64())
                .unwrap_or(0),
            secs / 60.0,
            both_cells(eval("evaluation"), eval("evaluation_other_red")),
            both_cells(eval("untrained"), eval("untrained_other_red")),
            check
                .map(|c| if c.passed { "pass" } else { "**fail**" })
                .unwrap_or("–"),
        );
    }
    println!("\nsum of per-skill training times: {:.1} min", total / 60.0);
    Ok(())
}
