//! The only place with SQL, for two backends behind one typed API: SQLite (the default: WAL, busy
//! timeout, foreign keys, migrations from `migrations/`) and PostgreSQL (`database_url =
//! "postgres://…"`, migrations from `migrations/postgres/`), and the rows ⇄ domain conversions of
//! the service's tables.
//!
//! Every row function takes a [`Conn`] (a pooled connection or a write transaction of either
//! backend). Its body is the SQLite query; a PostgreSQL connection is handed at the top to the
//! function of the same name in [`postgres`], which has its own queries (`$N` parameters,
//! `sg_now()`, `FOR UPDATE SKIP LOCKED`, `pg_notify`). No SQL text is rewritten.

mod error;
pub mod jobs;
pub mod library;
pub mod models;
pub mod postgres;
pub mod runs;
pub mod skills;
pub mod tokens;

use std::ops::{Deref, DerefMut};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Duration;

use futures_core::future::BoxFuture;
use futures_core::stream::BoxStream;
use sqlx::pool::PoolConnection;
use sqlx::postgres::{PgConnectOptions, PgConnection, PgPool, PgPoolOptions};
use sqlx::sqlite::{
    SqliteConnectOptions, SqliteConnection, SqliteJournalMode, SqlitePoolOptions, SqliteSynchronous,
};
use sqlx::{Connection, Either, Executor, Postgres, Sqlite, SqlitePool, Transaction};

pub use error::StoreError;

/// How long a connection waits for another writer before failing with SQLITE_BUSY.
const BUSY_TIMEOUT: Duration = Duration::from_secs(10);
/// Concurrent readers; WAL lets them run beside the single writer.
const READ_CONNECTIONS: u32 = 8;
/// Connections of a PostgreSQL pool (per process).
const PG_CONNECTIONS: u32 = 16;
/// How long a PostgreSQL statement waits for a lock (the write lock included) before failing.
const PG_LOCK_TIMEOUT: &str = "30s";

/// Where the data lives: a SQLite file (the default) or a PostgreSQL database.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Location {
    Sqlite(PathBuf),
    Postgres(String),
}

impl Location {
    /// `postgres://…` / `postgresql://…` → PostgreSQL; `sqlite:PATH` or `sqlite://PATH` → that
    /// SQLite file; anything else is refused with the reason.
    pub fn parse(url: &str) -> Result<Location, String> {
        if url.starts_with("postgres://") || url.starts_with("postgresql://") {
            PgConnectOptions::from_str(url).map_err(|e| format!("`{}`: {e}", redact(url)))?;
            return Ok(Location::Postgres(url.to_string()));
        }
        if let Some(path) = url
            .strip_prefix("sqlite://")
            .or_else(|| url.strip_prefix("sqlite:"))
        {
            if path.is_empty() {
                return Err("a sqlite: URL needs a file path".into());
            }
            return Ok(Location::Sqlite(PathBuf::from(path)));
        }
        Err(format!(
            "`{}` is neither a postgres:// nor a sqlite: URL",
            redact(url)
        ))
    }
}

/// A database URL with its password replaced by `***`, for messages and logs.
pub fn redact(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(scheme), Some(at)) if at > scheme => {
            let userinfo = &url[scheme + 3..at];
            match userinfo.split_once(':') {
                Some((user, _)) => format!("{}{user}:***{}", &url[..scheme + 3], &url[at..]),
                None => url.to_string(),
            }
        }
        _ => url.to_string(),
    }
}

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

