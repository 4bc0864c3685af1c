//! Errors of the storage layer. A violated UNIQUE constraint is reported with the column, so the
//! layers above can turn it into a 409 naming the field.

/// Errors of the storage layer.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// A UNIQUE constraint failed; `column` is the constrained column (e.g. `name`).
    #[error("duplicate {column}")]
    Duplicate { column: String },
    /// A stored value cannot be decoded (a JSON column that does not parse, an unknown enum label).
    #[error("corrupt row in {table}: {message}")]
    Corrupt {
        table: &'static str,
        message: String,
    },
    #[error("database error: {0}")]
    Sqlx(sqlx::Error),
    #[error("database migration failed: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
}

impl From<sqlx::Error> for StoreError {
    fn from(err: sqlx::Error) -> Self {
        if let sqlx::Error::Database(db) = &err {
            if db.is_unique_violation() {
                // PostgreSQL: detail "Key (name)=(floc_1) already exists."
                if let Some(pg) = db.try_downcast_ref::<sqlx::postgres::PgDatabaseError>() {
                    let column = pg
                        .detail()
                        .and_then(|d| d.strip_prefix("Key ("))
                        .and_then(|d| d.split_once(")=").map(|(c, _)| c))
                        .unwrap_or("value")
                        .to_string();
                    return StoreError::Duplicate { column };
                }
                // SQLite: "UNIQUE constraint failed: skills.name"
                let column = db
                    .message()
                    .rsplit('.')
                    .next()
                    .unwrap_or("value")
                    .trim()
                    .to_string();
                return StoreError::Duplicate { column };
            }
        }
        StoreError::Sqlx(err)
    }
}

impl StoreError {
    pub(crate) fn corrupt(table: &'static str, message: impl std::fmt::Display) -> StoreError {
        StoreError::Corrupt {
            table,
            message: message.to_string(),
        }
    }
}
