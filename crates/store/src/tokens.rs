//! API tokens: only the SHA-256 of a token is stored, with its role.

pub use crate::records::tokens::{Role, TokenRecord};

use crate::dispatch::dispatch;
use crate::error::StoreError;

dispatch! { tokens;
    /// Stores a token's hash with its role; a hash stored already (a configured token, possibly
    /// revoked) stays as it is.
    pub async fn insert(name: &str, role: Role, token_sha256: &str) -> Result<(), StoreError>;
    /// The id and role of the unrevoked token with this hash.
    pub async fn role_of(token_sha256: &str) -> Result<Option<(i64, Role)>, StoreError>;
    /// Every token, oldest first.
    pub async fn list() -> Result<Vec<TokenRecord>, StoreError>;
    /// Revokes token `id`; `None` when there is no such token. Revoking twice keeps the first
    /// time.
    pub async fn revoke(id: i64) -> Result<Option<TokenRecord>, StoreError>;
    /// Whether any token has this role.
    pub async fn any_with_role(role: Role) -> Result<bool, StoreError>;
}