/// Which backend a connection belongs to, with the connection.
pub enum Backend<'a> {
    Sqlite(&'a mut SqliteConnection),
    Postgres(&'a mut PgConnection),
}

#[derive(Debug)]
enum Inner {
    SqliteTx(Transaction<'static, Sqlite>),
    SqlitePooled(PoolConnection<Sqlite>),
    PgTx(Transaction<'static, Postgres>),
    PgPooled(PoolConnection<Postgres>),
}

/// The database connection type that the row functions take, inside or outside a transaction,
/// of either backend. Queries written for SQLite run on it directly (it is a SQLite
/// [`Executor`]); [`Conn::pg`] gives the PostgreSQL connection to the PostgreSQL queries.
#[derive(Debug)]
pub struct Conn(Inner);

impl Conn {
    /// The PostgreSQL connection, when this is one.
    pub fn pg(&mut self) -> Option<&mut PgConnection> {
        match &mut self.0 {
            Inner::PgTx(tx) => Some(&mut **tx),
            Inner::PgPooled(c) => Some(&mut **c),
            _ => None,
        }
    }

    fn sqlite(&mut self) -> Option<&mut SqliteConnection> {
        match &mut self.0 {
            Inner::SqliteTx(tx) => Some(&mut **tx),
            Inner::SqlitePooled(c) => Some(&mut **c),
            _ => None,
        }
    }

    /// The backend and its connection (for code that runs portable SQL on either).
    pub fn backend(&mut self) -> Backend<'_> {
        match &mut self.0 {
            Inner::SqliteTx(tx) => Backend::Sqlite(&mut **tx),
            Inner::SqlitePooled(c) => Backend::Sqlite(&mut **c),
            Inner::PgTx(tx) => Backend::Postgres(&mut **tx),
            Inner::PgPooled(c) => Backend::Postgres(&mut **c),
        }
    }
}

fn not_sqlite() -> sqlx::Error {
    sqlx::Error::Configuration(
        "a SQLite query reached a PostgreSQL connection (a row function lacks its PostgreSQL twin)"
            .into(),
    )
}

/// SQLite queries run on a [`Conn`] of the SQLite backend; on a PostgreSQL one they fail with a
/// configuration error (every row function hands PostgreSQL connections on before that).
impl<'c> Executor<'c> for &'c mut Conn {
    type Database = Sqlite;

    fn fetch_many<'e, 'q: 'e, E>(
        self,
        query: E,
    ) -> BoxStream<
        'e,
        Result<Either<sqlx::sqlite::SqliteQueryResult, sqlx::sqlite::SqliteRow>, sqlx::Error>,
    >
    where
        'c: 'e,
        E: 'q + sqlx::Execute<'q, Sqlite>,
    {
        match self.sqlite() {
            Some(c) => c.fetch_many(query),
            None => Box::pin(futures_util::stream::once(async { Err(not_sqlite()) })),
        }
    }

    fn fetch_optional<'e, 'q: 'e, E>(
        self,
        query: E,
    ) -> BoxFuture<'e, Result<Option<sqlx::sqlite::SqliteRow>, sqlx::Error>>
    where
        'c: 'e,
        E: 'q + sqlx::Execute<'q, Sqlite>,
    {
        match self.sqlite() {
            Some(c) => c.fetch_optional(query),
            None => Box::pin(async { Err(not_sqlite()) }),
        }
    }

    fn prepare_with<'e, 'q: 'e>(
        self,
        sql: &'q str,
        parameters: &'e [sqlx::sqlite::SqliteTypeInfo],
    ) -> BoxFuture<'e, Result<sqlx::sqlite::SqliteStatement<'q>, sqlx::Error>>
    where
        'c: 'e,
    {
        match self.sqlite() {
            Some(c) => c.prepare_with(sql, parameters),
            None => Box::pin(async { Err(not_sqlite()) }),
        }
    }

    fn describe<'e, 'q: 'e>(
        self,
        sql: &'q str,
    ) -> BoxFuture<'e, Result<sqlx::Describe<Sqlite>, sqlx::Error>>
    where
        'c: 'e,
    {
        match self.sqlite() {
            Some(c) => c.describe(sql),
            None => Box::pin(async { Err(not_sqlite()) }),
        }
    }
}

/// A write transaction ([`Store::begin`]); dropped without [`commit`], it rolls back.
#[derive(Debug)]
pub struct Tx(Conn);

/// A pooled connection for reads ([`Store::read`]).
#[derive(Debug)]
pub struct Pooled(Conn);

macro_rules! deref_to_conn {
    ($t:ty) => {
        impl Deref for $t {
            type Target = Conn;
            fn deref(&self) -> &Conn {
                &self.0
            }
        }
        impl DerefMut for $t {
            fn deref_mut(&mut self) -> &mut Conn {
                &mut self.0
            }
        }
    };
}
deref_to_conn!(Tx);
deref_to_conn!(Pooled);

/// Commits a write transaction.
pub async fn commit(tx: Tx) -> Result<(), StoreError> {
    match tx.0 .0 {
        Inner::SqliteTx(tx) => tx.commit().await?,
        Inner::PgTx(tx) => tx.commit().await?,
        Inner::SqlitePooled(_) | Inner::PgPooled(_) => unreachable!("a Tx holds a transaction"),
    }
    Ok(())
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
        sqlx::migrate!("../../migrations").run(&writer).await?;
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
        sqlx::migrate!("../../migrations/postgres").run(&pool).await?;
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
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(dir);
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
        let sqlite = versions("migrations");
        assert!(!sqlite.is_empty());
        assert_eq!(sqlite, versions("migrations/postgres"));
    }

    #[test]
    fn database_urls_name_their_backend() {
        assert_eq!(
            Location::parse("postgres://u:p@db:5432/sg").unwrap(),
            Location::Postgres("postgres://u:p@db:5432/sg".into())
        );
        assert!(matches!(
            Location::parse("postgresql://db/sg"),
            Ok(Location::Postgres(_))
        ));
        assert_eq!(
            Location::parse("sqlite:/var/sg.db").unwrap(),
            Location::Sqlite("/var/sg.db".into())
        );
        assert!(Location::parse("sqlite:").is_err());
        let err = Location::parse("mysql://u:secret@db/sg").unwrap_err();
        assert!(err.contains("u:***@db") && !err.contains("secret"), "{err}");
    }
}
