//! The only place with SQL: a SQLite database (WAL, busy timeout, foreign keys, migrations from
//! `migrations/`) and the rows ⇄ domain conversions of the service's tables.

mod error;
pub mod jobs;
pub mod library;
pub mod models;
pub mod runs;
pub mod skills;
pub mod tokens;

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Sqlite, SqlitePool, Transaction};

pub use error::StoreError;

/// How long a connection waits for another writer before failing with SQLITE_BUSY.
const BUSY_TIMEOUT: Duration = Duration::from_secs(10);
/// Concurrent readers; WAL lets them run beside the single writer.
const READ_CONNECTIONS: u32 = 8;

/// The service database. Writes go through a single connection and every multi-row change is one
/// `BEGIN IMMEDIATE` transaction, so writers never deadlock on lock upgrades; reads use a pool.
#[derive(Clone, Debug)]
pub struct Store {
    writer: SqlitePool,
    reader: SqlitePool,
}

/// Commits a write transaction.
pub async fn commit(tx: Transaction<'static, Sqlite>) -> Result<(), StoreError> {
    Ok(tx.commit().await?)
}

/// The database connection type that the row functions take, inside or outside a transaction.
pub type Conn = sqlx::SqliteConnection;

impl Store {
    /// Opens (creating if missing) the database at `path` and applies pending migrations.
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
        sqlx::migrate!("./migrations").run(&writer).await?;
        let reader = SqlitePoolOptions::new()
            .max_connections(READ_CONNECTIONS)
            .connect_with(options)
            .await?;
        Ok(Store { writer, reader })
    }

    /// Starts a write transaction; it takes the database write lock at once.
    pub async fn begin(&self) -> Result<Transaction<'static, Sqlite>, StoreError> {
        Ok(self.writer.begin_with("BEGIN IMMEDIATE").await?)
    }

    /// A pooled connection for reads.
    pub async fn read(&self) -> Result<sqlx::pool::PoolConnection<Sqlite>, StoreError> {
        Ok(self.reader.acquire().await?)
    }

    /// `PRAGMA integrity_check` → `true` when the database reports `ok`.
    pub async fn integrity_ok(&self) -> Result<bool, StoreError> {
        let rows: Vec<(String,)> = sqlx::query_as("PRAGMA integrity_check")
            .fetch_all(&self.reader)
            .await?;
        Ok(rows.len() == 1 && rows[0].0 == "ok")
    }

    /// Cheap liveness probe of the database.
    pub async fn ping(&self) -> Result<(), StoreError> {
        sqlx::query("SELECT 1").execute(&self.reader).await?;
        Ok(())
    }

    /// Whether [`Store::close`] was called.
    pub fn is_closed(&self) -> bool {
        self.writer.is_closed()
    }

    /// Closes both pools, waiting for connections in use.
    pub async fn close(&self) {
        self.reader.close().await;
        self.writer.close().await;
    }
}
