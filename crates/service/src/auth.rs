//! API tokens and what each role may do. Tokens are random, shown once, and stored as their
//! SHA-256; the first start writes an operator token to `<data_dir>/operator.token` (mode 0600).

use std::collections::HashMap;
use std::io::Write;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::sync::RwLock;

use rand::RngCore;
use sha2::{Digest, Sha256};

use super::{Service, ServiceError};
use skillgraph_store::tokens::{self as token_rows, Role, TokenRecord};
use skillgraph_store::{commit, Store};

/// Every token starts with this, so a leaked one is easy to recognise.
pub const TOKEN_PREFIX: &str = "sg_";
/// Random bytes per token (256 bits).
const TOKEN_BYTES: usize = 32;
/// Name recorded for the generated and the configured operator tokens.
const BOOTSTRAP_NAME: &str = "bootstrap operator";

/// The kinds of route a caller may be allowed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Permission {
    /// Read the schema, classes, skills, graph status, runs and versions; download weights.
    Read,
    /// `POST /v1/query` and `/v1/query/batch`.
    Query,
    /// Change the library or the graph: upload/retire skills, add families, train, activate,
    /// cancel jobs.
    Operate,
    /// The worker protocol: claim, heartbeat, complete and fail refine jobs.
    Work,
}

/// Whether a caller with `role` (`None`: no token) may do `permission`.
pub fn allows(role: Option<Role>, permission: Permission, anonymous_reads: bool) -> bool {
    match (role, permission) {
        (Some(Role::Operator), _) => true,
        (Some(Role::Query | Role::Worker), Permission::Read | Permission::Query) => true,
        (Some(Role::Worker), Permission::Work) => true,
        (None, Permission::Read | Permission::Query) => anonymous_reads,
        _ => false,
    }
}

/// A new random token: `sg_` followed by 64 hex digits.
pub fn generate_token() -> String {
    let mut bytes = [0u8; TOKEN_BYTES];
    rand::rng().fill_bytes(&mut bytes);
    format!("{TOKEN_PREFIX}{}", hex::encode(bytes))
}

pub fn hash_token(token: &str) -> String {
    hex::encode(Sha256::digest(token.as_bytes()))
}

/// Creates a token with `role` and returns it (the only time it is visible).
pub async fn create_token(store: &Store, role: Role, name: &str) -> Result<String, ServiceError> {
    let token = generate_token();
    let mut tx = store.begin().await?;
    token_rows::insert(&mut tx, name, role, &hash_token(&token)).await?;
    commit(tx).await?;
    Ok(token)
}

/// Tokens that live only in memory (embedded workers), by hash. Stored tokens are looked up on
/// every request and never cached, so a revocation holds from the next request on.
#[derive(Default)]
pub struct TokenCache {
    known: RwLock<HashMap<String, Role>>,
}

/// Who is calling: the role of their token (`None`: anonymous) and the key their quotas and
/// rate limit are counted under (`token <id>`, or `address <ip>` for anonymous callers).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Caller {
    pub role: Option<Role>,
    pub key: String,
}

impl Caller {
    pub fn anonymous(address: Option<std::net::IpAddr>) -> Caller {
        Caller {
            role: None,
            key: match address {
                Some(ip) => format!("address {ip}"),
                None => "address unknown".into(),
            },
        }
    }

    /// A caller inside the process (CLI, tests): full rights, its own quota key.
    pub fn internal(role: Role) -> Caller {
        Caller {
            role: Some(role),
            key: "internal".into(),
        }
    }
}

fn write_secret(path: &std::path::Path, secret: &str) -> std::io::Result<()> {
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)?;
    file.set_permissions(std::fs::Permissions::from_mode(0o600))?;
    file.write_all(format!("{secret}\n").as_bytes())?;
    file.sync_all()
}

impl Service {
    /// A token valid until the process ends, never stored (embedded workers use one).
    pub fn ephemeral_token(&self, role: Role) -> String {
        let token = generate_token();
        self.tokens
            .known
            .write()
            .expect("token cache lock")
            .insert(hash_token(&token), role);
        token
    }

