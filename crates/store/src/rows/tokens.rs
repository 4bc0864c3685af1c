//! The `api_tokens` columns and their record.

use crate::error::StoreError;
use crate::records::tokens::{Role, TokenRecord};

pub type Row = (i64, String, String, String, Option<String>);

pub const LIST: &str = "SELECT id, name, role, created_at, revoked_at FROM api_tokens ORDER BY id";

pub fn role(text: &str) -> Result<Role, StoreError> {
    Role::parse(text)
        .ok_or_else(|| StoreError::corrupt("api_tokens", format!("unknown role `{text}`")))
}

pub fn record((id, name, r, created_at, revoked_at): Row) -> Result<TokenRecord, StoreError> {
    Ok(TokenRecord {
        id,
        name,
        role: role(&r)?,
        created_at,
        revoked_at,
    })
}
