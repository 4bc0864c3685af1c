//! The connections the aggregates' functions take: a pooled connection or a write transaction of
//! either backend, and the commit of a transaction.

use std::ops::{Deref, DerefMut};

use sqlx::pool::PoolConnection;
use sqlx::postgres::PgConnection;
use sqlx::sqlite::SqliteConnection;
use sqlx::{Postgres, Sqlite, Transaction};

use crate::error::StoreError;

/// Which backend a connection belongs to, with the connection.
pub enum Backend<'a> {
    Sqlite(&'a mut SqliteConnection),
    Postgres(&'a mut PgConnection),
}

#[derive(Debug)]
pub(crate) enum Inner {
    SqliteTx(Transaction<'static, Sqlite>),
    SqlitePooled(PoolConnection<Sqlite>),
    PgTx(Transaction<'static, Postgres>),
    PgPooled(PoolConnection<Postgres>),
}

/// The database connection the aggregates' functions take, inside or outside a transaction, of
/// either backend; [`Conn::backend`] names the backend and gives its connection.
#[derive(Debug)]
pub struct Conn(pub(crate) Inner);

impl Conn {
    /// The backend and its connection.
    pub fn backend(&mut self) -> Backend<'_> {
        match &mut self.0 {
            Inner::SqliteTx(tx) => Backend::Sqlite(tx),
            Inner::SqlitePooled(c) => Backend::Sqlite(c),
            Inner::PgTx(tx) => Backend::Postgres(tx),
            Inner::PgPooled(c) => Backend::Postgres(c),
        }
    }
}

/// A write transaction ([`Store::begin`]); dropped without [`commit`], it rolls back.
#[derive(Debug)]
pub struct Tx(pub(crate) Conn);

/// A pooled connection for reads ([`Store::read`]).
#[derive(Debug)]
pub struct Pooled(pub(crate) Conn);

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
