//! The command line's model registry: the database, library and active graph model that `serve`
//! uses (the embedded SQLite under `./data/` by default), opened without the server's background
//! work, so a model trained by `graph train` is the one `serve` answers with, and back.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use tokio::runtime::Runtime;

use crate::config::Config;
use crate::graph::train::{train, TrainProgress};
use crate::graph::{GraphError, GraphModel, Library, TrainProtocol};
use crate::service::Service;

/// Where the library and the models live.
#[derive(Debug, Clone, Args)]
pub struct Paths {
    /// Library directory (manifest + skill weights), imported into the database on first use.
    #[arg(long, default_value = "skills", env = "SKILLGRAPH_LIBRARY")]
    pub library: PathBuf,
    /// Data directory of the database that holds the library and the graph model versions (the
    /// one `serve --data-dir` uses).
    #[arg(long, default_value = "data", env = "SKILLGRAPH_DATA_DIR")]
    pub data: PathBuf,
}

/// An open registry: the service's store and models, driven from synchronous command code.
pub struct Registry {
    runtime: Runtime,
    service: Arc<Service>,
}

impl Registry {
    /// Opens (creating on first use) the database under `paths.data`, importing the library
    /// from `paths.library` and its shipped model when the database is new. `SKILLGRAPH_*`
    /// variables apply as for `serve` (e.g. `SKILLGRAPH_DATABASE_URL`).
    pub fn open(paths: &Paths) -> anyhow::Result<Registry> {
        let quoted = |p: &PathBuf| toml::Value::String(p.display().to_string()).to_string();
        let flags = [
            ("data_dir".to_string(), quoted(&paths.data)),
            ("library_dir".to_string(), quoted(&paths.library)),
        ];
        let config = Config::load(None, std::env::vars(), &flags)?;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        let service = runtime
            .block_on(Service::open(config))
            .with_context(|| format!("cannot open the database under {}", paths.data.display()))?;
        Ok(Registry { runtime, service })
    }

    /// The library as the database holds it (the imported one, with every upload since).
    pub fn library(&self) -> anyhow::Result<Library> {
        Ok(self.runtime.block_on(self.service.library())?)
    }

    /// The active model when it was trained on exactly `library`.
    pub fn active_model(&self, library: &Library) -> Option<GraphModel> {
        let model = self.service.active_model()?;
        (model.meta().library_fingerprint == library.fingerprint()).then(|| (*model).clone())
    }

    /// Trains a model on the stored library (progress on stderr), writes it to each of `exports`
    /// (safetensors files), then stores it and makes it the active version; a file that cannot be
    /// written stops before the activation.
    pub fn train(&self, cfg: &TrainProtocol, exports: &[PathBuf]) -> anyhow::Result<GraphModel> {
        let library = self.library()?;
        let model = train_with_progress(&library, cfg)?;
        for path in exports {
            model
                .save(path)
                .with_context(|| format!("writing the model to {}", path.display()))?;
            eprintln!("model written to {}", path.display());
        }
        self.runtime
            .block_on(self.service.add_model(model.clone()))?;
        let q = model.quality();
        let s = &model.meta().stats;
        eprintln!(
            "model {} trained in {:.1} s ({} iterations, {} steps{}); class centres first with S ≥ 0.95: {}/{}; in-class points selected: {}/{}; active in {}",
            model.version(),
            s.seconds,
            s.iterations_run,
            s.steps,
            if s.stopped_early { ", quality reached" } else { "" },
            q.centres_first,
            q.skills,
            q.in_class_selected,
            q.in_class_points,
            self.service.config().data_dir.display()
        );
        Ok(model)
    }

    /// The active model of `library`, training (and activating) one with the default protocol
    /// first when there is none. `library` must be the stored one.
    pub fn model_for(&self, library: &Library) -> anyhow::Result<GraphModel> {
        if let Some(model) = self.active_model(library) {
            return Ok(model);
        }
        let stored = self.library()?;
        anyhow::ensure!(
            stored.fingerprint() == library.fingerprint(),
            "the database under {} holds another library ({} skills, fingerprint {}) than the one asked for ({} skills, fingerprint {}); pass --data with another directory",
            self.service.config().data_dir.display(),
            stored.skills.len(),
            stored.fingerprint(),
            library.skills.len(),
            library.fingerprint()
        );
        eprintln!(
            "no trained graph model for the current library; training one (default protocol)"
        );
        self.train(&TrainProtocol::default(), &[])
    }
}

/// The active model for `library` in the registry at `paths`, training one first if there is
/// none.
pub fn model_for(paths: &Paths, library: &Library) -> anyhow::Result<GraphModel> {
    Registry::open(paths)?.model_for(library)
}

fn train_with_progress(library: &Library, cfg: &TrainProtocol) -> Result<GraphModel, GraphError> {
    let bar = ProgressBar::new(cfg.iterations as u64);
    bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "training graph {bar:30} {pos}/{len} iterations {msg} [{elapsed_precise}]",
        )
        .expect("valid template"),
    );
    let mut report = |p: &TrainProgress| {
        bar.set_position(p.iteration as u64);
        bar.set_message(format!(
            "loss {:.4} (ranking {:.4}, score {:.4}, calibration {:.4})",
            p.losses.total, p.losses.ranking, p.losses.score, p.losses.calibration
        ));
    };
    let model = train(library, cfg, &mut report);
    bar.finish_and_clear();
    model
}
