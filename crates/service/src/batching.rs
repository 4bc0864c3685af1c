//! Dynamic batching of single queries, as model servers do: a query that arrives while no other
//! is being answered is answered at once on the request's thread; queries that arrive while
//! others are in progress queue up and are answered together (one matrix product per encoder) on
//! batch threads. An idle server adds no hand-off; a busy one encodes many queries per pass.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};

use skillgraph_graph::{DecisionConfig, GraphError, GraphModel, Query, QueryResult};
use tokio::sync::oneshot;

use super::ServiceError;

/// Most queries answered in one batch.
const MAX_BATCH: usize = 128;

struct Job {
    model: Arc<GraphModel>,
    query: Query,
    reply: oneshot::Sender<Result<QueryResult, GraphError>>,
}

/// The queue in front of the batch workers (half the cores, at least one).
pub struct QueryBatcher {
    jobs: Sender<Job>,
    defaults: DecisionConfig,
    /// Queries being answered right now, inline or batched.
    in_progress: AtomicUsize,
}

/// Counts a query as in progress until dropped.
struct InProgress<'a>(&'a AtomicUsize);

impl Drop for InProgress<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

impl QueryBatcher {
    pub fn start(defaults: DecisionConfig) -> QueryBatcher {
        let (jobs, queue) = mpsc::channel();
        let queue = Arc::new(Mutex::new(queue));
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        for i in 0..cores.div_ceil(2) {
            let (queue, defaults) = (Arc::clone(&queue), defaults.clone());
            std::thread::Builder::new()
                .name(format!("query-batch-{i}"))
                .spawn(move || work(&queue, &defaults))
                .expect("the query batch thread starts");
        }
        QueryBatcher {
            jobs,
            defaults,
            in_progress: AtomicUsize::new(0),
        }
    }

    /// Answers `query` with `model`: at once when nothing else is in progress, else in the next
    /// batch.
    pub async fn query(
        &self,
        model: Arc<GraphModel>,
        query: Query,
    ) -> Result<QueryResult, ServiceError> {
        let others = self.in_progress.fetch_add(1, Ordering::AcqRel);
        let _counted = InProgress(&self.in_progress);
        if others == 0 {
            return Ok(model.query(&query, &self.defaults)?);
        }
        let (reply, answer) = oneshot::channel();
        let gone = || ServiceError::Internal("the query batch workers stopped".into());
        self.jobs
            .send(Job {
                model,
                query,
                reply,
            })
            .map_err(|_| gone())?;
        Ok(answer.await.map_err(|_| gone())??)
    }
}

/// Takes every waiting job (up to [`MAX_BATCH`]) and answers those sharing a model together;
/// ends when the batcher is dropped.
fn work(queue: &Mutex<Receiver<Job>>, defaults: &DecisionConfig) {
    // The engine scores a batch with rayon; on this thread alone, so batch workers never wait
    // on (or spin in) the global pool that training also uses.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .use_current_thread()
        .build()
        .expect("a one-thread pool builds");
    loop {
        let mut jobs = {
            let queue = queue.lock().expect("query queue lock");
            let Ok(first) = queue.recv() else { return };
            let mut jobs = vec![first];
            while jobs.len() < MAX_BATCH {
                match queue.try_recv() {
                    Ok(job) => jobs.push(job),
                    Err(_) => break,
                }
            }
            jobs
        };
        while !jobs.is_empty() {
            let same = jobs
                .iter()
                .take_while(|j| Arc::ptr_eq(&j.model, &jobs[0].model))
                .count();
            let mut batch: Vec<Job> = jobs.drain(..same).collect();
            // A caller that went away (timeout, disconnect) no longer wants its answer.
            if batch.len() == 1 {
                let job = batch.pop().expect("one job");
                let _ = job.reply.send(job.model.query(&job.query, defaults));
                continue;
            }
            let model = Arc::clone(&batch[0].model);
            let (queries, replies): (Vec<Query>, Vec<_>) =
                batch.into_iter().map(|j| (j.query, j.reply)).unzip();
            let answers = pool.install(|| model.query_batch(&queries, defaults));
            for (answer, reply) in answers.into_iter().zip(replies) {
                let _ = reply.send(answer);
            }
        }
    }
}