    /// The caller holding a bearer token, or `None` for an unknown or revoked one.
    pub async fn authenticate(&self, token: &str) -> Result<Option<Caller>, ServiceError> {
        let hash = hash_token(token);
        if let Some(role) = self
            .tokens
            .known
            .read()
            .expect("token cache lock")
            .get(&hash)
        {
            return Ok(Some(Caller {
                role: Some(*role),
                key: format!("token {}", &hash[..12]),
            }));
        }
        let row = token_rows::role_of(&mut *self.store.read().await?, &hash).await?;
        Ok(row.map(|(id, role)| Caller {
            role: Some(role),
            key: format!("token {id}"),
        }))
    }

    /// Every stored token (names, roles, dates; never the secrets).
    pub async fn tokens(&self) -> Result<Vec<TokenRecord>, ServiceError> {
        Ok(token_rows::list(&mut *self.store.read().await?).await?)
    }

    /// Revokes stored token `id`: it is refused from its next request on.
    pub async fn revoke_token(&self, id: i64) -> Result<TokenRecord, ServiceError> {
        let mut tx = self.store.begin().await?;
        let record = token_rows::revoke(&mut tx, id)
            .await?
            .ok_or_else(|| ServiceError::not_found("token", id.to_string()))?;
        commit(tx).await?;
        tracing::warn!(token_id = id, name = %record.name, "token revoked");
        Ok(record)
    }

    /// Stores the configured operator token, and generates one into the data directory when the
    /// database has no operator token yet. The file is written before the hash is stored, so an
    /// interrupted start regenerates both.
    pub(super) async fn bootstrap_operator_token(&self) -> Result<(), ServiceError> {
        if let Some(token) = &self.config.auth.operator_token {
            let role = self.authenticate(token).await?.and_then(|c| c.role);
            if role != Some(Role::Operator) {
                let mut tx = self.store.begin().await?;
                token_rows::insert(&mut tx, BOOTSTRAP_NAME, Role::Operator, &hash_token(token))
                    .await?;
                commit(tx).await?;
            }
        }
        if token_rows::any_with_role(&mut *self.store.read().await?, Role::Operator).await? {
            return Ok(());
        }
        let path = self.config.operator_token_path();
        let token = generate_token();
        write_secret(&path, &token).map_err(|e| {
            ServiceError::Internal(format!(
                "cannot write the operator token to {}: {e}",
                path.display()
            ))
        })?;
        let mut tx = self.store.begin().await?;
        token_rows::insert(&mut tx, BOOTSTRAP_NAME, Role::Operator, &hash_token(&token)).await?;
        commit(tx).await?;
        tracing::info!(path = %path.display(), "generated an operator token");
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_grant_their_route_kinds() {
        use Permission::*;
        assert!(allows(Some(Role::Operator), Operate, false));
        assert!(allows(Some(Role::Query), Query, false));
        assert!(!allows(Some(Role::Query), Operate, true));
        assert!(!allows(Some(Role::Worker), Operate, true));
        assert!(allows(Some(Role::Worker), Work, false));
        assert!(allows(Some(Role::Operator), Work, false));
        assert!(!allows(Some(Role::Query), Work, true));
        assert!(!allows(None, Work, true));
        assert!(allows(None, Read, true) && allows(None, Query, true));
        assert!(!allows(None, Read, false));
        assert!(!allows(None, Operate, true));
    }

    #[test]
    fn tokens_are_random_prefixed_and_hashed() {
        let (a, b) = (generate_token(), generate_token());
        assert_ne!(a, b);
        assert!(a.starts_with(TOKEN_PREFIX) && a.len() == TOKEN_PREFIX.len() + 2 * TOKEN_BYTES);
        assert_eq!(hash_token(&a).len(), 64);
        assert_ne!(hash_token(&a), a);
    }
}
