//! `library train`: the manifest's skills trained on `--jobs` threads, each with its progress
//! bar, skipping those already trained with the same configuration.

use std::collections::VecDeque;
use std::sync::Mutex;
use std::time::Instant;

use indicatif::MultiProgress;

use super::LibraryTrainArgs;
use crate::cli::sim::flags::parse_red;
use crate::cli::skill::report::{progress_bar, round_message};
use crate::cli::InputError;
use crate::graph::manifest::Library;
use crate::lab::library_training::{self, Plan, PlanOptions};

pub fn train(args: LibraryTrainArgs) -> anyhow::Result<()> {
    if args.jobs == 0 {
        return Err(InputError::new("--jobs: must be at least 1").into());
    }
    if args.episodes == Some(0) {
        return Err(InputError::new("--episodes: must be at least 1").into());
    }
    let lib = Library::load(&args.dir).map_err(|e| InputError::new(format!("--dir: {e}")))?;
    let options = PlanOptions {
        only: args.only.as_deref(),
        seed: args.seed,
        episodes: args.episodes,
        red: parse_red(&args.red)?,
    };
    let all = library_training::plans(&lib, &options)?;
    if all.is_empty() {
        return Err(InputError::new(format!(
            "--only: no skill matches `{}`",
            args.only.unwrap_or_default()
        ))
        .into());
    }
    let todo: VecDeque<Plan> = all
        .into_iter()
        .filter(|p| {
            let entry = lib.skill(&p.name).expect("planned skills exist");
            let skip = !args.force && library_training::up_to_date(&args.dir, entry, &p.key);
            if skip {
                println!("{:<16} up to date, skipped", p.name);
            }
            !skip
        })
        .collect();
    let count = todo.len();
    let started = Instant::now();
    let (queue, lib) = (Mutex::new(todo), Mutex::new(lib));
    let bars_out = MultiProgress::new();
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..args.jobs.min(count) {
            s.spawn(|| loop {
                let Some(plan) = queue.lock().expect("queue lock").pop_front() else {
                    break;
                };
                match train_one(&plan, &args, &lib, &bars_out) {
                    Ok(line) if bars_out.is_hidden() => println!("{line}"),
                    Ok(line) => bars_out.println(line).unwrap_or(()),
                    Err(e) => failures
                        .lock()
                        .expect("failure lock")
                        .push(format!("{}: {e:#}", plan.name)),
                }
            });
        }
    });
    let minutes = started.elapsed().as_secs_f64() / 60.0;
    println!(
        "trained {count} skills in {minutes:.1} min ({} jobs)",
        args.jobs
    );
    let failures = failures.into_inner().expect("failure lock");
    anyhow::ensure!(
        failures.is_empty(),
        "{} skills failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
    Ok(())
}

/// Trains one skill under its own progress bar; the line to print when it is done.
fn train_one(
    plan: &Plan,
    args: &LibraryTrainArgs,
    lib: &Mutex<Library>,
    bars_out: &MultiProgress,
) -> anyhow::Result<String> {
    let bar = bars_out.add(progress_bar(
        plan.config.episodes,
        &format!("{:<16}", plan.name),
    ));
    let trained = library_training::train_one(plan, &args.dir, lib, |log| {
        bar.set_position(log.episode as u64);
        bar.set_message(round_message(log));
    });
    bar.finish_and_clear();
    let trained = trained?;
    Ok(format!(
        "{:<16} {:>5} episodes {:>7.1} s  {}",
        plan.name, trained.episodes, trained.train_s, trained.check
    ))
}
