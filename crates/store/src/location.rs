//! Where the data lives, parsed from a database URL, and URLs made safe to print.

use std::path::PathBuf;
use std::str::FromStr;

use sqlx::postgres::PgConnectOptions;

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

#[cfg(test)]
mod tests {
    use super::*;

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
