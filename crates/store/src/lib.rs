//! The only place with SQL, for two backends behind one typed API: SQLite (the default: WAL, busy
//! timeout, foreign keys, migrations from `migrations/sqlite/`) and PostgreSQL (`database_url =
//! "postgres://…"`, migrations from `migrations/postgres/`).
//!
//! Every aggregate (`catalog`, `skills`, `models`, `runs`, `jobs`, `tokens`) is a module of typed
//! functions taking a [`Conn`] (a pooled connection or a write transaction of either backend);
//! [`dispatch`] hands each call to the function of the same name in [`sqlite`] or [`postgres`],
//! sibling modules that each own their dialect's queries. Both read and write the domain types of
//! [`records`]; what their rows share is decoded once, in [`rows`].

pub mod atlas;
pub mod catalog;
mod conn;
mod dispatch;
mod error;
pub mod jobs;
mod location;
pub mod models;
pub mod postgres;
mod records;
mod rows;
pub mod runs;
pub mod skills;
mod sqlite;
pub mod tokens;

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use sqlx::postgres::{PgConnectOptions, PgConnection, PgPool, PgPoolOptions};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Connection, SqlitePool};

use conn::Inner;
pub use conn::{commit, Backend, Conn, Pooled, Tx};
pub use error::StoreError;
pub use location::{redact, Location};

/// How long a connection waits for another writer before failing with SQLITE_BUSY.
const BUSY_TIMEOUT: Duration = Duration::from_secs(10);
/// Concurrent readers; WAL lets them run beside the single writer.
const READ_CONNECTIONS: u32 = 8;
/// Connections of a PostgreSQL pool (per process).
const PG_CONNECTIONS: u32 = 16;
/// How long a PostgreSQL statement waits for a lock (the write lock included) before failing.
const PG_LOCK_TIMEOUT: &str = "30s";

#[derive(Clone, Debug)]
enum Pools {
    /// Writes go through a single connection; reads use a pool.
    Sqlite {
        writer: SqlitePool,
        reader: SqlitePool,
    },
    Postgres {
        pool: PgPool,
        options: PgConnectOptions,
    },
}

/// The service database. Every multi-row change is one write transaction, and write
/// transactions never interleave: SQLite's `BEGIN IMMEDIATE` on the single writer connection,
/// and on PostgreSQL a transaction-scoped advisory lock ([`postgres::WRITE_LOCK`]) that every
/// write transaction of every replica takes first, so the service's check-then-write steps hold
/// across processes. Job claims are the exception: [`Store::begin_claim`] takes no write lock on
/// PostgreSQL, the claim itself locks one queued row with `FOR UPDATE SKIP LOCKED`.
#[derive(Clone, Debug)]
pub struct Store {
    pools: Pools,
}

impl Store {
    /// Opens (creating if missing) the SQLite database at `path` and applies pending migrations.
    pub async fn open(path: &Path) -> Result<Store, StoreError> {
        let options = SqliteConnectOptions::from_str("sqlite:")?
            .filename(path)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            // FULL: a committed upload or activation survives power loss, not only kill -9.
            .synchronous(SqliteSynchronous::Full)
            .busy_timeout(BUSY_TIMEOUT)
            .foreign_keys(true);
        let writer = SqlitePoolOptions::new()
            .max_connections(1)
            .connect_with(options.clone())
            .await?;
        sqlx::migrate!("../../migrations/sqlite")
            .run(&writer)
            .await?;
        let reader = SqlitePoolOptions::new()
            .max_connections(READ_CONNECTIONS)
            .connect_with(options)
            .await?;
        Ok(Store {
            pools: Pools::Sqlite { writer, reader },
        })
    }

    /// Connects to the PostgreSQL database at `url` and applies pending migrations (replicas
    /// starting together wait for each other: the migrator holds an advisory lock).
    pub async fn connect_postgres(url: &str) -> Result<Store, StoreError> {
        let options = PgConnectOptions::from_str(url)?
            .application_name("skillgraph")
            .options([("lock_timeout", PG_LOCK_TIMEOUT)]);
        let pool = PgPoolOptions::new()
            .max_connections(PG_CONNECTIONS)
            .acquire_timeout(Duration::from_secs(30))
            .connect_with(options.clone())
            .await?;
        sqlx::migrate!("../../migrations/postgres")
            .run(&pool)
            .await?;
        Ok(Store {
            pools: Pools::Postgres { pool, options },
        })
    }

    /// Opens the database at `location`.
    pub async fn open_at(location: &Location) -> Result<Store, StoreError> {
        match location {
            Location::Sqlite(path) => Store::open(path).await,
            Location::Postgres(url) => Store::connect_postgres(url).await,
        }
    }

    /// Whether this is the PostgreSQL backend (shared by any number of replicas).
    pub fn is_postgres(&self) -> bool {
        matches!(self.pools, Pools::Postgres { .. })
    }

    /// `sqlite` or `postgres`.
    pub fn backend_name(&self) -> &'static str {
        match self.pools {
            Pools::Sqlite { .. } => "sqlite",
            Pools::Postgres { .. } => "postgres",
        }
    }

    /// Starts a write transaction; it takes the database write lock at once.
    pub async fn begin(&self) -> Result<Tx, StoreError> {
        match &self.pools {
            Pools::Sqlite { writer, .. } => Ok(Tx(Conn(Inner::SqliteTx(
                writer.begin_with("BEGIN IMMEDIATE").await?,
            )))),
            Pools::Postgres { pool, .. } => {
                let mut tx = pool.begin().await?;
                postgres::take_write_lock(&mut tx).await?;
                Ok(Tx(Conn(Inner::PgTx(tx))))
            }
        }
    }

    /// Starts the transaction of a job claim: [`Store::begin`] on SQLite; on PostgreSQL a plain
    /// transaction without the write lock (the claim locks its row with `FOR UPDATE SKIP
    /// LOCKED`, so concurrent claims on any replica neither wait for each other nor take the
    /// same job).
    pub async fn begin_claim(&self) -> Result<Tx, StoreError> {
        match &self.pools {
            Pools::Sqlite { .. } => self.begin().await,
            Pools::Postgres { pool, .. } => Ok(Tx(Conn(Inner::PgTx(pool.begin().await?)))),
        }
    }

    /// A pooled connection for reads.
    pub async fn read(&self) -> Result<Pooled, StoreError> {
        Ok(Pooled(Conn(match &self.pools {
            Pools::Sqlite { reader, .. } => Inner::SqlitePooled(reader.acquire().await?),
            Pools::Postgres { pool, .. } => Inner::PgPooled(pool.acquire().await?),
        })))
    }

    /// SQLite: `PRAGMA integrity_check` → `true` when the database reports `ok`. PostgreSQL has
    /// no such check: `true` when it answers.
    pub async fn integrity_ok(&self) -> Result<bool, StoreError> {
        match &self.pools {
            Pools::Sqlite { reader, .. } => {
                let rows: Vec<(String,)> = sqlx::query_as("PRAGMA integrity_check")
                    .fetch_all(reader)
                    .await?;
                Ok(rows.len() == 1 && rows[0].0 == "ok")
            }
            Pools::Postgres { pool, .. } => {
                sqlx::query("SELECT 1").execute(pool).await?;
                Ok(true)
            }
        }
    }

    /// Cheap liveness probe of the database.
    pub async fn ping(&self) -> Result<(), StoreError> {
        match &self.pools {
            Pools::Sqlite { reader, .. } => {
                sqlx::query("SELECT 1").execute(reader).await?;
            }
            Pools::Postgres { pool, .. } => {
                sqlx::query("SELECT 1").execute(pool).await?;
            }
        }
        Ok(())
    }

    /// Whether [`Store::close`] was called.
    pub fn is_closed(&self) -> bool {
        match &self.pools {
            Pools::Sqlite { writer, .. } => writer.is_closed(),
            Pools::Postgres { pool, .. } => pool.is_closed(),
        }
    }

    /// Closes the pools, waiting for connections in use.
    pub async fn close(&self) {
        match &self.pools {
            Pools::Sqlite { writer, reader } => {
                reader.close().await;
                writer.close().await;
            }
            Pools::Postgres { pool, .. } => pool.close().await,
        }
    }

    /// The PostgreSQL pool and connect options (`None` on SQLite), for listeners and locks held
    /// on their own connections.
    pub fn pg_pool(&self) -> Option<(&PgPool, &PgConnectOptions)> {
        match &self.pools {
            Pools::Postgres { pool, options } => Some((pool, options)),
            Pools::Sqlite { .. } => None,
        }
    }

    /// The right to run a training run: on PostgreSQL a session advisory lock
    /// ([`postgres::TRAINING_LOCK`]) on a connection of its own, held until the guard is
    /// dropped or the process dies (then PostgreSQL releases it); `None` when another replica
    /// holds it. On SQLite (one process) always granted.
    pub async fn try_training_lock(&self) -> Result<Option<TrainingLock>, StoreError> {
        let Some((_, options)) = self.pg_pool() else {
            return Ok(Some(TrainingLock { conn: None }));
        };
        let mut conn = PgConnection::connect_with(options).await?;
        let (got,): (bool,) = sqlx::query_as("SELECT pg_try_advisory_lock($1)")
            .bind(postgres::TRAINING_LOCK)
            .fetch_one(&mut conn)
            .await?;
        if got {
            Ok(Some(TrainingLock { conn: Some(conn) }))
        } else {
            conn.close().await?;
            Ok(None)
        }
    }
}

/// Held while this process runs a training run (see [`Store::try_training_lock`]). Dropping it
/// closes its connection, which releases the lock.
#[derive(Debug)]
pub struct TrainingLock {
    conn: Option<PgConnection>,
}

impl TrainingLock {
    /// Whether the lock is still held (its connection answers): a lost connection means another
    /// replica may take the lock.
    pub async fn is_held(&mut self) -> bool {
        match &mut self.conn {
            None => true,
            Some(conn) => conn.ping().await.is_ok(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn versions(dir: &str) -> Vec<String> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(dir);
        let mut v: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| {
                let name = e.unwrap().file_name().to_string_lossy().into_owned();
                name.strip_suffix(".sql")
                    .and_then(|n| n.split('_').next())
                    .map(str::to_string)
            })
            .collect();
        v.sort();
        v
    }

    #[test]
    fn each_sqlite_migration_has_its_postgres_twin() {
        let sqlite = versions("migrations/sqlite");
        assert!(!sqlite.is_empty());
        assert_eq!(sqlite, versions("migrations/postgres"));
    }
}
